"""OpenRAVE's grasper (plugins/grasper/grasperplanner.cpp) on a PyBullet hand: bring the
open hand to its start pose; the hand (:mod:`graspbo_worker.hands`) then closes on the object.

Procedures (:mod:`graspbo_common.grasping`), the same for every hand:

- ``place``: the palm at the commanded pose. A start pose in which the open hand overlaps
  the object by more than ``PENETRATION_M`` is backed off along -approach until it is free,
  as OpenRAVE does with an arm; the back-off is the smallest that frees the hand (found by
  doubling, then bisection to ``BACKOFF_TOLERANCE_M``), where OpenRAVE steps back 0.05 m at
  a time: a fixed step would put a backed-off palm anywhere up to 5 cm from the object, a
  step function of the commanded pose.
- ``approach``: OpenRAVE's free-flying hand. From ``APPROACH_START_M`` in front of the
  object's bounding plane the open hand moves along the approach axis (a guarded move by
  conservative advancement) until a link touches, then backs off by the standoff; a hand
  that has passed the whole object without touching is a no-contact grasp.

A :class:`Grasper` holds one trial's hand body, object and hand model; the hand's closing
uses its pose and joints (:meth:`set_joint`, :attr:`joints`) and its free box bound
(:meth:`points_gap`). A grasp that touched nothing measures its gap with the hand at the
model's fixed configurations (:meth:`closing_gap`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace

import numpy as np
from graspbo_common.errors import GraspboError
from numpy.typing import NDArray

from graspbo_worker import closure
from graspbo_worker._pybullet import DISTANCE
from graspbo_worker.hands.base import HandModel
from graspbo_worker.pose import matrix_to_quaternion
from graspbo_worker.probes import FAR_QUERY_RADIUS_M, Probe, Track

__all__ = [
    "APPROACH_START_M",
    "BACKOFF_TOLERANCE_M",
    "GraspFailedError",
    "Grasper",
    "HandPlacement",
]

Vector = NDArray[np.float64]

# In front of the bounding plane: past the Barrett's open fingertips (0.039) and the parallel
# gripper's pad tips (0.0469).
APPROACH_START_M = 0.06
BACKOFF_TOLERANCE_M = 5e-5


class GraspFailedError(GraspboError, RuntimeError):
    """The procedure cannot complete this grasp (a reason a user can act on)."""


@dataclass(frozen=True)
class HandPlacement:
    """Where the open hand ended before closing, and how it got there."""

    centre: Vector
    rotation: NDArray[np.float64]
    start_collision: bool  # the start pose overlapped the object (and was backed off)
    backoff_m: float  # how far the palm moved back along -approach from the start pose
    touched: bool  # approach: a link touched during the guarded move (else it passed)


class Grasper:
    """One trial's hand and object in one PyBullet client."""

    def __init__(
        self,
        model: HandModel,
        client: int,
        body: int,
        link_index: dict[str, int],
        joint_index: dict[str, int],
        obstacle: int,
        obstacle_box: tuple[Vector, Vector],
        hull: int | None = None,
        radii: closure.QueryRadii = closure.DEFAULT_RADII,
    ) -> None:
        self.model = model
        self.client = client
        self.body = body
        self.link_index = link_index
        self.joint_index = joint_index
        self.obstacle = obstacle  # the body distances are measured to
        self.hull = hull  # a concave obstacle's convex hull (a cheap lower bound), or None
        self.radii = radii  # how a mesh query chooses its radius
        # A link's probe against the obstacle: a convex obstacle answers with one point per
        # query, so its queries may look far; a mesh with one per triangle.
        self.link_radii = radii if hull is not None else replace(radii, max_m=FAR_QUERY_RADIUS_M)
        lo, hi = obstacle_box
        self._box = (tuple(float(x) for x in lo), tuple(float(x) for x in hi))
        self._c: list[float] = [0.0, 0.0, 0.0]
        self._r: list[list[float]] = np.eye(3).tolist()
        self._joints: dict[str, float] = {}

    # -- pose and joints ---------------------------------------------------------------------

    def set_pose(self, centre: Vector, rotation: NDArray[np.float64]) -> None:
        import pybullet as pb

        # Plain floats: the bounds below run in Python at every step.
        self._c, self._r = centre.tolist(), rotation.tolist()
        pb.resetBasePositionAndOrientation(
            self.body, centre.tolist(), matrix_to_quaternion(rotation), physicsClientId=self.client
        )

    def set_joint(self, name: str, value: float) -> None:
        import pybullet as pb

        self._joints[name] = value
        pb.resetJointState(self.body, self.joint_index[name], value, physicsClientId=self.client)

    @property
    def joints(self) -> dict[str, float]:
        """The joint values set so far this trial (name -> rad, or m for a prismatic joint)."""
        return self._joints

    def points_gap(self, points: Sequence[Sequence[float]]) -> float:
        """Gap between the bounding box of hand-frame ``points`` (placed at the palm pose)
        and the object's bounding box."""
        lo, hi = self._box
        total = 0.0
        for c, (r0, r1, r2), low, high in zip(self._c, self._r, lo, hi, strict=True):
            xs = [c + r0 * p[0] + r1 * p[1] + r2 * p[2] for p in points]
            gap = max(low - max(xs), min(xs) - high, 0.0)
            total += gap * gap
        return math.sqrt(total)

    # -- the open hand against the object ----------------------------------------------------

    def overlap(self) -> float:
        """Deepest penetration of any hand link into the object (0 when apart)."""
        import pybullet as pb

        points = pb.getClosestPoints(self.body, self.obstacle, 0.0, physicsClientId=self.client)
        return max(0.0, -min((p[DISTANCE] for p in points), default=0.0))

    def back_off(
        self, centre: Vector, rotation: NDArray[np.float64], limit_m: float
    ) -> HandPlacement:
        """``place``: the start pose, or the nearest free pose behind it along -approach."""
        self.set_pose(centre, rotation)
        depth = self.overlap()
        if depth <= closure.PENETRATION_M:
            return HandPlacement(centre, rotation, False, 0.0, True)
        a = rotation[:, 2]
        lo, hi = 0.0, max(depth, 1e-3)
        while True:
            if hi > limit_m:
                raise GraspFailedError(
                    f"the start pose overlaps the object by {depth * 1e3:.1f} mm and backing "
                    f"off {limit_m * 1e3:.0f} mm along the approach does not free the hand"
                )
            self.set_pose(centre - hi * a, rotation)
            if self.overlap() <= closure.PENETRATION_M:
                break
            lo, hi = hi, 2 * hi
        while hi - lo > BACKOFF_TOLERANCE_M:
            mid = (lo + hi) / 2
            self.set_pose(centre - mid * a, rotation)
            if self.overlap() <= closure.PENETRATION_M:
                hi = mid
            else:
                lo = mid
        placed = centre - hi * a
        self.set_pose(placed, rotation)
        return HandPlacement(placed, rotation, True, hi, True)

    def approach(
        self, start: Vector, rotation: NDArray[np.float64], travel_m: float, standoff_m: float
    ) -> HandPlacement:
        """``approach``: guarded move from ``start`` along +approach, then back off."""
        placement = self.back_off(start, rotation, limit_m=0.5)
        a = rotation[:, 2]
        origin = placement.centre
        whole = Probe(self.client, self.body, None, self.obstacle)
        track = Track(whole, 1.0)  # a translation moves every point at 1 m/m

        def safe(t: float) -> tuple[float, float, bool]:
            self.set_pose(origin + t * a, rotation)
            track.measure(t)
            return track.safe(closure.TARGET_GAP_M), track.d - closure.TARGET_GAP_M, track.exact

        t, touched = closure.first_contact(safe, 0.0, travel_m)
        if not touched:
            self.set_pose(origin, rotation)
            return HandPlacement(
                origin, rotation, placement.start_collision, placement.backoff_m, False
            )
        centre = origin + (t - standoff_m) * a
        self.set_pose(centre, rotation)
        backoff = placement.backoff_m
        return HandPlacement(centre, rotation, placement.start_collision, backoff, True)

    # -- a grasp that touched nothing --------------------------------------------------------

    def closing_gap(self, params: Mapping[str, float]) -> float:
        """How near a closing hand comes to the object: the smallest hand-object distance over
        the hand's fixed closing configurations (:meth:`HandModel.gap_configurations`).

        A fixed set makes it a continuous function of the pose (a minimum of continuous
        functions), where the closest approach seen by the closing steps would depend on
        where the steps fell; and it keeps a slope where the open hand is already farther
        than ρ from the object, which would saturate ``no_contact_quality``.
        """
        import pybullet as pb

        self.model.open(self, params)
        configurations = self.model.gap_configurations(params)

        def close_to(joints: Mapping[str, float]) -> None:
            for name, value in joints.items():
                self.set_joint(name, value)

        best = _FAR_M
        if self.hull is None:
            for joints in configurations:
                close_to(joints)
                best = min(best, self.hand_gap(best))
            return best
        # A concave mesh: the hull's distance at each configuration (one query each) bounds
        # the mesh's from below; the mesh is measured nearest-first, only where it could
        # still win.
        lower = []
        for k, joints in enumerate(configurations):
            close_to(joints)
            points = pb.getClosestPoints(self.body, self.hull, _FAR_M, physicsClientId=self.client)
            lower.append((min((p[DISTANCE] for p in points), default=_FAR_M), k))
        for bound, k in sorted(lower):
            if bound >= best:
                break
            close_to(configurations[k])
            best = min(best, self.hand_gap(best))
        return best

    def hand_gap(self, known: float = math.inf) -> float:
        """Smallest hand-object distance now (or ``known`` if nothing is nearer).

        A mesh answers a query with every triangle within its radius, and a whole-hand query
        far out answers with thousands; so the links are asked one by one, in the order of
        their bounding-box lower bounds, each with a radius grown from that bound (or from the
        convex hull's distance, a tighter one) by ``RADIUS_GROWTH`` only up to the best
        distance found so far.
        """
        import pybullet as pb

        candidates = self.model.link_bounds(self)
        best = min(_FAR_M, known)
        for box_bound, link in sorted(candidates):
            if box_bound >= best:
                break
            bound = box_bound
            if self.hull is not None:
                # The hull's distance (one point) bounds the mesh's from below.
                hull = pb.getClosestPoints(
                    self.body, self.hull, best, linkIndexA=link, physicsClientId=self.client
                )
                if not hull:
                    continue
                bound = max(bound, min(p[DISTANCE] for p in hull))
            radius = max(bound * 1.02 + 1e-4, self.radii.min_m)
            while radius < best * self.radii.growth:
                points = pb.getClosestPoints(
                    self.body,
                    self.obstacle,
                    min(radius, best),
                    linkIndexA=link,
                    physicsClientId=self.client,
                )
                if points:
                    best = min(best, *(p[DISTANCE] for p in points))
                    break
                radius *= self.radii.growth
        return max(best, 0.0)


_FAR_M = 0.5  # a hand this far away is as far as it matters (no_contact_quality saturates)
