"""The paper's seven objects (Table I) and the grasp parameter space of each.

This module is the single source of truth for the objects' geometry: the asset script
(``graspbo assets``) builds the meshes from these specs, and the optimiser reads the grasp
spaces from here without importing the simulator (NumPy only).

Object frame: origin at the object's centre of mass, +z up (the objects stand on their
base). Sizes are in metres and fit OpenRAVE's BarrettHand: every width across the closing
direction is below the 0.076 m gap between the open (flat) proximal links, so an object in
front of the palm does not start inside the hand, and every depth along the approach is
within the closing fingers' reach.

Grasp geometry (shared with ``graspbo_worker.simulator``)
---------------------------------------------------------
The hand approaches horizontally along ``a = (cos e cos z, cos e sin z, -sin e)`` (azimuth
``z = azimuth_rad``, elevation ``e = elevation_rad``; default ``a = +x``: the hand sits on the
-x side looking at the object). The palm normal points along ``a``. The fingers' closing plane
is horizontal at zero roll: F3 on one side, F1 and F2 above each other on the other side, so
``offset_m`` slides the hand up and down the object.

- ``distance_m`` = gap from the palm surface to the object's bounding plane perpendicular to
  ``a`` (0 = the palm touches the object's foremost point).
- ``offset_m`` = vertical offset of the palm centre from the centre of mass.
- ``lateral_m`` = horizontal offset of the palm centre across the approach axis.
- ``roll_rad`` = rotation of the hand about the approach axis.
- ``spread_rad`` = BarrettHand spread of F1 and F2 (0 = F1, F2 opposite F3).

Bounds (derived from the hand, ``graspbo_worker.hand``; tests check both numbers against
its kinematics):

- ``distance_m`` in ``[0, REACH_M + 0.005]``. ``REACH_M`` is the farthest any point of a
  closing finger gets along the approach axis in front of the palm surface: 0.105 m, the
  distal link's tip at JF = 58° (rigid coupling; breakaway reaches no farther). An object
  whose foremost point is farther than that can never be touched, so the far end of the
  range is just out of reach and the whole reachable band is inside it.
- ``offset_m`` and ``lateral_m`` cover the object's extent plus ``HAND_HALF_WIDTH_M + 0.01``
  on both sides: the hand's half-width across the closing plane at spread 0 is 0.038 m
  (the palm box; F1/F2's links and knuckles reach 0.037), so at both ends of the range the
  hand passes 1 cm beside the object.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any, Literal, Protocol

import numpy as np
from numpy.typing import NDArray

from graspbo_common.errors import GraspboError
from graspbo_common.hands import DEFAULT_HAND, HANDS, HandSpec, get_hand
from graspbo_common.space import Parameter, ParameterError, ParameterSpace

__all__ = [
    "HAND_HALF_WIDTH_M",
    "OBJECTS",
    "OBJECT_NAMES",
    "PARAMETER_NAMES",
    "REACH_M",
    "Cuboid",
    "Cylinder",
    "Mug",
    "ObjectSpec",
    "Solid",
    "Sphere",
    "StarPrism",
    "UnknownObjectError",
    "WineGlass",
    "describe",
    "executed_noise_sd",
    "get_object",
    "grasp_space",
    "object_bounds",
    "validate_grasp",
]

# The Barrett hand's reach and half-width (see the module docstring and graspbo_common.hands).
REACH_M = HANDS["barrett"].reach_m
HAND_HALF_WIDTH_M = HANDS["barrett"].half_width_m

PARAMETER_NAMES = (
    "distance_m",
    "offset_m",
    "lateral_m",
    "azimuth_rad",
    "elevation_rad",
    "roll_rad",
    "spread_rad",
)

Vec3 = NDArray[np.float64]


class UnknownObjectError(GraspboError, KeyError):
    """An object name that is not in the catalogue."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0])


def _revolved_centroid_z(profile: NDArray[np.float64]) -> tuple[float, float]:
    """Volume and centroid height of the solid swept by a closed (r, z) polygon about z.

    Pappus: V = 2π ∫∫ r dA, z̄ = ∫∫ z r dA / ∫∫ r dA, integrated exactly over the polygon
    by splitting it into triangles with the origin (signed areas).
    """
    r, z = profile[:, 0], profile[:, 1]
    r1, z1 = np.roll(r, -1), np.roll(z, -1)
    cross = r * z1 - r1 * z  # twice the signed triangle area (origin, p_i, p_i+1)
    # ∫∫ r dA and ∫∫ z r dA over a triangle with a vertex at the origin.
    int_r = np.sum(cross * (r + r1)) / 6.0
    int_zr = np.sum(cross * (2 * r * z + r * z1 + r1 * z + 2 * r1 * z1)) / 24.0
    return float(2 * math.pi * abs(int_r)), float(int_zr / int_r)


@dataclass(frozen=True)
class Sphere:
    name: str
    radius_m: float
    kind: Literal["sphere"] = "sphere"

    def base_com(self) -> Vec3:
        return np.zeros(3)

    def base_bounds(self) -> tuple[Vec3, Vec3]:
        r = self.radius_m
        return np.full(3, -r), np.full(3, r)


@dataclass(frozen=True)
class Cylinder:
    """Upright circular cylinder, base at z = 0."""

    name: str
    radius_m: float
    height_m: float
    kind: Literal["cylinder"] = "cylinder"

    def base_com(self) -> Vec3:
        return np.array([0.0, 0.0, self.height_m / 2])

    def base_bounds(self) -> tuple[Vec3, Vec3]:
        r = self.radius_m
        return np.array([-r, -r, 0.0]), np.array([r, r, self.height_m])


@dataclass(frozen=True)
class Cuboid:
    """Box ``size_m`` (x, y, z) centred at the origin, turned by ``yaw_rad`` about +z."""

    name: str
    size_m: tuple[float, float, float]
    yaw_rad: float = 0.0
    kind: Literal["cuboid"] = "cuboid"

    def corners(self) -> NDArray[np.float64]:
        half = np.asarray(self.size_m) / 2
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        return (signs * half) @ rot.T

    def base_com(self) -> Vec3:
        return np.zeros(3)

    def base_bounds(self) -> tuple[Vec3, Vec3]:
        corners = self.corners()
        return corners.min(axis=0), corners.max(axis=0)


@dataclass(frozen=True)
class Mug:
    """Open cylindrical cup (base at z = 0) with a loop handle on the side.

    The handle is a torus (centre-line radius ``handle_radius_m``, tube radius
    ``handle_tube_m``) in the vertical plane through the axis at azimuth ``handle_yaw_rad``,
    centred on the outer wall at mid-height; the part inside the wall is cut away.
    ``handle_yaw_rad = π`` turns the handle towards the approaching hand (-x).
    """

    name: str
    outer_radius_m: float
    wall_m: float
    bottom_m: float
    height_m: float
    handle_radius_m: float
    handle_tube_m: float
    handle_yaw_rad: float = math.pi
    kind: Literal["mug"] = "mug"

    def profile(self) -> NDArray[np.float64]:
        """Closed (r, z) polygon of the cup, revolved about z (outer wall, rim, inner wall)."""
        ro, ri = self.outer_radius_m, self.outer_radius_m - self.wall_m
        return np.array(
            [
                (0.0, 0.0),
                (ro, 0.0),
                (ro, self.height_m),
                (ri, self.height_m),
                (ri, self.bottom_m),
                (0.0, self.bottom_m),
            ]
        )

    def handle_direction(self) -> Vec3:
        return np.array([math.cos(self.handle_yaw_rad), math.sin(self.handle_yaw_rad), 0.0])

    def base_com(self) -> Vec3:
        """Cup by Pappus (exact); handle as the half torus outside the wall (approximate:
        the wall's curvature moves it by well under a millimetre)."""
        cup_volume, cup_z = _revolved_centroid_z(self.profile())
        big_r, r = self.handle_radius_m, self.handle_tube_m
        handle_volume = math.pi * r**2 * math.pi * big_r
        # Centroid of a half torus from its centre: (4 R² + r²) / (2 π R) along the loop.
        reach = (4 * big_r**2 + r**2) / (2 * math.pi * big_r)
        handle = self.handle_direction() * (self.outer_radius_m + reach)
        handle[2] = self.height_m / 2
        cup = np.array([0.0, 0.0, cup_z])
        return (cup * cup_volume + handle * handle_volume) / (cup_volume + handle_volume)

    def base_bounds(self) -> tuple[Vec3, Vec3]:
        ro = self.outer_radius_m
        tip = self.handle_direction() * (ro + self.handle_radius_m + self.handle_tube_m)
        lo = np.minimum(np.array([-ro, -ro, 0.0]), tip)
        hi = np.maximum(np.array([ro, ro, self.height_m]), tip)
        return lo, hi


@dataclass(frozen=True)
class WineGlass:
    """Base disc, thin stem and a hollow bowl open at the top, as one revolved profile.

    The bowl's outside is a quarter ellipse from the stem to its widest radius
    ``bowl_radius_m`` at 60 % of its height, then narrows to ``rim_radius_m``; its inside
    is the outside moved ``wall_m`` inwards, above a solid bowl bottom.
    """

    name: str
    base_radius_m: float
    base_thickness_m: float
    stem_radius_m: float
    stem_height_m: float
    bowl_radius_m: float
    rim_radius_m: float
    bowl_height_m: float
    wall_m: float
    samples: int = 10
    kind: Literal["wine_glass"] = "wine_glass"

    def _bowl_outside(self) -> NDArray[np.float64]:
        z0 = self.base_thickness_m + self.stem_height_m
        belly = 0.6 * self.bowl_height_m
        t = np.linspace(0.0, math.pi / 2, self.samples)
        lower = np.column_stack(
            [
                self.stem_radius_m + (self.bowl_radius_m - self.stem_radius_m) * np.sin(t),
                z0 + belly * (1 - np.cos(t)),
            ]
        )
        s = np.linspace(0.0, 1.0, self.samples // 2 + 1)[1:]
        upper = np.column_stack(
            [
                self.bowl_radius_m - (self.bowl_radius_m - self.rim_radius_m) * s**2,
                z0 + belly + (self.bowl_height_m - belly) * s,
            ]
        )
        return np.vstack([lower, upper])

    def profile(self) -> NDArray[np.float64]:
        """Closed (r, z) polygon: axis, base, stem, bowl outside, rim, bowl inside, axis."""
        outside = self._bowl_outside()
        z0 = self.base_thickness_m + self.stem_height_m
        # The inside follows the outside wall_m inwards, down to a bottom wall_m thick.
        floor_z = z0 + 0.6 * self.bowl_height_m * 0.35
        inside = outside.copy()
        inside[:, 0] -= self.wall_m
        inside = inside[(inside[:, 1] > floor_z) & (inside[:, 0] > 0)]
        tb = self.base_thickness_m
        foot = [
            (0.0, 0.0),
            (self.base_radius_m, 0.0),
            (self.base_radius_m, tb),
            # A short cone from the base into the stem, as glass is blown.
            (3 * self.stem_radius_m, tb + 0.002),
            (self.stem_radius_m, tb + 0.008),
        ]
        points = [*foot, *outside.tolist(), *inside[::-1].tolist(), (0.0, floor_z)]
        return np.array(points, dtype=float)

    def base_com(self) -> Vec3:
        return np.array([0.0, 0.0, _revolved_centroid_z(self.profile())[1]])

    def base_bounds(self) -> tuple[Vec3, Vec3]:
        profile = self.profile()
        r = profile[:, 0].max()
        return np.array([-r, -r, 0.0]), np.array([r, r, profile[:, 1].max()])


@dataclass(frozen=True)
class StarPrism:
    """A ``points``-pointed star (tips at ``outer_radius_m``, notches at ``inner_radius_m``)
    extruded along z from 0 to ``height_m``; a tip points along ``yaw_rad`` (π: at the hand)."""

    name: str
    outer_radius_m: float
    inner_radius_m: float
    height_m: float
    points: int = 5
    yaw_rad: float = math.pi
    kind: Literal["star_prism"] = "star_prism"

    def outline(self) -> NDArray[np.float64]:
        """Counter-clockwise (x, y) star polygon, tips and notches alternating."""
        k = np.arange(2 * self.points)
        angle = self.yaw_rad + k * math.pi / self.points
        radius = np.where(k % 2 == 0, self.outer_radius_m, self.inner_radius_m)
        return np.column_stack([radius * np.cos(angle), radius * np.sin(angle)])

    def base_com(self) -> Vec3:
        return np.array([0.0, 0.0, self.height_m / 2])

    def base_bounds(self) -> tuple[Vec3, Vec3]:
        xy = self.outline()
        lo, hi = xy.min(axis=0), xy.max(axis=0)
        return np.array([lo[0], lo[1], 0.0]), np.array([hi[0], hi[1], self.height_m])


ObjectSpec = Sphere | Cylinder | Cuboid | Mug | WineGlass | StarPrism


class Solid(Protocol):
    """What a grasp space is derived from: a catalogue spec or a user's mesh
    (:class:`graspbo_common.mesh_object.MeshObject`)."""

    @property
    def name(self) -> str: ...

    def base_com(self) -> Vec3: ...

    def base_bounds(self) -> tuple[Vec3, Vec3]: ...


OBJECTS: dict[str, ObjectSpec] = {
    spec.name: spec
    for spec in (
        Sphere("sphere", radius_m=0.03),
        WineGlass(
            "wine_glass",
            base_radius_m=0.03,
            base_thickness_m=0.004,
            stem_radius_m=0.0045,
            stem_height_m=0.055,
            bowl_radius_m=0.03,
            rim_radius_m=0.025,
            bowl_height_m=0.07,
            wall_m=0.0025,
        ),
        Cylinder("cylinder", radius_m=0.028, height_m=0.12),
        Mug(
            "mug",
            outer_radius_m=0.026,
            wall_m=0.004,
            bottom_m=0.006,
            height_m=0.08,
            handle_radius_m=0.02,
            handle_tube_m=0.0045,
        ),
        Cuboid("cuboid", size_m=(0.04, 0.055, 0.11)),
        Cuboid("rotated_cuboid", size_m=(0.04, 0.055, 0.11), yaw_rad=math.radians(30)),
        StarPrism("star_prism", outer_radius_m=0.032, inner_radius_m=0.015, height_m=0.1),
    )
}
# The paper does not say where its mug's handle points. "mug" turns it towards the hand (the
# approach meets it first); "mug_side" turns it to the F1/F2 side of the closing plane, the
# other natural choice. Only "mug" is one of the paper's seven.
_MUG = OBJECTS["mug"]
assert isinstance(_MUG, Mug)
OBJECTS["mug_side"] = replace(_MUG, name="mug_side", handle_yaw_rad=math.pi / 2)

# The paper's seven objects (Table I), in its order: what every experiment runs on.
OBJECT_NAMES = ("sphere", "wine_glass", "cylinder", "mug", "cuboid", "rotated_cuboid", "star_prism")


def get_object(name: str) -> ObjectSpec:
    try:
        return OBJECTS[name]
    except KeyError:
        raise UnknownObjectError(
            f"unknown object {name!r}: expected one of {', '.join(OBJECTS)}"
        ) from None


def object_bounds(spec: Solid) -> tuple[Vec3, Vec3]:
    """Axis-aligned bounds of the object in its frame (origin at the centre of mass)."""
    lo, hi = spec.base_bounds()
    com = spec.base_com()
    return lo - com, hi - com


def _parameter(name: str, spec: Solid, hand: HandSpec) -> Parameter:
    lo, hi = object_bounds(spec)
    margin = hand.half_width_m + 0.01
    if name in PARAMETER_NAMES and name not in hand.parameters:
        raise ParameterError(
            f"grasp parameter {name!r} does not apply to the {hand.name} hand: expected some "
            f"of {', '.join(hand.parameters)}"
        )
    if name == "distance_m":
        return Parameter(
            name,
            0.0,
            round(hand.reach_m + 0.005, 4),
            "m",
            "palm-to-object gap along the approach axis",
        )
    if name == "offset_m":
        return Parameter(
            name,
            round(float(lo[2]) - margin, 4),
            round(float(hi[2]) + margin, 4),
            "m",
            "vertical offset of the palm centre from the centre of mass",
        )
    if name == "lateral_m":
        half = float(max(-lo[1], hi[1], -lo[0], hi[0]))
        return Parameter(
            name,
            -round(half + margin, 4),
            round(half + margin, 4),
            "m",
            "horizontal offset across the approach axis",
        )
    if name == "azimuth_rad":
        return Parameter(name, -math.pi, math.pi, "rad", "approach direction about +z")
    if name == "elevation_rad":
        return Parameter(name, -math.pi / 4, math.pi / 4, "rad", "approach from above (> 0)")
    if name == "roll_rad":
        return Parameter(name, -math.pi / 2, math.pi / 2, "rad", "hand roll about the approach")
    if name == "spread_rad":
        return Parameter(name, 0.0, math.pi, "rad", "F1/F2 spread (0: opposite F3)")
    raise ParameterError(
        f"unknown grasp parameter {name!r}: expected some of {', '.join(hand.parameters)}"
    )


def grasp_space(
    obj: str | Solid, dims: int | Sequence[str] = 2, hand: str = DEFAULT_HAND
) -> ParameterSpace:
    """The grasp parameter space of an object (a catalogue name or a spec) for ``hand``.

    ``dims=1``: ``distance_m`` (the paper's 1-D scans, Figs 5-6); ``dims=2``: ``distance_m``
    and ``offset_m`` (Figs 7-9); or a list of names from :data:`PARAMETER_NAMES` that the
    hand has. Parameters left out take their default (0) in the simulator.
    """
    spec = get_object(obj) if isinstance(obj, str) else obj
    hand_spec = get_hand(hand)
    if isinstance(dims, int):
        if dims not in (1, 2):
            raise ParameterError(
                f"dims={dims}: expected 1, 2 or a list of names from {', '.join(PARAMETER_NAMES)}"
            )
        names: Sequence[str] = PARAMETER_NAMES[:dims]
    else:
        names = list(dims)
    return ParameterSpace.of(_parameter(n, spec, hand_spec) for n in names)


def validate_grasp(
    obj: str | Solid, params: Mapping[str, float], hand: str = DEFAULT_HAND
) -> dict[str, float]:
    """``params`` (any of the hand's grasp parameters, in any order) checked against the
    object's grasp space for ``hand``: a one-line ParameterError for a name the hand lacks or
    a value out of bounds."""
    names = [n for n in PARAMETER_NAMES if n in params]
    space = grasp_space(obj, names + sorted(set(params) - set(names)), hand=hand)
    return space.validate(params)


def describe(spec: ObjectSpec) -> dict[str, Any]:
    """A JSON-ready description: kind, dimensions, bounds about the centre of mass."""
    lo, hi = object_bounds(spec)
    fields = {k: v for k, v in spec.__dict__.items() if k not in ("name", "kind")}
    return {
        "name": spec.name,
        "kind": spec.kind,
        "dimensions": {k: list(v) if isinstance(v, tuple) else v for k, v in fields.items()},
        "bounds_m": {"low": lo.round(6).tolist(), "high": hi.round(6).tolist()},
        "size_m": (hi - lo).round(6).tolist(),
    }


def executed_noise_sd(name: str, position_m: float, rotation_rad: float) -> float:
    """The standard deviation a grasp parameter gets from the executed pose's noise (the
    palm moved by N(0, position_m) per axis, turned by N(0, rotation_rad) per axis): the
    translations take the first, the orientations the second; the finger spread is set
    exactly by the hand."""
    if name.endswith("_m"):
        return position_m
    if name in ("azimuth_rad", "elevation_rad", "roll_rad"):
        return rotation_rad
    return 0.0
