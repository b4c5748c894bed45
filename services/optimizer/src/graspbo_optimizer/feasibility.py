"""Where trials fail: a GP classifier of feasibility, for EI x P(feasible).

A failed trial (the objective raised, returned NaN or inf, a worker reported a failed
evaluation) tells the objective GP nothing, but it tells where the objective is not defined:
a robot that collides beyond some reach, a closing that blows up. Proposals that only avoid
the failed points themselves go back next to them (a flaky objective failing for x > 0.7:
seven of twelve trials at x ~ 0.8 and failed). Constrained BO (Gelbart, Snoek & Adams 2014)
models feasibility with a GP classifier and maximises EI x P(feasible); so does this.

The classifier (Rasmussen & Williams 2006, ch. 3: probit likelihood, Laplace approximation,
Algorithms 3.1 and 3.2)::

    y_i = +1 (complete) or -1 (failed)      latent g ~ GP(m, k), k Matérn-3/2, isotropic
    p(y_i | g_i) = Phi(y_i g_i)
    P(feasible | x) = Phi(mu(x) / sqrt(1 + s^2(x)))     mu, s^2: the Laplace posterior of g(x)

The prior mean ``m`` is the probit of the smoothed feasible share ((n_ok + 1) / (n + 2)), so
that far from every trial the classifier says what the trials say on the whole, not 1/2. The
length scale and the latent variance are the pair of a small grid with the highest Laplace
marginal likelihood (eq. 3.32): the classes are few and often separable, where a gradient
fit runs off to infinite variance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import cho_solve, cholesky, solve_triangular
from scipy.special import log_ndtr, ndtri

from graspbo_optimizer.kernel import matern32

__all__ = ["FAILURE_MODELS", "FailureModel", "FeasibilityClassifier"]

Array = NDArray[np.float64]
# "constrained": EI x P(feasible) (Gelbart et al.); "pessimistic": the same, and the
# acquisition's GP believes the worst observed value at every failed point; "none": the failed
# points are only avoided.
FailureModel = Literal["pessimistic", "constrained", "none"]
FAILURE_MODELS: tuple[FailureModel, ...] = ("pessimistic", "constrained", "none")

LENGTHSCALES = (0.05, 0.1, 0.2, 0.4)  # unit box
LATENT_VARIANCES = (1.0, 9.0)
NEWTON_ITERATIONS = 50
NEWTON_TOLERANCE = 1e-8
_LOG_INV_SQRT_2PI = -0.5 * math.log(2.0 * math.pi)


def _ratio(z: Array) -> Array:
    """phi(z) / Phi(z), finite for very negative z (where it tends to -z)."""
    return np.exp(_LOG_INV_SQRT_2PI - 0.5 * z * z - log_ndtr(z))


@dataclass(frozen=True)
class _Laplace:
    """The posterior mode of the latent and what prediction needs of it."""

    lengthscale: float
    latent_variance: float
    log_evidence: float
    gradient: Array  # d log p(y | g) / d g at the mode
    sqrt_w: Array  # W^1/2, W = -d^2 log p(y | g) / d g^2 at the mode
    factor: Array  # lower Cholesky factor of B = I + W^1/2 K W^1/2


def _laplace(X: Array, y: Array, mean: float, lengthscale: float, variance: float) -> _Laplace:
    """Algorithm 3.1 with a step-halving safeguard (the probit is log-concave: Newton's
    direction always ascends, a full step may overshoot on separable classes)."""
    K = matern32(X, X, np.array([lengthscale]), variance)
    a = np.zeros(len(y))
    g = np.full(len(y), mean)

    def psi(a: Array, g: Array) -> float:
        return float(-0.5 * a @ (g - mean) + log_ndtr(y * g).sum())

    value = psi(a, g)
    for _ in range(NEWTON_ITERATIONS):
        z = y * g
        r = _ratio(z)
        grad = y * r
        sqrt_w = np.sqrt(r * r + z * r)
        L = cholesky(np.eye(len(y)) + sqrt_w[:, None] * K * sqrt_w[None, :], lower=True)
        b = sqrt_w * sqrt_w * (g - mean) + grad
        step = b - sqrt_w * cho_solve((L, True), sqrt_w * (K @ b))
        for _ in range(20):
            g_new = K @ step + mean
            new = psi(step, g_new)
            if new >= value - 1e-12:
                break
            step = 0.5 * (a + step)
        converged = abs(new - value) < NEWTON_TOLERANCE * max(1.0, abs(value))
        a, g, value = step, g_new, new
        if converged:
            break
    z = y * g
    r = _ratio(z)
    sqrt_w = np.sqrt(r * r + z * r)
    L = cholesky(np.eye(len(y)) + sqrt_w[:, None] * K * sqrt_w[None, :], lower=True)
    evidence = value - float(np.log(np.diag(L)).sum())
    return _Laplace(lengthscale, variance, evidence, y * r, sqrt_w, L)


class FeasibilityClassifier:
    """P(feasible) on the unit box from the points that completed and those that failed."""

    def __init__(
        self,
        X: Array,
        feasible: NDArray[np.bool_],
        hyperparameters: tuple[float, float] | None = None,
    ) -> None:
        """``hyperparameters``: (length scale, latent variance) to keep, in place of the
        grid's best (the grid costs eight fits; between refits one is enough)."""
        if X.ndim != 2 or len(X) != len(feasible):
            raise ValueError(f"{len(feasible)} labels for points of shape {X.shape}")
        if feasible.all() or not feasible.any():
            raise ValueError("a feasibility model needs trials of both kinds")
        self.X = np.asarray(X, dtype=float)
        self.y = np.where(feasible, 1.0, -1.0)
        share = (float(feasible.sum()) + 1.0) / (len(feasible) + 2.0)
        self.mean = float(ndtri(share))
        grid = (
            [hyperparameters]
            if hyperparameters is not None
            else [(ell, var) for ell in LENGTHSCALES for var in LATENT_VARIANCES]
        )
        fits = (_laplace(self.X, self.y, self.mean, ell, var) for ell, var in grid)
        self._fit = max(fits, key=lambda fit: fit.log_evidence)

    @property
    def lengthscale(self) -> float:
        return self._fit.lengthscale

    @property
    def latent_variance(self) -> float:
        return self._fit.latent_variance

    @property
    def hyperparameters(self) -> tuple[float, float]:
        return self._fit.lengthscale, self._fit.latent_variance

    def latent(self, U: Array) -> tuple[Array, Array]:
        """Mean and variance of the latent g at the points ``U`` (m, d): Algorithm 3.2."""
        fit = self._fit
        Ks = matern32(np.atleast_2d(U), self.X, np.array([fit.lengthscale]), fit.latent_variance)
        mu = self.mean + Ks @ fit.gradient
        v = solve_triangular(fit.factor, (fit.sqrt_w[:, None] * Ks.T), lower=True)
        var = np.maximum(fit.latent_variance - np.einsum("ij,ij->j", v, v), 0.0)
        return mu, var

    def log_probability(self, U: Array) -> Array:
        """log P(feasible) at the points ``U`` (m, d)."""
        mu, var = self.latent(U)
        return np.asarray(log_ndtr(mu / np.sqrt(1.0 + var)), dtype=float)

    def probability(self, U: Array) -> Array:
        return np.exp(self.log_probability(U))
