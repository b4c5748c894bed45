"""Where the first trials go before the GP has anything to say.

* ``random`` — the paper's x0: uniform in the unit cube.
* ``center`` — the centre of the cube first, then a scrambled Sobol sequence.
* ``sobol``  — a scrambled Sobol sequence (low discrepancy: no two early trials bunch up).
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import NDArray
from scipy.stats import qmc

__all__ = ["InitialDesign", "initial_points"]

InitialDesign = Literal["random", "center", "sobol"]


def initial_points(
    design: InitialDesign, n: int, dim: int, rng: np.random.Generator
) -> NDArray[np.float64]:
    """``n`` points of ``[0, 1]^dim`` for the initial design, shape (n, dim)."""
    if n <= 0:
        return np.empty((0, dim))
    if design == "random":
        return rng.uniform(0.0, 1.0, size=(n, dim))
    if design in ("sobol", "center"):
        sobol = qmc.Sobol(d=dim, scramble=True, seed=rng)
        # Sobol balance holds for powers of two; draw that many and keep the first n.
        points = sobol.random(2 ** int(np.ceil(np.log2(max(n, 1)))))[:n]
        if design == "center":
            points = np.vstack([np.full((1, dim), 0.5), points[: n - 1]])
        return points
    raise ValueError(f"unknown initial design {design!r}: expected random, center or sobol")
