"""Unscented BO: the sigma points, the unscented EI and incumbent, and --strategy ubo."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from graspbo_common.space import Parameter, ParameterSpace
from graspbo_common.synthetic import SYNTHETIC
from graspbo_optimizer.gaussian_process import GaussianProcess, Hyperparameters
from graspbo_optimizer.optimizer import BOConfig, Optimizer, OptimizerError
from graspbo_optimizer.unscented import (
    sigma_points,
    unscented_expected_improvement,
    unscented_log_expected_improvement,
    unscented_mean,
)
from support import run_graspbo


@pytest.mark.parametrize(
    "covariance",
    [
        np.diag([0.01, 0.04]),
        np.diag([0.02, 0.0, 0.5]),  # a noise-free axis
        np.array([[0.5, 0.2, 0.1], [0.2, 0.3, -0.05], [0.1, -0.05, 0.2]]),
    ],
)
@pytest.mark.parametrize("kappa", [None, 0.5, 2.0])
def test_sigma_points_reproduce_the_gaussians_mean_and_covariance(
    covariance: np.ndarray, kappa: float | None
) -> None:
    d = covariance.shape[0]
    sigma = sigma_points(covariance, kappa)
    k = 3.0 - d if kappa is None else kappa
    assert sigma.offsets.shape == (2 * d + 1, d) and sigma.count == 2 * d + 1
    assert sigma.weights[0] == pytest.approx(k / (d + k))
    assert sigma.weights[1:] == pytest.approx(np.full(2 * d, 0.5 / (d + k)))
    assert sigma.weights.sum() == pytest.approx(1.0)
    mean = sigma.weights @ sigma.offsets
    cov = (sigma.offsets * sigma.weights[:, None]).T @ sigma.offsets
    assert mean == pytest.approx(np.zeros(d), abs=1e-14)
    assert cov == pytest.approx(covariance, abs=1e-12)
    # The sigma points of a batch are each row's, in order.
    U = np.arange(2 * d, dtype=float).reshape(2, d)
    batch = sigma.around(U)
    assert batch.shape == (2 * sigma.count, d)
    assert batch[: sigma.count] == pytest.approx(U[0] + sigma.offsets)


def test_bad_noise_or_kappa_is_refused() -> None:
    with pytest.raises(ValueError, match="d \\+ kappa must be > 0"):
        sigma_points(np.eye(2) * 0.01, kappa=-2.0)
    with pytest.raises(ValueError, match="positive semidefinite"):
        sigma_points(np.diag([0.01, -0.01]))
    with pytest.raises(ValueError, match="finite symmetric"):
        sigma_points(np.array([[0.1, 0.05], [0.0, 0.1]]))


def _gp() -> GaussianProcess:
    rng = np.random.default_rng(3)
    X = rng.uniform(0, 1, (12, 2))
    F = np.sin(6 * X[:, 0]) + X[:, 1]
    F = (F - F.mean()) / F.std()
    return GaussianProcess.fit(X, F, Hyperparameters(np.array([0.3]), 1.0, 1e-4))


@pytest.mark.parametrize("alpha", [0.0, 0.3])
def test_the_log_criterion_is_the_log_of_the_unscented_ei(alpha: float) -> None:
    gp = _gp()
    sigma = sigma_points(np.diag([0.03, 0.02]) ** 2)
    U = np.random.default_rng(0).uniform(0, 1, (200, 2))
    f_max = float(gp.F.max())
    value = unscented_expected_improvement(gp.posterior, U, f_max, 0.01, sigma, alpha)
    log_value = unscented_log_expected_improvement(gp.posterior, U, f_max, 0.01, sigma, alpha)
    positive = value > 1e-300
    assert np.exp(log_value[positive]) == pytest.approx(value[positive], rel=1e-9)
    if alpha > 0:  # the penalised criterion can be <= 0; those rank below every positive one
        assert np.all(log_value[~positive] < log_value[positive].min())


def test_zero_input_noise_makes_the_unscented_ei_and_mean_the_plain_ones() -> None:
    gp = _gp()
    sigma = sigma_points(np.zeros((2, 2)))
    U = np.random.default_rng(1).uniform(0, 1, (50, 2))
    mean, _ = gp.posterior(U)
    assert unscented_mean(gp.posterior, U, sigma) == pytest.approx(mean, rel=1e-12)


def test_with_zero_input_noise_ubo_proposes_exactly_what_bo_proposes() -> None:
    objective = SYNTHETIC["branin"]
    bo = Optimizer(objective.space, "bo", 4, BOConfig(stop_ei=0.0))
    ubo = Optimizer(objective.space, "ubo", 4, BOConfig(stop_ei=0.0, input_noise=(0.0, 0.0)))
    for _ in range(14):
        a, b = bo.ask(), ubo.ask()
        assert a.params == b.params
        value = objective.function(a.params)
        bo.tell(a.trial, value)
        ubo.tell(b.trial, value)


def test_ubo_reports_the_sample_that_stays_good_under_the_noise() -> None:
    # A narrow spike at 0.2 (higher) and a broad plateau at 0.75 (lower): under input noise
    # of 0.05 the plateau is the better grasp, and UBO's incumbent says so where BO's best
    # observation is the spike.
    space = ParameterSpace.of([Parameter("x", 0.0, 1.0)])

    def f(x: float) -> float:
        return 1.0 * np.exp(-0.5 * ((x - 0.2) / 0.01) ** 2) + 0.8 * np.exp(
            -0.5 * ((x - 0.75) / 0.15) ** 2
        )

    config = BOConfig(
        stop_ei=0.0,
        input_noise=(0.05,),
        fit_hyperparameters=False,
        lengthscale=0.03,
        n_initial=1,
    )
    ubo = Optimizer(space, "ubo", 0, config)
    bo = Optimizer(space, "bo", 0, BOConfig(stop_ei=0.0))
    for x in np.r_[np.linspace(0.0, 1.0, 41), 0.2]:
        for opt in (ubo, bo):
            opt.add_trial({"x": float(x)}, f(float(x)))
    assert bo.reported() == {**bo.best.as_best(), "rule": "observed"}  # type: ignore[union-attr]
    assert bo.best is not None and bo.best.params["x"] == pytest.approx(0.2)
    chosen = ubo.reported()
    assert chosen is not None and chosen["rule"] == "unscented_mean"
    assert 0.6 < chosen["params"]["x"] < 0.9


def test_ubo_needs_its_noise_and_checks_it() -> None:
    space = SYNTHETIC["branin"].space
    with pytest.raises(OptimizerError, match="--strategy ubo needs the input noise"):
        Optimizer(space, "ubo", 0)
    with pytest.raises(OptimizerError, match="input noise has 1 values, expected 2"):
        Optimizer(space, "ubo", 0, BOConfig(input_noise=(0.1,)))
    with pytest.raises(OptimizerError, match="expected finite standard deviations >= 0"):
        BOConfig(input_noise=(0.1, float("nan")))
    with pytest.raises(OptimizerError, match="ubo_alpha must be in"):
        BOConfig(ubo_alpha=1.5)
    with pytest.raises(OptimizerError, match="d \\+ kappa must be > 0"):
        Optimizer(space, "ubo", 0, BOConfig(input_noise=(0.1, 0.1), ubo_kappa=-3.0))


def test_ubo_on_the_command_line(tmp_path: Path) -> None:
    out = run_graspbo(
        "optimize",
        "--objective",
        "branin",
        "--strategy",
        "ubo",
        "--input-noise",
        "0.2,0.2",
        "--trials",
        "10",
        "--json",
        check=True,
    )
    assert json.loads(out.stdout)["incumbent"]["rule"] == "unscented_mean"
    # A grasp run takes its pose noise as UBO's input noise.
    out = run_graspbo(
        "run",
        "--object",
        "sphere",
        "--strategy",
        "ubo",
        "--noise-position-m",
        "0.002",
        "--max-trials",
        "8",
        "--workers",
        "1",
        "--quiet",
        "--no-record",
        "--json",
        "--out",
        str(tmp_path),
        check=True,
        timeout=120,
    )
    summary = json.loads(out.stdout)
    header = json.loads((Path(summary["run_dir"]) / "trials.jsonl").read_text().splitlines()[0])
    assert header["settings"]["bo_config"]["input_noise"] == [0.002, 0.002]
    assert summary["incumbent"]["rule"] == "unscented_mean"
    cases = [
        (["optimize", "--objective", "branin", "--strategy", "ubo"], "needs the input noise"),
        (
            ["optimize", "--objective", "branin", "--strategy", "ubo", "--input-noise", "x"],
            "--input-noise 'x': expected SD,...",
        ),
        (
            ["optimize", "--objective", "branin", "--strategy", "ubo", "--input-noise", "inf,1"],
            "must be finite and >= 0",
        ),
        (
            ["run", "--object", "sphere", "--strategy", "ubo", "--out", str(tmp_path)],
            "needs the input noise",
        ),
    ]
    for args, message in cases:
        done = run_graspbo(*args, cwd=tmp_path)
        assert done.returncode == 2, done.stderr
        assert message in done.stderr and len(done.stderr.strip().splitlines()) == 1, done.stderr
