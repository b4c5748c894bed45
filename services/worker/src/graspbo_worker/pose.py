"""Grasp parameters -> the hand's commanded palm pose in the object frame (pure NumPy).

Notation: ``a`` = approach direction (unit, from the hand towards the object); ``R`` =
rotation hand -> object frame, whose columns are the hand's x, y, z axes; ``c`` = palm
centre (origin of the hand frame). The object frame has its origin at the centre of mass
and +z up (see :mod:`graspbo_common.objects` for the parameters' meaning).

    a = (cos e cos z, cos e sin z, -sin e)                 azimuth z, elevation e
    R = Rz(z) Ry(e) R0 Rz(roll),  R0 = [[0, 0, 1], [0, -1, 0], [1, 0, 0]]
    h = max_v (-a . v)                                     support of the object along -a
    o = offset ez + lateral Rz(z) ey,   o' = o - (a . o) a
    c = o' - (h + distance) a

``R0`` maps the hand's z (palm normal) to +x, its x (F1 -> F2) to +z and its y (towards F3)
to -y: the closing plane is horizontal, F1 below F2, F3 on the -y side. Hence
``min_v a . (v - c) = distance``: the gap from the palm plane to the object's bounding plane.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "DEFAULTS",
    "PoseNoise",
    "apply_noise",
    "approach_direction",
    "matrix_to_quaternion",
    "palm_pose",
    "quaternion_to_matrix",
    "rotation_vector_to_matrix",
]

DEFAULTS: dict[str, float] = {
    "distance_m": 0.0,
    "offset_m": 0.0,
    "lateral_m": 0.0,
    "azimuth_rad": 0.0,
    "elevation_rad": 0.0,
    "roll_rad": 0.0,
    "spread_rad": 0.0,
}

_R0 = np.array([[0.0, 0.0, 1.0], [0.0, -1.0, 0.0], [1.0, 0.0, 0.0]])

Matrix = NDArray[np.float64]


def _rz(angle: float) -> Matrix:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _ry(angle: float) -> Matrix:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def approach_direction(azimuth_rad: float, elevation_rad: float) -> Matrix:
    ce = math.cos(elevation_rad)
    return np.array(
        [ce * math.cos(azimuth_rad), ce * math.sin(azimuth_rad), -math.sin(elevation_rad)]
    )


def palm_pose(params: Mapping[str, float], vertices: Matrix) -> tuple[Matrix, Matrix]:
    """``(c, R)``: palm centre and hand rotation for ``params`` (missing ones default to 0)
    and an object given by its ``vertices`` (object frame, (n, 3))."""
    p = {**DEFAULTS, **params}
    azimuth, elevation = p["azimuth_rad"], p["elevation_rad"]
    rotation = _rz(azimuth) @ _ry(elevation) @ _R0 @ _rz(p["roll_rad"])
    a = rotation[:, 2]
    support = float(np.max(vertices @ -a))
    o = np.array([0.0, 0.0, p["offset_m"]]) + p["lateral_m"] * _rz(azimuth)[:, 1]
    o = o - (a @ o) * a
    centre = o - (support + p["distance_m"]) * a
    return centre, rotation


def rotation_vector_to_matrix(w: Matrix) -> Matrix:
    """Rodrigues: exp([w]x) = I + sin t K + (1 - cos t) K², t = |w|, K = [w / t]x."""
    t = float(np.linalg.norm(w))
    if t < 1e-12:
        return np.eye(3)
    k = w / t
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + math.sin(t) * kx + (1 - math.cos(t)) * (kx @ kx)


def matrix_to_quaternion(m: Matrix) -> tuple[float, float, float, float]:
    """Rotation matrix -> unit quaternion (x, y, z, w), w >= 0 (Shepperd's method)."""
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    if trace > 0:
        s = 2.0 * math.sqrt(1.0 + trace)
        q = (
            (m[2, 1] - m[1, 2]) / s,
            (m[0, 2] - m[2, 0]) / s,
            (m[1, 0] - m[0, 1]) / s,
            s / 4,
        )
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = (s / 4, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s, (m[2, 1] - m[1, 2]) / s)
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = ((m[0, 1] + m[1, 0]) / s, s / 4, (m[1, 2] + m[2, 1]) / s, (m[0, 2] - m[2, 0]) / s)
    else:
        s = 2.0 * math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = ((m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, s / 4, (m[1, 0] - m[0, 1]) / s)
    x, y, z, w = q
    n = math.sqrt(x * x + y * y + z * z + w * w)
    sign = 1.0 if w >= 0 else -1.0
    return (sign * x / n, sign * y / n, sign * z / n, sign * w / n)


def quaternion_to_matrix(q: tuple[float, float, float, float] | Matrix) -> Matrix:
    x, y, z, w = (float(v) for v in q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


@dataclass(frozen=True)
class PoseNoise:
    """Gaussian execution noise: palm position (σ per axis, m), palm rotation (σ per axis of
    a rotation vector, rad) and additive noise on the measured quality."""

    position_sigma_m: float = 0.0
    rotation_sigma_rad: float = 0.0
    output_sigma: float = 0.0

    def __post_init__(self) -> None:
        from graspbo_common.space import ParameterError

        for name in ("position_sigma_m", "rotation_sigma_rad", "output_sigma"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ParameterError(f"noise {name}={value}: expected a finite value >= 0")

    @property
    def is_zero(self) -> bool:
        return self.position_sigma_m == self.rotation_sigma_rad == self.output_sigma == 0


def apply_noise(
    centre: Matrix, rotation: Matrix, noise: PoseNoise, rng: np.random.Generator
) -> tuple[Matrix, Matrix, float]:
    """Executed pose ``(c + δc, exp([δw]x) R)`` and the output noise sample, drawn in a fixed
    order (position, rotation, output) so that one seed gives one trial."""
    dc = rng.normal(0.0, 1.0, 3) * noise.position_sigma_m
    dw = rng.normal(0.0, 1.0, 3) * noise.rotation_sigma_rad
    dq = float(rng.normal(0.0, 1.0)) * noise.output_sigma
    return centre + dc, rotation_vector_to_matrix(dw) @ rotation, dq
