import numpy as np
import pytest
from graspbo_optimizer.gaussian_process import GaussianProcess, Hyperparameters
from graspbo_optimizer.kernel import matern32


def hp(length: float = 0.3, signal: float = 1.2, noise: float = 1e-3) -> Hyperparameters:
    return Hyperparameters(np.array([length]), signal, noise)


def dense_posterior(X, F, Xs, h):  # eqs. 10-11 with an explicit inverse
    ls = h.per_axis(X.shape[1])
    K = matern32(X, X, ls, h.signal_variance) + h.noise_variance * np.eye(len(X))
    Ks = matern32(Xs, X, ls, h.signal_variance)
    Kss = matern32(Xs, Xs, ls, h.signal_variance)
    inv = np.linalg.inv(K)
    return Ks @ inv @ F, np.diag(Kss - Ks @ inv @ Ks.T)


def test_posterior_matches_dense_linear_algebra() -> None:
    rng = np.random.default_rng(0)
    X, Xs = rng.uniform(size=(12, 2)), rng.uniform(size=(7, 2))
    F = rng.normal(size=12)
    gp = GaussianProcess.fit(X, F, hp())
    mean, var = gp.posterior(Xs)
    dense_mean, dense_var = dense_posterior(X, F, Xs, hp())
    assert np.allclose(mean, dense_mean, atol=1e-8)
    assert np.allclose(var, dense_var, atol=1e-8)


def test_posterior_interpolates_noise_free_data() -> None:
    rng = np.random.default_rng(1)
    X = rng.uniform(size=(8, 1))
    F = np.sin(6 * X[:, 0])
    gp = GaussianProcess.fit(X, F, hp(noise=1e-8))
    mean, var = gp.posterior(X)
    assert np.allclose(mean, F, atol=1e-5)
    assert np.all(var < 1e-5)


def test_one_row_cholesky_extension_equals_refactorising() -> None:
    rng = np.random.default_rng(2)
    X = rng.uniform(size=(20, 3))
    F = rng.normal(size=20)
    grown = GaussianProcess.fit(X[:10], F[:10], hp())
    for i in range(10, 20):
        grown = grown.with_observation(X[i], F[i])
    full = GaussianProcess.fit(X, F, hp())
    assert np.allclose(grown.cholesky_factor(), full.cholesky_factor(), atol=1e-10)
    assert np.allclose(grown.L_inv, full.L_inv, atol=1e-8)
    Xs = rng.uniform(size=(5, 3))
    assert np.allclose(grown.posterior(Xs)[0], full.posterior(Xs)[0], atol=1e-9)


def test_repeated_points_do_not_break_the_factorisation() -> None:
    X = np.array([[0.5, 0.5]] * 6 + [[0.5, 0.5 + 1e-12]])
    F = np.linspace(-1, 1, 7)
    gp = GaussianProcess.fit(X, F, hp(noise=1e-12))
    mean, var = gp.posterior(np.array([[0.5, 0.5], [0.1, 0.9]]))
    assert np.all(np.isfinite(mean)) and np.all(var > 0)
    extended = gp.with_observation(np.array([0.5, 0.5]), 0.3)
    assert np.all(np.isfinite(extended.posterior(np.array([[0.5, 0.5]]))[0]))


def test_quadratic_form_is_eq19() -> None:
    rng = np.random.default_rng(3)
    X = rng.uniform(size=(9, 2))
    F = rng.normal(size=9)
    h = hp()
    K = matern32(X, X, h.per_axis(2), h.signal_variance) + h.noise_variance * np.eye(9)
    gp = GaussianProcess.fit(X, F, h)
    assert gp.quadratic_form() == pytest.approx(F @ np.linalg.solve(K, F), rel=1e-9)


def test_new_values_reuse_the_factor() -> None:
    rng = np.random.default_rng(4)
    X = rng.uniform(size=(10, 2))
    gp = GaussianProcess.fit(X, rng.normal(size=10), hp())
    F2 = rng.normal(size=10)
    assert np.allclose(gp.with_values(F2).alpha, GaussianProcess.fit(X, F2, hp()).alpha)


@pytest.mark.parametrize("noise", [1e-2, 1e-9])
def test_hundreds_of_extensions_stay_as_accurate_as_a_fresh_fit(noise: float) -> None:
    # The grown GP predicts through products with L^-1 only: the error must not accumulate.
    rng = np.random.default_rng(4)
    X = rng.uniform(size=(300, 2))
    F = np.sin(5 * X[:, 0]) * np.cos(3 * X[:, 1])
    h = hp(length=0.3, signal=1.0, noise=noise)
    grown = GaussianProcess.fit(X[:20], F[:20], h)
    for i in range(20, 300):
        grown = grown.with_observation(X[i], F[i])
    full = GaussianProcess.fit(X, F, h)
    Xs = np.vstack([rng.uniform(size=(100, 2)), X[:20] + 1e-4])  # away from and near the data
    (mg, vg), (mf, vf) = grown.posterior(Xs), full.posterior(Xs)
    assert np.max(np.abs(mg - mf)) < 1e-9
    assert np.max(np.abs(vg - vf)) < 1e-10
    assert abs(grown.quadratic_form() - full.quadratic_form()) < 1e-6 * full.quadratic_form()
