"""The one small interface between the grasp worker and a hand.

A hand is one module in :mod:`graspbo_worker.hands` with one object that satisfies
:class:`HandModel`, listed once in :data:`graspbo_worker.hands.MODELS`. Everything else the
worker does is shared by every hand (:mod:`graspbo_worker.grasper`,
:mod:`graspbo_worker.simulator`): placing the open hand at the commanded pose and backing
it off along the approach axis, the guarded approach, the contacts, the quality, the gap
of a grasp that touches nothing. What a hand adds:

- ``spec``: what the optimiser knows of it too (:mod:`graspbo_common.hands`: reach,
  half-width, its grasp parameters, its closures);
- ``links``: one collision primitive per link (:class:`LinkGeometry`), named as in its URDF;
  ``fingers``: the keys of an outcome's ``finger_stops``;
- ``urdf()``: its URDF text (``graspbo assets`` writes it to ``assets/hand/<urdf_name>``);
- ``open(grasper, params)``: the preshape (joints of the open hand, e.g. the Barrett's
  spread from ``spread_rad``);
- ``close(grasper, closure)``: close on the object from there, by the hand's own rule, and
  say where each finger stopped and why;
- ``gap_configurations(params)``: joint sets at which a grasp that touched nothing measures
  its gap to the object (a fixed set, so the gap is a continuous function of the pose);
- ``link_bounds(grasper)``: a free lower bound of each link's distance to the object (the
  order in which :meth:`Grasper.hand_gap` asks the engine);
- ``drives(closure)``: how each finger's motor closes it on a free object
  (:mod:`graspbo_worker.hands.drives`; ``physics=dynamic``), and ``self_collision_exempt``,
  the link pairs that touch by construction and never collide with each other;
- ``contact_samples``: for links with a flat gripping surface, capsules lying on it
  (:class:`SurfaceSamples`, link frame) whose nearest object points join the link's
  contacts when they are as near as the link's own nearest point: the engine answers one
  point per link and triangle, which samples a face or line contact at arbitrary places
  (empty for a hand of curved links).

Hand frame (every hand): origin at the centre of the palm surface, +z = palm normal = the
approach direction (towards the object), and the fingers close along ±y, so that at zero
roll the closing plane is horizontal (:mod:`graspbo_worker.pose`: hand x -> world +z, hand
y -> world -y, hand z -> the approach).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, NamedTuple, Protocol

from graspbo_common.hands import HandSpec

from graspbo_worker.hands.drives import FingerDrive

if TYPE_CHECKING:
    from graspbo_worker.grasper import Grasper

__all__ = ["Closing", "HandModel", "LinkGeometry", "Point", "SurfaceSamples", "box_corners"]

Point = tuple[float, float, float]


@dataclass(frozen=True)
class LinkGeometry:
    """A link's collision primitive in its own frame: a box (``size_m`` at ``centre_m``) or a
    capsule along local z (segment from ``z0_m`` to ``z1_m``, ``radius_m``)."""

    shape: str
    size_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    centre_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    radius_m: float = 0.0
    z0_m: float = 0.0
    z1_m: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        if self.shape == "box":
            return {"shape": "box", "size_m": list(self.size_m), "centre_m": list(self.centre_m)}
        return {
            "shape": "capsule",
            "radius_m": self.radius_m,
            "from_m": [0.0, 0.0, self.z0_m],
            "to_m": [0.0, 0.0, self.z1_m],
        }


def box_corners(geometry: LinkGeometry, origin: Point = (0.0, 0.0, 0.0)) -> list[Point]:
    """The 8 corners of a box primitive whose link frame sits at ``origin`` (axes aligned)."""
    (cx, cy, cz), (sx, sy, sz) = geometry.centre_m, geometry.size_m
    ox, oy, oz = origin
    return [
        (ox + cx + a * sx / 2, oy + cy + b * sy / 2, oz + cz + c * sz / 2)
        for a in (-1, 1)
        for b in (-1, 1)
        for c in (-1, 1)
    ]


class SurfaceSamples(NamedTuple):
    """Capsules of radius ``radius_m`` along ``segments`` (link frame; a segment of length 0
    is a sphere) whose surfaces are part of the link's surface, so that the engine's
    distance of each is exact and never less than the link's own."""

    radius_m: float
    segments: tuple[tuple[Point, Point], ...]


class Closing(NamedTuple):
    """What closing the hand did: every joint after closing and where each finger stopped."""

    joints: dict[str, float]  # joint name -> value (rad, or m for a prismatic joint)
    stops: dict[str, str]  # finger -> "object", "hand" or "limit"


class HandModel(Protocol):
    """A hand as the worker uses it (see the module docstring)."""

    # Read-only members: a hand's own may be narrower (a dict, a tuple of three names).
    @property
    def spec(self) -> HandSpec: ...

    @property
    def urdf_name(self) -> str: ...

    @property
    def links(self) -> Mapping[str, LinkGeometry]: ...

    @property
    def fingers(self) -> tuple[str, ...]: ...

    @property
    def contact_samples(self) -> Mapping[str, SurfaceSamples]: ...

    @property
    def self_collision_exempt(self) -> frozenset[frozenset[str]]: ...

    def urdf(self) -> str: ...

    def drives(self, closure: str) -> tuple[FingerDrive, ...]: ...

    def open(self, grasper: Grasper, params: Mapping[str, float]) -> dict[str, float]: ...

    def close(self, grasper: Grasper, closure: str) -> Closing: ...

    def gap_configurations(self, params: Mapping[str, float]) -> Sequence[dict[str, float]]: ...

    def link_bounds(self, grasper: Grasper) -> list[tuple[float, int]]: ...
