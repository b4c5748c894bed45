"""Hyperparameters by maximising the GP's log marginal likelihood (Rasmussen & Williams, 5.4).

Notation: as in :mod:`graspbo_optimizer.gaussian_process`; ``theta`` is the log of
``(l_1, ..., l_q, sigma_f^2, sigma_n^2)`` with q = 1 (isotropic) or d (ARD).

    log p(F | X, theta) = -1/2 F^T alpha - sum_i log L_ii - n/2 log(2 pi)
    d log p / d theta_j = 1/2 tr((alpha alpha^T - Ky^-1) dKy/dtheta_j)

with ``dKy/dlog sigma_f^2 = K`` and ``dKy/dlog sigma_n^2 = sigma_n^2 I``. Optimisation runs
in log space (positive by construction, well-scaled), inside bounds, from several starts:
the previous fit (warm start) first, then random points of the box. If every start fails,
the previous hyperparameters are kept and a warning is logged; a study never crashes here.

With a prior (:mod:`graspbo_optimizer.hyperprior`) the fit maximises
``log p(F | X, theta) + log p(theta)`` instead: the maximum a posteriori hyperparameters.
"""

from __future__ import annotations

import logging
import math
import warnings
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import LinAlgError, cho_solve, cholesky
from scipy.optimize import minimize

from graspbo_optimizer.gaussian_process import Hyperparameters
from graspbo_optimizer.hyperprior import Hyperprior
from graspbo_optimizer.kernel import matern32_gradients

__all__ = ["HyperparameterBounds", "fit_hyperparameters", "log_marginal_likelihood"]

Array = NDArray[np.float64]
log = logging.getLogger(__name__)


@dataclass(frozen=True)
class HyperparameterBounds:
    """Box for the search, in natural units (observations are standardised; X in [0, 1]^d)."""

    lengthscale: tuple[float, float] = (1e-2, 10.0)
    signal_variance: tuple[float, float] = (1e-2, 1e2)
    noise_variance: tuple[float, float] = (1e-6, 1.0)

    def log_box(self, q: int) -> list[tuple[float, float]]:
        lo_hi = [self.lengthscale] * q + [self.signal_variance, self.noise_variance]
        return [(math.log(lo), math.log(hi)) for lo, hi in lo_hi]


def log_marginal_likelihood(X: Array, F: Array, theta: Array, ard: bool) -> tuple[float, Array]:
    """``log p(F | X, theta)`` and its gradient with respect to ``theta`` (log space)."""
    hp = Hyperparameters.from_log(theta)
    n, d = X.shape
    K, dK_dlog_l = matern32_gradients(X, hp.per_axis(d), hp.signal_variance, ard)
    Ky = K.copy()
    Ky[np.diag_indices(n)] += hp.noise_variance + 1e-10 * hp.signal_variance
    L = cholesky(Ky, lower=True, check_finite=False)
    alpha = cho_solve((L, True), F, check_finite=False)
    value = -0.5 * F @ alpha - np.sum(np.log(np.diag(L))) - 0.5 * n * math.log(2 * math.pi)
    W = np.outer(alpha, alpha) - cho_solve((L, True), np.eye(n), check_finite=False)
    grad = [0.5 * np.sum(W * dK) for dK in dK_dlog_l]
    grad.append(0.5 * np.sum(W * K))
    grad.append(0.5 * hp.noise_variance * np.trace(W))
    return float(value), np.asarray(grad)


def fit_hyperparameters(
    X: Array,
    F: Array,
    previous: Hyperparameters,
    rng: np.random.Generator,
    bounds: HyperparameterBounds | None = None,
    n_restarts: int = 2,
    prior: Hyperprior | None = None,
) -> Hyperparameters:
    """Maximise the log marginal likelihood (plus the log prior when given); warm-started
    from ``previous``."""
    bounds = bounds or HyperparameterBounds()
    ard = previous.ard
    q = previous.lengthscales.shape[0]
    box = bounds.log_box(q)
    lo = np.array([b[0] for b in box])
    hi = np.array([b[1] for b in box])

    def negative(theta: Array) -> tuple[float, Array]:
        try:
            value, grad = log_marginal_likelihood(X, F, theta, ard)
        except (LinAlgError, ValueError):
            return 1e25, np.zeros_like(theta)
        if not np.isfinite(value) or not np.all(np.isfinite(grad)):
            return 1e25, np.zeros_like(theta)
        if prior is not None:
            prior_value, prior_grad = prior.log_density(theta)
            value, grad = value + prior_value, grad + prior_grad
        return -value, -grad

    starts = [np.clip(previous.to_log(), lo, hi)]
    starts += [rng.uniform(lo, hi) for _ in range(n_restarts)]
    best_theta, best_value = None, math.inf
    for theta0 in starts:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            result = minimize(
                negative,
                theta0,
                jac=True,
                method="L-BFGS-B",
                bounds=list(zip(lo, hi, strict=True)),
                options={"maxiter": 200},
            )
        if np.isfinite(result.fun) and result.fun < best_value:
            best_theta, best_value = result.x, float(result.fun)
    if best_theta is None or best_value >= 1e24:
        log.warning("hyperparameter fit failed from every start; keeping the previous values")
        return previous
    return Hyperparameters.from_log(best_theta)
