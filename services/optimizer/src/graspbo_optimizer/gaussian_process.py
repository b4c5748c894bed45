"""Gaussian-process regression with Gaussian noise: the posterior of paper eqs. (9)-(11).

Notation (shapes)::

    X: (n, d)        observed points, unit cube          F: (n,)   observed values (standardised)
    Xs: (m, d)       prediction points                    K = k(X, X): (n, n)
    Ky = K + sigma_n^2 I                                  L: (n, n) lower Cholesky factor of Ky
    alpha = Ky^-1 F = L^T \\ (L \\ F): (n,)               Ks = k(Xs, X): (m, n)

Posterior of the latent quality f at Xs (eqs. 10 and 11, diagonal only)::

    mu(Xs)     = Ks alpha
    Sigma(Xs)  = sigma_f^2 - sum_j v_j^2,   v = L \\ Ks^T = L^-1 Ks^T

graspbo never forms ``Ky^-1``: a Cholesky factor costs n^3/3 once, every solve after it costs
n^2, and it stays accurate where an explicit inverse of a near-singular Ky does not. A small
jitter on the diagonal (grown until the factorisation succeeds) keeps repeated or
near-identical points from breaking it. Adding one observation extends the factor by one row
in O(n^2) (:meth:`GaussianProcess.with_observation`) instead of refactorising in O(n^3).

The variance needs ``v`` for every candidate DIRECT proposes, a few dozen at a time, so the
GP keeps the inverse *factor* ``L^-1`` in place of ``L`` (triangular, from LAPACK ``trtri``
after the factorisation, extended by one row per observation): ``v = L^-1 Ks^T`` is then one
BLAS ``trmm``, which does
the same n^2 m flops as the triangular solve at about twice its speed for small m
(``bench/bench_optimizer.py``). ``L^-1`` only ever multiplies, it is never inverted again, and
``Sigma`` stays ``sigma_f^2 - |v|^2`` with the solve's accuracy (tested against it).

The prior mean is zero, as in the paper; the optimiser feeds standardised observations
(zero sample mean, unit sample variance) so that zero is a neutral prior.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import LinAlgError, blas, cholesky, lapack, solve_triangular

from graspbo_optimizer.kernel import matern32, matern32_of_scaled

__all__ = ["GaussianProcess", "Hyperparameters"]

Array = NDArray[np.float64]
_JITTER = 1e-10
_MAX_JITTER = 1e-4


@dataclass(frozen=True)
class Hyperparameters:
    """Length scale(s) l (one, or one per axis for ARD), signal variance, noise variance."""

    lengthscales: Array
    signal_variance: float
    noise_variance: float

    @property
    def ard(self) -> bool:
        return self.lengthscales.shape[0] > 1

    def per_axis(self, d: int) -> Array:
        """The length scales broadcast to one per axis."""
        return np.broadcast_to(self.lengthscales, (d,)).astype(float)

    def to_log(self) -> Array:
        return np.log(
            np.concatenate([self.lengthscales, [self.signal_variance, self.noise_variance]])
        )

    @classmethod
    def from_log(cls, theta: Array) -> Hyperparameters:
        v = np.exp(np.asarray(theta, dtype=float))
        return cls(
            lengthscales=v[:-2].copy(), signal_variance=float(v[-2]), noise_variance=float(v[-1])
        )

    def to_dict(self) -> dict[str, float | list[float]]:
        ls = [float(v) for v in self.lengthscales]
        return {
            "lengthscale": ls if len(ls) > 1 else ls[0],
            "signal_variance": self.signal_variance,
            "noise_variance": self.noise_variance,
        }


def _cholesky_with_jitter(Ky: Array, scale: float) -> tuple[Array, float]:
    jitter = _JITTER * scale
    n = Ky.shape[0]
    while True:
        try:
            return cholesky(Ky + jitter * np.eye(n), lower=True, check_finite=False), jitter
        except LinAlgError:
            if jitter > _MAX_JITTER * scale:
                raise
            jitter *= 10.0


@dataclass(frozen=True)
class GaussianProcess:
    """The posterior of a zero-mean GP given standardised observations ``F`` at ``X``.

    It keeps ``L^-1`` rather than ``L``: every later use (prediction, one more observation,
    new values, eq. 19) is a product with the inverse factor, and a grown GP then copies one
    n x n array instead of two.
    """

    X: Array
    F: Array
    hyperparameters: Hyperparameters
    L_inv: Array = field(repr=False)
    alpha: Array = field(repr=False)
    jitter: float = 0.0

    @classmethod
    def fit(cls, X: Array, F: Array, hyperparameters: Hyperparameters) -> GaussianProcess:
        """Condition on ``(X, F)``: one Cholesky factorisation, O(n^3)."""
        X = np.atleast_2d(np.asarray(X, dtype=float))
        F = np.asarray(F, dtype=float).reshape(-1)
        hp = hyperparameters
        K = matern32(X, X, hp.per_axis(X.shape[1]), hp.signal_variance)
        K[np.diag_indices_from(K)] += hp.noise_variance
        L, jitter = _cholesky_with_jitter(K, hp.signal_variance)
        alpha = _solve_cholesky(L, F)
        return cls(
            X=X, F=F, hyperparameters=hp, L_inv=_inverse_factor(L), alpha=alpha, jitter=jitter
        )

    @property
    def n(self) -> int:
        return self.X.shape[0]

    def cholesky_factor(self) -> Array:
        """The Cholesky factor ``L`` of ``Ky``, recomputed from ``L^-1`` (for inspection)."""
        return _inverse_factor(self.L_inv)

    def with_observation(self, x: Array, f: float) -> GaussianProcess:
        """The posterior after one more observation, by extending the factor by one row: O(n^2).

        ``[[L, 0], [l^T, l_nn]]`` with ``l = L \\ k(X, x)`` and
        ``l_nn = sqrt(k(x, x) + sigma_n^2 - l^T l)`` is the factor of the enlarged ``Ky``; its
        inverse is ``[[L^-1, 0], [-l^T L^-1 / l_nn, 1 / l_nn]]``.
        """
        hp = self.hyperparameters
        x = np.asarray(x, dtype=float).reshape(1, -1)
        k_vec = self.cross_covariance(x)[0]
        l_vec = self.L_inv @ k_vec
        c = hp.signal_variance + hp.noise_variance + self.jitter
        # A repeated point with tiny noise can round l_nn^2 to <= 0: floor it as jitter would.
        l_nn = float(np.sqrt(max(c - l_vec @ l_vec, _JITTER * hp.signal_variance)))
        n = self.n
        L_inv = np.empty((n + 1, n + 1), order="F")
        L_inv[:n, :n] = self.L_inv
        L_inv[:n, n] = 0.0
        L_inv[n, :n] = -(l_vec @ self.L_inv) / l_nn
        L_inv[n, n] = 1.0 / l_nn
        F = np.append(self.F, f)
        return GaussianProcess(
            X=np.vstack([self.X, x]),
            F=F,
            hyperparameters=hp,
            L_inv=L_inv,
            alpha=_inverse_solve(L_inv, F),
            jitter=self.jitter,
        )

    def with_values(self, F: Array) -> GaussianProcess:
        """The same points with new standardised values: O(n^2), the factor is unchanged."""
        F = np.asarray(F, dtype=float).reshape(-1)
        return GaussianProcess(
            X=self.X,
            F=F,
            hyperparameters=self.hyperparameters,
            L_inv=self.L_inv,
            alpha=_inverse_solve(self.L_inv, F),
            jitter=self.jitter,
        )

    def _scaled_data(self) -> tuple[Array, Array]:
        # X / l is the same for every prediction batch: compute it once.
        cached = self.__dict__.get("_scaled")
        if cached is None:
            ls = self.hyperparameters.per_axis(self.X.shape[1])
            cached = (ls, self.X / ls)
            object.__setattr__(self, "_scaled", cached)
        return cached

    def cross_covariance(self, Xs: Array) -> Array:
        """``k(Xs, X)``, shape (m, n), the same values as :func:`matern32`."""
        ls, scaled = self._scaled_data()
        return matern32_of_scaled(Xs / ls, scaled, self.hyperparameters.signal_variance)

    def posterior(self, Xs: Array) -> tuple[Array, Array]:
        """Posterior mean and variance of the latent f at ``Xs`` (eqs. 10-11), shapes (m,)."""
        hp = self.hyperparameters
        Xs = np.atleast_2d(np.asarray(Xs, dtype=float))
        Ks = self.cross_covariance(Xs)
        mean = Ks @ self.alpha
        # Ks.T is Fortran-ordered already and used up: trmm overwrites it in place.
        v = blas.dtrmm(1.0, self.L_inv, Ks.T, lower=1, overwrite_b=1)
        var = hp.signal_variance - np.einsum("ij,ij->j", v, v)
        # Rounding can leave a tiny negative variance at an observed point.
        np.maximum(var, 1e-12 * hp.signal_variance, out=var)
        return mean, var

    def quadratic_form(self) -> float:
        """``F^T Ky^-1 F``: the paper's estimate of the process variance, eq. (19)."""
        z = self.L_inv @ self.F
        return float(z @ z)


def _inverse_factor(L: Array) -> Array:
    """The inverse of a lower-triangular matrix (LAPACK trtri), Fortran-ordered for BLAS."""
    if L.shape[0] == 0:
        return np.empty((0, 0), order="F")
    inv, info = lapack.dtrtri(L, lower=1)
    if info != 0:
        raise LinAlgError(f"triangular inverse failed (info={info})")
    return np.asfortranarray(np.tril(inv))


def _inverse_solve(L_inv: Array, b: Array) -> Array:
    """``Ky^-1 b = L^-T (L^-1 b)`` by two products with the inverse factor."""
    return L_inv.T @ (L_inv @ b)


def _solve_cholesky(L: Array, b: Array) -> Array:
    z = solve_triangular(L, b, lower=True, check_finite=False)
    return solve_triangular(L, z, lower=True, trans="T", check_finite=False)
