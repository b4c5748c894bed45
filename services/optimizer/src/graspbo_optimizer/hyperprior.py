"""Priors on the GP's hyperparameters (MAP fitting), and what counts as a degenerate fit.

Notation: as in :mod:`graspbo_optimizer.marginal_likelihood`; ``theta`` is the log of
``(l_1, ..., l_q, sigma_f^2, sigma_n^2)``, the observations are standardised and X lies in
the unit box [0, 1]^d. Each prior is a normal density on one component of ``theta``
(log-normal in natural units, written on the log scale the optimiser works in):

    log p(theta) = sum_j -(theta_j - m_j)^2 / (2 s_j^2) + const,
    d log p / d theta_j = -(theta_j - m_j) / s_j^2.

Named priors (``--hyperprior``):

- ``none``: flat inside the bounds, bare ML-II (what the paper's BayesOpt does).
- ``botorch``: BoTorch's dimension-scaled defaults (SingleTaskGP since 0.12, after Hvarfner
  et al. 2024): log l ~ N(sqrt(2) + log(d) / 2, 3) on every length scale, log sigma_n^2 ~
  N(-4, 1), sigma_f^2 flat.
- ``noise``: only the noise prior, log sigma_n^2 ~ N(-4, 1): small noise unless the data
  insist, which is what keeps a fit from explaining a few noisy observations as noise.

A custom term (``--lengthscale-prior`` / ``--noise-prior MEDIAN,SD``) replaces the named
prior's: log-normal with that median (natural units) and that sd of the log.

A fit is **degenerate** when a length scale or the signal variance sits on a bound, or the
noise variance on its upper one (within ``ON_BOUND`` in log space; the noise on its lower
bound is just a noise-free fit), or the noise explains at least ``NOISE_SHARE`` of the
variance: the model then says little, and its EI is no reason to stop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "HYPERPRIORS",
    "NOISE_SHARE",
    "ON_BOUND",
    "Hyperprior",
    "HyperpriorName",
    "check_prior",
    "degeneracy",
    "hyperprior",
]

Array = NDArray[np.float64]
HyperpriorName = Literal["none", "botorch", "noise"]
HYPERPRIORS: tuple[HyperpriorName, ...] = ("none", "botorch", "noise")
ON_BOUND = 1e-2
NOISE_SHARE = 0.9


@dataclass(frozen=True)
class Hyperprior:
    """Normal priors ``(mean, sd)`` on log l (each), log sigma_f^2, log sigma_n^2; None: flat."""

    log_lengthscale: tuple[float, float] | None = None
    log_signal_variance: tuple[float, float] | None = None
    log_noise_variance: tuple[float, float] | None = None

    def log_density(self, theta: Array) -> tuple[float, Array]:
        """``log p(theta)`` (up to a constant) and its gradient."""
        q = theta.shape[0] - 2
        terms = [self.log_lengthscale] * q + [self.log_signal_variance, self.log_noise_variance]
        value, grad = 0.0, np.zeros_like(theta)
        for j, term in enumerate(terms):
            if term is None:
                continue
            mean, sd = term
            z = (theta[j] - mean) / sd
            value -= 0.5 * z * z
            grad[j] = -z / sd
        return value, grad


def hyperprior(
    name: str,
    dim: int,
    lengthscale: tuple[float, float] | None = None,
    noise_variance: tuple[float, float] | None = None,
) -> Hyperprior | None:
    """The named prior for a ``dim``-dimensional space (None for a flat ``none``).

    ``lengthscale`` / ``noise_variance``, as ``(median, sd of the log)`` in natural units,
    replace (or, for ``none``, add) that term of the named prior."""
    for label, term in (("length-scale", lengthscale), ("noise", noise_variance)):
        if term is not None:
            check_prior(label, term)
    if name not in HYPERPRIORS:
        raise ValueError(f"unknown hyperprior {name!r}: expected one of {', '.join(HYPERPRIORS)}")
    log_l: tuple[float, float] | None = None
    log_noise: tuple[float, float] | None = None
    if name in ("noise", "botorch"):
        log_noise = (-4.0, 1.0)
    if name == "botorch":
        log_l = (math.sqrt(2.0) + 0.5 * math.log(dim), math.sqrt(3.0))
    if lengthscale is not None:
        log_l = (math.log(lengthscale[0]), lengthscale[1])
    if noise_variance is not None:
        log_noise = (math.log(noise_variance[0]), noise_variance[1])
    if log_l is None and log_noise is None:
        return None
    return Hyperprior(log_lengthscale=log_l, log_noise_variance=log_noise)


def check_prior(label: str, term: tuple[float, float]) -> None:
    """A prior term is ``(median, sd)``, both finite and positive."""
    if len(term) != 2 or not all(math.isfinite(v) and v > 0 for v in term):
        raise ValueError(
            f"{label} prior {term!r}: expected MEDIAN,SD with both numbers finite and > 0 "
            "(median in natural units, SD of its logarithm)"
        )


def degeneracy(theta: Array, box: list[tuple[float, float]]) -> str | None:
    """Why a fit ``theta`` (log space) inside ``box`` is degenerate, or None when it is not."""
    names = ["length scale"] * (theta.shape[0] - 2) + ["signal variance", "noise variance"]
    for name, value, (lo, hi) in zip(names, theta, box, strict=True):
        # The noise on its lower bound is a noise-free fit, not a collapsed one.
        low = value <= lo + ON_BOUND and name != "noise variance"
        if low or value >= hi - ON_BOUND:
            return f"{name} {math.exp(value):.3g} on its {'lower' if low else 'upper'} bound"
    signal, noise = math.exp(theta[-2]), math.exp(theta[-1])
    share = noise / (signal + noise)
    if share >= NOISE_SHARE:
        return f"noise explains {100 * share:.0f} % of the variance"
    return None
