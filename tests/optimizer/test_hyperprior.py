"""Priors on the hyperparameters (MAP), degenerate fits, and the robust stop rule."""

from __future__ import annotations

import math

import numpy as np
import pytest
from graspbo_common.synthetic import SYNTHETIC
from graspbo_optimizer.gaussian_process import Hyperparameters
from graspbo_optimizer.hyperprior import degeneracy, hyperprior
from graspbo_optimizer.loop import run_sequential
from graspbo_optimizer.marginal_likelihood import HyperparameterBounds, fit_hyperparameters
from graspbo_optimizer.optimizer import BOConfig, Optimizer, OptimizerError


def test_prior_log_density_gradient_matches_finite_differences() -> None:
    prior = hyperprior("botorch", 3)
    assert prior is not None
    theta = np.array([-1.0, 0.5, 0.2, -3.0])  # two length scales (ARD, d = 2) + sf2 + sn2
    value, grad = prior.log_density(theta)
    h = 1e-6
    for j in range(theta.size):
        step = np.zeros_like(theta)
        step[j] = h
        numeric = (prior.log_density(theta + step)[0] - prior.log_density(theta - step)[0]) / 2 / h
        assert grad[j] == pytest.approx(numeric, abs=1e-6)
    assert grad[2] == 0.0  # the signal variance is flat
    assert value < 0


def test_named_priors_follow_botorch_and_none_is_flat() -> None:
    prior = hyperprior("botorch", 2)
    assert prior is not None and prior.log_lengthscale is not None
    assert prior.log_lengthscale == pytest.approx((math.sqrt(2) + 0.5 * math.log(2), math.sqrt(3)))
    assert prior.log_noise_variance == (-4.0, 1.0)
    assert hyperprior("none", 2) is None
    with pytest.raises(ValueError, match="unknown hyperprior 'big'"):
        hyperprior("big", 2)
    with pytest.raises(OptimizerError, match="unknown hyperprior 'big': expected one of none"):
        BOConfig(hyperprior="big")  # type: ignore[arg-type]


def test_custom_prior_terms_replace_the_named_ones_and_must_be_positive() -> None:
    prior = hyperprior("botorch", 2, lengthscale=(0.3, 0.5))
    assert prior is not None and prior.log_lengthscale == pytest.approx((math.log(0.3), 0.5))
    assert prior.log_noise_variance == (-4.0, 1.0)
    flat_but_noise = hyperprior("none", 2, noise_variance=(1e-3, 1.0))
    assert flat_but_noise is not None and flat_but_noise.log_lengthscale is None
    assert flat_but_noise.log_noise_variance == pytest.approx((math.log(1e-3), 1.0))
    for bad in [(0.0, 1.0), (0.3, -1.0), (math.inf, 1.0)]:
        with pytest.raises(OptimizerError, match=r"length-scale prior .* expected MEDIAN,SD"):
            BOConfig(lengthscale_prior=bad)
    with pytest.raises(OptimizerError, match="noise prior"):
        BOConfig(noise_prior=(1e-3, 0.0))
    # The custom term changes the fit: a tight prior on a long length scale holds it there.
    objective = SYNTHETIC["branin"]
    held = Optimizer(objective.space, "bo", 0, BOConfig(lengthscale_prior=(2.0, 0.01)))
    run_sequential(objective, held, 12)
    assert float(held.hyperparameters.lengthscales[0]) == pytest.approx(2.0, rel=0.05)


def test_degenerate_fits_are_named() -> None:
    box = HyperparameterBounds().log_box(1)

    def why(lengthscale: float, signal: float, noise: float) -> str | None:
        theta = np.log([lengthscale, signal, noise])
        return degeneracy(np.clip(theta, [b[0] for b in box], [b[1] for b in box]), box)

    assert why(0.2, 1.0, 1e-4) is None
    assert why(0.2, 1.0, 1e-9) is None  # noise on its lower bound: a noise-free fit
    assert "length scale 0.01 on its lower bound" in str(why(1e-3, 1.0, 1e-4))
    assert "noise variance 1 on its upper bound" in str(why(0.2, 1.0, 5.0))
    assert "noise explains 95 %" in str(why(0.2, 0.05, 0.95))


def test_priors_keep_a_few_noisy_points_from_a_collapsed_fit() -> None:
    # Eight noisy points of a smooth function: maximum likelihood calls them all noise.
    rng = np.random.default_rng(0)
    X = rng.random((8, 2))
    y = np.sin(3 * X[:, 0]) + 0.5 * rng.normal(size=8)
    F = (y - y.mean()) / y.std()
    start = Hyperparameters(np.array([0.25]), 1.0, 1e-4)
    box = HyperparameterBounds().log_box(1)
    ml = fit_hyperparameters(X, F, start, np.random.default_rng(0))
    assert "noise explains" in str(degeneracy(ml.to_log(), box)) or ml.noise_variance > 0.9
    noise_only = fit_hyperparameters(
        X, F, start, np.random.default_rng(0), prior=hyperprior("noise", 2)
    )
    assert noise_only.noise_variance < 0.1  # the noise prior alone: small noise...
    assert "length scale" in str(degeneracy(noise_only.to_log(), box))  # ...white signal
    both = fit_hyperparameters(
        X, F, start, np.random.default_rng(0), prior=hyperprior("botorch", 2)
    )
    assert degeneracy(both.to_log(), box) is None


def _branin_run(rule: str, prior: str = "none") -> tuple[Optimizer, str]:
    objective = SYNTHETIC["branin"]
    # The paper's start (one random point) and fit unless a prior is named.
    config = BOConfig(
        stop_rule=rule,  # type: ignore[arg-type]
        hyperprior=prior,  # type: ignore[arg-type]
        n_initial=1,
        initial_design="random",
    )
    optimizer = Optimizer(objective.space, "bo", seed=4, config=config)
    result = run_sequential(objective, optimizer, max_trials=40)
    return optimizer, result.stopped_by


def test_robust_stop_rule_waits_where_the_papers_stops_early() -> None:
    # Branin seed 4: the paper's rule stops as soon as EI dips once.
    paper, paper_reason = _branin_run("paper")
    robust, _ = _branin_run("robust")
    assert paper_reason == "ei" and paper.stop_detail is not None
    assert "paper's rule" in paper.stop_detail
    assert len(robust.trials) > len(paper.trials)
    assert len(robust.trials) >= 5 * 2  # at least 5 trials per dimension
    assert robust.best is not None and paper.best is not None
    assert robust.best.value >= paper.best.value


def test_defaults_are_the_measured_ones() -> None:
    config = BOConfig()
    assert (config.stop_rule, config.hyperprior) == ("robust", "botorch")
    assert (config.n_initial, config.initial_design) == (5, "sobol")
    # ARD up to three parameters, the paper's single length scale above.
    assert config.ard == "auto" and config.uses_ard(2) and config.uses_ard(3)
    assert not config.uses_ard(6)
    assert BOConfig(ard=False).uses_ard(2) is False and BOConfig(ard=True).uses_ard(6)
    space2, space6 = SYNTHETIC["branin"].space, SYNTHETIC["hartmann6"].space
    assert Optimizer(space2, "bo", 0).hyperparameters.lengthscales.shape == (2,)
    assert Optimizer(space6, "bo", 0).hyperparameters.lengthscales.shape == (1,)
    with pytest.raises(OptimizerError, match="ard must be true, false or 'auto'"):
        BOConfig(ard="sometimes")  # type: ignore[arg-type]


def test_robust_stop_names_its_reason() -> None:
    optimizer, reason = _branin_run("robust", "botorch")
    assert optimizer.stop_detail is not None
    if reason == "ei":
        assert "asks in a row" in optimizer.stop_detail
        assert optimizer.degenerate is None
    else:
        assert "40 trials issued" in optimizer.stop_detail


def _line_optimizer(incumbent: str, noise_variance: float) -> Optimizer:
    from graspbo_common.space import Parameter, ParameterSpace

    space = ParameterSpace([Parameter("x", 0.0, 1.0)])
    config = BOConfig(
        incumbent=incumbent,  # type: ignore[arg-type]
        fit_hyperparameters=False,
        lengthscale=0.1,
        noise_variance=noise_variance,
    )
    opt = Optimizer(space, "bo", seed=0, config=config)
    # A consistently good region near 0.2, and one lucky observation at 0.8 between two
    # poor ones.
    for x, y in [(0.18, 1.0), (0.2, 1.05), (0.22, 0.95), (0.24, 1.0)]:
        opt.add_trial({"x": x}, y)
    for x, y in [(0.77, 0.0), (0.8, 1.3), (0.83, 0.0)]:
        opt.add_trial({"x": x}, y)
    return opt


def test_posterior_mean_incumbent_is_not_fooled_by_a_lucky_observation() -> None:
    observed = _line_optimizer("observed", 0.5)
    assert observed.incumbent() is observed.best
    assert observed.best is not None and observed.best.params["x"] == pytest.approx(0.8)
    noisy = _line_optimizer("posterior_mean", 0.5)
    chosen = noisy.incumbent()
    assert chosen is not None and 0.17 < chosen.params["x"] < 0.25
    assert noisy.best is not None and noisy.best.params["x"] == pytest.approx(0.8)  # unchanged
    # Without noise the posterior mean interpolates: the same pick as the best observation.
    exact = _line_optimizer("posterior_mean", 1e-8)
    assert exact.incumbent() is exact.best
    with pytest.raises(OptimizerError, match="unknown incumbent 'luck'"):
        BOConfig(incumbent="luck")  # type: ignore[arg-type]
