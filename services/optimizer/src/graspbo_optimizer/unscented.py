"""The unscented transform of input noise, for unscented Bayesian optimisation (UBO).

Nogueira, Martinez-Cantin, Bernardino, Jamone, "Unscented Bayesian Optimization for Safe
Robot Grasping", IROS 2016 (arXiv 1603.02038). A commanded point x is executed as x + e,
e ~ N(0, S) (S in the unit box of the parameter space). The unscented transform replaces the
distribution of x + e by 2d + 1 sigma points with weights (Julier and Uhlmann)::

    x_0 = x,                 w_0 = kappa / (d + kappa)
    x_i^+- = x +- (L)_i,     w_i = 1 / (2 (d + kappa)),   L L^T = (d + kappa) S

(``(L)_i`` the i-th column of a square-root factor), which reproduce the mean and covariance
of the Gaussian exactly. kappa = 3 - d unless given (the paper's choice: it also matches
the Gaussian's fourth moment along each axis); d + kappa must be positive.

UBO maximises the unscented expected improvement, the weighted sum of EI over the sigma
points, and reports as its optimum the observed point with the best unscented posterior
mean (the same weighted sum of the GP mean). ``alpha`` > 0 penalises the spread of EI over
the sigma points, ``(1 - alpha) E[EI] - alpha SD[EI]``; alpha = 0 (default) is the paper's
expectation. With S = 0 every sigma point is x and UBO is BO.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.special import logsumexp

from graspbo_optimizer.expected_improvement import expected_improvement, log_expected_improvement

__all__ = [
    "SigmaPoints",
    "sigma_points",
    "unscented_expected_improvement",
    "unscented_log_expected_improvement",
    "unscented_mean",
]

Array = NDArray[np.float64]
Posterior = Callable[[Array], tuple[Array, Array]]


@dataclass(frozen=True)
class SigmaPoints:
    """Offsets (2d + 1, d) from the commanded point and their weights (2d + 1,)."""

    offsets: Array
    weights: Array

    @property
    def count(self) -> int:
        return int(self.weights.shape[0])

    def around(self, U: Array) -> Array:
        """The sigma points of every row of ``U`` (m, d), as one (m (2d + 1), d) batch."""
        return (U[:, None, :] + self.offsets[None, :, :]).reshape(-1, U.shape[1])


def sigma_points(covariance: Array, kappa: float | None = None) -> SigmaPoints:
    """Sigma points and weights of N(0, covariance) (d x d, symmetric positive semidefinite)."""
    S = np.atleast_2d(np.asarray(covariance, dtype=float))
    d = S.shape[0]
    if S.shape != (d, d) or not np.all(np.isfinite(S)) or not np.allclose(S, S.T):
        raise ValueError(f"input-noise covariance must be a finite symmetric {d}x{d} matrix")
    k = 3.0 - d if kappa is None else float(kappa)
    if not math.isfinite(k) or d + k <= 0:
        raise ValueError(f"kappa {k:g}: d + kappa must be > 0 (d = {d})")
    # A noise-free axis has a zero row: the factor of the scaled covariance through its
    # eigen-decomposition, which (unlike Cholesky) accepts a singular matrix.
    values, vectors = np.linalg.eigh((d + k) * S)
    if values.min() < -1e-12 * max(1.0, float(values.max())):
        raise ValueError("input-noise covariance must be positive semidefinite")
    L = vectors * np.sqrt(np.clip(values, 0.0, None))
    offsets = np.vstack([np.zeros(d), L.T, -L.T])
    weights = np.r_[k / (d + k), np.full(2 * d, 0.5 / (d + k))]
    return SigmaPoints(offsets, weights)


def _ei_at_sigma(
    posterior: Posterior, U: Array, f_max: float, xi: float, sigma: SigmaPoints
) -> Array:
    mean, var = posterior(sigma.around(U))
    return expected_improvement(mean, var, f_max, xi).reshape(U.shape[0], sigma.count)


def unscented_expected_improvement(
    posterior: Posterior,
    U: Array,
    f_max: float,
    xi: float,
    sigma: SigmaPoints,
    alpha: float = 0.0,
) -> Array:
    """``(1 - alpha) E[EI] - alpha SD[EI]`` over the sigma points of each row of ``U``."""
    ei = _ei_at_sigma(posterior, U, f_max, xi, sigma)
    expected = ei @ sigma.weights
    if alpha == 0.0:
        return expected
    spread = np.sqrt(np.maximum(((ei - expected[:, None]) ** 2) @ sigma.weights, 0.0))
    return (1.0 - alpha) * expected - alpha * spread


def unscented_log_expected_improvement(
    posterior: Posterior,
    U: Array,
    f_max: float,
    xi: float,
    sigma: SigmaPoints,
    alpha: float = 0.0,
) -> Array:
    """The log of :func:`unscented_expected_improvement`, what DIRECT maximises.

    With alpha = 0 and non-negative weights it is a log-sum-exp of the sigma points' log EI,
    exact where EI itself underflows. Otherwise a criterion that is not positive gets a
    floor below every positive value of the batch, so that DIRECT still orders them."""
    if alpha == 0.0 and np.all(sigma.weights >= 0.0):
        mean, var = posterior(sigma.around(U))
        log_ei = log_expected_improvement(mean, var, f_max, xi).reshape(U.shape[0], sigma.count)
        with np.errstate(divide="ignore"):
            return logsumexp(log_ei + np.log(sigma.weights)[None, :], axis=1)
    value = unscented_expected_improvement(posterior, U, f_max, xi, sigma, alpha)
    positive = value > 0
    out = np.empty_like(value)
    out[positive] = np.log(value[positive])
    floor = float(out[positive].min()) if positive.any() else 0.0
    out[~positive] = floor - 1e3
    return out


def unscented_mean(posterior: Posterior, U: Array, sigma: SigmaPoints) -> Array:
    """The weighted GP mean over the sigma points of each row of ``U``."""
    mean, _ = posterior(sigma.around(U))
    return mean.reshape(U.shape[0], sigma.count) @ sigma.weights
