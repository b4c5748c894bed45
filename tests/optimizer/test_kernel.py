import numpy as np
import pytest
from graspbo_optimizer.kernel import matern32, matern32_gradients


def paper_eq4(r: float, length: float) -> float:
    return (1 + np.sqrt(3) * r / length) * np.exp(-np.sqrt(3) * r / length)


@pytest.mark.parametrize("r", [0.0, 0.05, 0.3, 1.0, 2.5])
@pytest.mark.parametrize("length", [0.1, 0.5, 2.0])
def test_isotropic_kernel_matches_paper_eq4(r: float, length: float) -> None:
    x = np.zeros((1, 3))
    y = np.array([[r / np.sqrt(3)] * 3])  # |x - y| = r
    k = matern32(x, y, np.full(3, length), 1.0)[0, 0]
    assert k == pytest.approx(paper_eq4(r, length), rel=1e-12, abs=1e-15)


def test_signal_variance_scales_the_kernel() -> None:
    rng = np.random.default_rng(0)
    X = rng.uniform(size=(5, 2))
    ls = np.array([0.3, 0.3])
    assert np.allclose(matern32(X, X, ls, 2.5), 2.5 * matern32(X, X, ls, 1.0))


def test_kernel_matrix_is_symmetric_positive_definite() -> None:
    rng = np.random.default_rng(1)
    X = rng.uniform(size=(30, 4))
    K = matern32(X, X, np.array([0.2, 0.5, 1.0, 0.1]), 1.3)
    assert np.allclose(K, K.T)
    assert np.linalg.eigvalsh(K).min() > -1e-10
    assert np.allclose(np.diag(K), 1.3)


@pytest.mark.parametrize("ard", [False, True])
def test_lengthscale_gradients_match_finite_differences(ard: bool) -> None:
    rng = np.random.default_rng(2)
    X = rng.uniform(size=(6, 3))
    ls = np.array([0.3, 0.7, 1.1]) if ard else np.full(3, 0.4)
    _, grads = matern32_gradients(X, ls, 1.7, ard)
    h = 1e-6
    axes = range(3) if ard else [None]
    for grad, axis in zip(grads, axes, strict=True):
        up, down = np.log(ls.copy()), np.log(ls.copy())
        if axis is None:
            up += h
            down -= h
        else:
            up[axis] += h
            down[axis] -= h
        numeric = (matern32(X, X, np.exp(up), 1.7) - matern32(X, X, np.exp(down), 1.7)) / (2 * h)
        assert np.allclose(grad, numeric, atol=1e-7)
