import numpy as np
import pytest
from graspbo_optimizer.gaussian_process import Hyperparameters
from graspbo_optimizer.kernel import matern32
from graspbo_optimizer.marginal_likelihood import fit_hyperparameters, log_marginal_likelihood
from scipy.stats import multivariate_normal


def data(n: int = 15, d: int = 2, seed: int = 0):
    rng = np.random.default_rng(seed)
    X = rng.uniform(size=(n, d))
    F = np.sin(5 * X[:, 0]) + 0.5 * np.cos(3 * X[:, -1]) + 0.01 * rng.normal(size=n)
    return X, (F - F.mean()) / F.std()


def test_log_marginal_likelihood_matches_gaussian_density() -> None:
    X, F = data()
    h = Hyperparameters(np.array([0.3]), 1.5, 0.01)
    value, _ = log_marginal_likelihood(X, F, h.to_log(), ard=False)
    K = matern32(X, X, h.per_axis(2), 1.5) + (0.01 + 1.5e-10) * np.eye(len(F))
    assert value == pytest.approx(multivariate_normal(np.zeros(len(F)), K).logpdf(F), rel=1e-9)


@pytest.mark.parametrize("ard", [False, True])
def test_gradient_matches_finite_differences(ard: bool) -> None:
    X, F = data(d=3)
    theta = np.log(np.r_[[0.4, 0.6, 0.9] if ard else [0.5], 1.3, 0.02])
    _, grad = log_marginal_likelihood(X, F, theta, ard)
    h = 1e-6
    for j in range(theta.size):
        up, down = theta.copy(), theta.copy()
        up[j] += h
        down[j] -= h
        numeric = (
            log_marginal_likelihood(X, F, up, ard)[0] - log_marginal_likelihood(X, F, down, ard)[0]
        ) / (2 * h)
        assert grad[j] == pytest.approx(numeric, rel=1e-4, abs=1e-6)


def test_fit_raises_the_likelihood_above_the_start() -> None:
    X, F = data(n=25)
    start = Hyperparameters(np.array([5.0]), 0.05, 0.5)
    fitted = fit_hyperparameters(X, F, start, np.random.default_rng(0))
    before = log_marginal_likelihood(X, F, start.to_log(), False)[0]
    after = log_marginal_likelihood(X, F, fitted.to_log(), False)[0]
    assert after > before + 1.0
    assert 0.05 < fitted.lengthscales[0] < 2.0


def test_fit_falls_back_to_previous_values_when_every_start_fails() -> None:
    X, F = data(n=5)
    previous = Hyperparameters(np.array([0.3]), 1.0, 1e-3)
    F_bad = F.copy()
    F_bad[0] = np.nan
    assert fit_hyperparameters(X, F_bad, previous, np.random.default_rng(0)) is previous
