"""The Matérn-3/2 covariance function (paper eq. 4) and its hyperparameter derivatives.

Notation (shapes)::

    X1: (n1, d)   X2: (n2, d)        points of the unit cube
    lengthscales: (d,)               l_i; isotropic kernels repeat one l over all d
    signal_variance: ()              sigma_f^2
    s = sqrt(3) * r                  with r^2 = sum_i ((x_i - x'_i) / l_i)^2   (eq. 5, scaled)
    K: (n1, n2)                      K[a, b] = k(X1[a], X2[b])

The paper's kernel, eq. (4), is ``K(r) = (1 + sqrt(3) r / l) exp(-sqrt(3) r / l)``; graspbo
multiplies it by a signal variance so the GP can match the scale of the observations::

    k(x, x') = sigma_f^2 (1 + s) exp(-s)

Derivatives, used by the marginal-likelihood gradient (log-space hyperparameters)::

    dk / dlog sigma_f^2 = k
    dk / dlog l_i       = 3 sigma_f^2 exp(-s) ((x_i - x'_i) / l_i)^2
    (isotropic: dk / dlog l = sigma_f^2 s^2 exp(-s))
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.distance import cdist

__all__ = ["matern32", "matern32_gradients", "matern32_of_scaled"]

Array = NDArray[np.float64]
SQRT3 = float(np.sqrt(3.0))


def matern32_of_scaled(A: Array, B: Array, signal_variance: float) -> Array:
    """Matérn-3/2 covariance of points already divided by their length scales."""
    # In place on one (n1, n2) array and its exponential: prediction calls this ~50 times
    # per proposal.
    s = cdist(A, B)
    s *= SQRT3
    k = np.negative(s)
    np.exp(k, out=k)
    s += 1.0
    k *= s
    k *= signal_variance
    return k


def matern32(X1: Array, X2: Array, lengthscales: Array, signal_variance: float) -> Array:
    """Matérn-3/2 covariance matrix ``sigma_f^2 (1 + s) exp(-s)``, ``s = sqrt(3) r`` (eq. 4)."""
    return matern32_of_scaled(X1 / lengthscales, X2 / lengthscales, signal_variance)


def matern32_gradients(
    X: Array, lengthscales: Array, signal_variance: float, ard: bool
) -> tuple[Array, list[Array]]:
    """K(X, X) and its derivatives with respect to the log length scale(s).

    Returns ``(K, [dK/dlog l_1, ..., dK/dlog l_d])`` for ARD or ``(K, [dK/dlog l])`` for the
    isotropic kernel. ``dK/dlog sigma_f^2`` is ``K`` itself and is not repeated.
    """
    diffs = (X[:, None, :] - X[None, :, :]) / lengthscales  # (n, n, d)
    sq = np.einsum("abi,abi->ab", diffs, diffs)
    s = SQRT3 * np.sqrt(sq)
    e = np.exp(-s)
    K = signal_variance * (1.0 + s) * e
    if not ard:
        return K, [signal_variance * s * s * e]
    return K, [3.0 * signal_variance * e * diffs[:, :, i] ** 2 for i in range(X.shape[1])]
