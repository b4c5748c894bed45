"""Synthetic objectives with known optima, for tests and benchmarks.

Each is the classic minimisation benchmark posed as maximisation of its negation, so that
every objective in graspbo is maximised like grasp quality is. Known optima (of the negated
function, i.e. maxima):

========================  ====  ======================  ==========================================
name                      d     domain                  maximum of -f (argmax)
========================  ====  ======================  ==========================================
``branin``                2     x1 in [-5, 10],         -0.397887 at (-pi, 12.275), (pi, 2.275),
                                x2 in [0, 15]           (9.42478, 2.475)
``six_hump_camel``        2     x1 in [-3, 3],          1.031628 at (0.0898, -0.7126),
                                x2 in [-2, 2]           (-0.0898, 0.7126)
``hartmann3``             3     [0, 1]^3                3.862782 at (0.114614, 0.555649, 0.852547)
``hartmann6``             6     [0, 1]^6                3.322368 at (0.20169, 0.150011, 0.476874,
                                                        0.275332, 0.311652, 0.6573)
========================  ====  ======================  ==========================================
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from graspbo_common.objective_types import Objective
from graspbo_common.space import Parameter, ParameterSpace

__all__ = ["SYNTHETIC", "branin", "hartmann3", "hartmann6", "six_hump_camel"]


def _branin(p: Mapping[str, float]) -> float:
    x1, x2 = p["x1"], p["x2"]
    b, c = 5.1 / (4 * math.pi**2), 5 / math.pi
    r, s, t = 6.0, 10.0, 1 / (8 * math.pi)
    return -((x2 - b * x1**2 + c * x1 - r) ** 2 + s * (1 - t) * math.cos(x1) + s)


def _six_hump_camel(p: Mapping[str, float]) -> float:
    x1, x2 = p["x1"], p["x2"]
    return -((4 - 2.1 * x1**2 + x1**4 / 3) * x1**2 + x1 * x2 + (-4 + 4 * x2**2) * x2**2)


_H3_A = np.array([[3.0, 10, 30], [0.1, 10, 35], [3.0, 10, 30], [0.1, 10, 35]])
_H3_P = 1e-4 * np.array(
    [[3689, 1170, 2673], [4699, 4387, 7470], [1091, 8732, 5547], [381, 5743, 8828]]
)
_H6_A = np.array(
    [
        [10, 3, 17, 3.5, 1.7, 8],
        [0.05, 10, 17, 0.1, 8, 14],
        [3, 3.5, 1.7, 10, 17, 8],
        [17, 8, 0.05, 10, 0.1, 14],
    ]
)
_H6_P = 1e-4 * np.array(
    [
        [1312, 1696, 5569, 124, 8283, 5886],
        [2329, 4135, 8307, 3736, 1004, 9991],
        [2348, 1451, 3522, 2883, 3047, 6650],
        [4047, 8828, 8732, 5743, 1091, 381],
    ]
)
_H_ALPHA = np.array([1.0, 1.2, 3.0, 3.2])


def _hartmann(x: np.ndarray, A: np.ndarray, P: np.ndarray) -> float:
    inner = np.sum(A * (x[None, :] - P) ** 2, axis=1)
    return float(np.sum(_H_ALPHA * np.exp(-inner)))


def _hartmann3(p: Mapping[str, float]) -> float:
    return _hartmann(np.array([p["x1"], p["x2"], p["x3"]]), _H3_A, _H3_P)


def _hartmann6(p: Mapping[str, float]) -> float:
    return _hartmann(np.array([p[f"x{i}"] for i in range(1, 7)]), _H6_A, _H6_P)


def _box(*bounds: tuple[float, float]) -> ParameterSpace:
    return ParameterSpace.of(
        Parameter(f"x{i}", lo, hi) for i, (lo, hi) in enumerate(bounds, start=1)
    )


branin = Objective(
    name="branin",
    function=_branin,
    space=_box((-5.0, 10.0), (0.0, 15.0)),
    optimum=-0.397887,
    argmax=(
        {"x1": -math.pi, "x2": 12.275},
        {"x1": math.pi, "x2": 2.275},
        {"x1": 9.42478, "x2": 2.475},
    ),
)
six_hump_camel = Objective(
    name="six_hump_camel",
    function=_six_hump_camel,
    space=_box((-3.0, 3.0), (-2.0, 2.0)),
    optimum=1.031628,
    argmax=({"x1": 0.0898, "x2": -0.7126}, {"x1": -0.0898, "x2": 0.7126}),
)
hartmann3 = Objective(
    name="hartmann3",
    function=_hartmann3,
    space=_box(*[(0.0, 1.0)] * 3),
    optimum=3.862782,
    argmax=({"x1": 0.114614, "x2": 0.555649, "x3": 0.852547},),
)
hartmann6 = Objective(
    name="hartmann6",
    function=_hartmann6,
    space=_box(*[(0.0, 1.0)] * 6),
    optimum=3.322368,
    argmax=(
        dict(
            zip(
                [f"x{i}" for i in range(1, 7)],
                [0.20169, 0.150011, 0.476874, 0.275332, 0.311652, 0.6573],
                strict=True,
            )
        ),
    ),
)

SYNTHETIC: dict[str, Objective] = {
    o.name: o for o in (branin, six_hump_camel, hartmann3, hartmann6)
}
