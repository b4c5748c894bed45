"""Expected improvement with an exploration margin (paper eqs. 12-19) and its logarithm.

Notation (all arrays of shape (m,), standardised units)::

    mu, var          posterior mean and variance of f at m points (eqs. 10-11)
    f_max            best observed value so far
    xi >= 0          exploration margin (Lizotte)
    z = (mu - f_max - xi) / sqrt(var)                                          (eq. 18)

    EI_xi = (mu - f_max - xi) Phi(z) + sqrt(var) phi(z)   if var > 0, else 0    (eq. 17)
          = sqrt(var) h(z),   h(z) = z Phi(z) + phi(z)

The paper's margin is ``xi = sigma_f_hat^2 / 100`` with ``sigma_f_hat^2 = F^T K^-1 F``
(eq. 19). graspbo takes F standardised and K = k(X, X) + sigma_n^2 I, the matrix the GP
actually factorises; :func:`exploration_margin` also offers that quantity divided by n
(the maximum-likelihood process variance, which does not grow with the number of trials)
and a fixed margin.

Why a log-EI: away from the data EI underflows to exactly 0.0 over most of the domain, so
DIRECT sees large flat ties and divides blindly. ``log EI = log sqrt(var) + log h(z)`` stays
finite and ordered down to z of about -1e150; for z < -1 it is evaluated through the scaled
complementary error function ``erfcx`` (and its asymptotic series for very negative z)
instead of subtracting two nearly equal numbers.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from numpy.typing import NDArray
from scipy.special import erfcx, ndtr

__all__ = [
    "XiMode",
    "expected_improvement",
    "exploration_margin",
    "log_expected_improvement",
    "log_h",
]

Array = NDArray[np.float64]
XiMode = Literal["paper", "per_point", "fixed"]

_LOG_SQRT_2PI = 0.5 * math.log(2 * math.pi)
_INV_SQRT_2PI = 1.0 / math.sqrt(2 * math.pi)
_INV_SQRT_2 = 1.0 / math.sqrt(2.0)
_ASYMPTOTIC_Z = -1e3


def expected_improvement(mean: Array, var: Array, f_max: float, xi: float = 0.0) -> Array:
    """EI_xi exactly as eqs. (17)-(18); 0 where the variance is 0."""
    mean = np.asarray(mean, dtype=float)
    var = np.asarray(var, dtype=float)
    sd = np.sqrt(np.maximum(var, 0.0))
    gap = mean - (f_max + xi)
    with np.errstate(divide="ignore", invalid="ignore"):
        z = np.where(sd > 0, gap / np.where(sd > 0, sd, 1.0), 0.0)
    pdf = np.exp(-0.5 * z * z) * _INV_SQRT_2PI
    ei = gap * ndtr(z) + sd * pdf
    return np.where(sd > 0, np.maximum(ei, 0.0), 0.0)


def _log_h_upper(z: Array) -> Array:  # z > -1: no cancellation
    return np.log(z * ndtr(z) + np.exp(-0.5 * z * z) * _INV_SQRT_2PI)


def _log_h_mid(z: Array) -> Array:  # -1e3 <= z <= -1
    # h(z) = exp(-z^2/2) [1/sqrt(2 pi) + z/2 erfcx(-z/sqrt 2)] for z < 0.
    return -0.5 * z * z + np.log(_INV_SQRT_2PI + 0.5 * z * erfcx(z * -_INV_SQRT_2))


def _log_h_low(z: Array) -> Array:  # z < -1e3
    # h(z) ~ phi(z) / z^2 (1 - 3/z^2 + 15/z^4) as z -> -inf.
    inv2 = 1.0 / (z * z)
    return -0.5 * z * z - _LOG_SQRT_2PI + np.log(inv2) + np.log1p(-3.0 * inv2 + 15.0 * inv2 * inv2)


def log_h(z: Array) -> Array:
    """``log(z Phi(z) + phi(z))`` without cancellation for negative z."""
    # Below -1e150, z^2 overflows; log EI is astronomically negative there anyway.
    z = np.maximum(np.asarray(z, dtype=float), -1e150)
    upper = z > -1.0
    low = z < _ASYMPTOTIC_Z
    # DIRECT's batches usually fall in one branch: skip the masked copies then.
    if not low.any():
        if upper.all():
            return _log_h_upper(z)
        if not upper.any():
            return _log_h_mid(z)
    out = np.empty_like(z)
    mid = ~(upper | low)
    out[upper] = _log_h_upper(z[upper])
    out[mid] = _log_h_mid(z[mid])
    out[low] = _log_h_low(z[low])
    return out


def log_expected_improvement(mean: Array, var: Array, f_max: float, xi: float = 0.0) -> Array:
    """``log EI_xi``: finite wherever ``var > 0`` (``-inf`` where ``var == 0``)."""
    mean = np.asarray(mean, dtype=float)
    var = np.asarray(var, dtype=float)
    positive = var > 0
    if positive.all():  # the posterior floors its variance above 0
        sd = np.sqrt(var)
        return np.log(sd) + log_h((mean - (f_max + xi)) / sd)
    sd = np.sqrt(np.where(positive, var, 1.0))
    z = (mean - (f_max + xi)) / sd
    return np.where(positive, np.log(sd) + log_h(z), -np.inf)


def exploration_margin(mode: XiMode, quadratic_form: float, n: int, fixed: float = 0.01) -> float:
    """The margin xi: ``'paper'`` = F^T K^-1 F / 100 (eq. 19), ``'per_point'`` = the same
    divided by n, ``'fixed'`` = ``fixed``."""
    if mode == "paper":
        return quadratic_form / 100.0
    if mode == "per_point":
        return quadratic_form / (100.0 * max(n, 1))
    if mode == "fixed":
        return fixed
    raise ValueError(f"unknown xi mode {mode!r}: expected paper, per_point or fixed")
