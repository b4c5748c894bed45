"""OpenRAVE's grasper (plugins/grasper/grasperplanner.cpp) on the PyBullet hand: bring the
open hand to its start pose, then close the fingers one after the other.

Procedures (:mod:`graspbo_common.grasping`):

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

Closing (:mod:`graspbo_worker.closure`): per finger, the proximal joint with the distal
coupled, until any of its links touches the object or another hand link (the links joined
to it excepted, and any that the open finger already overlaps: primitive knuckles can meet
F3's base near spread 150°, which the real hand's shapes avoid).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from graspbo_common.errors import GraspboError
from numpy.typing import NDArray

from graspbo_worker import closure, hand
from graspbo_worker._pybullet import DISTANCE, LINK_INDEX_B
from graspbo_worker.pose import matrix_to_quaternion
from graspbo_worker.probes import FAR_QUERY_RADIUS_M, Probe, Track, nearest

__all__ = [
    "APPROACH_START_M",
    "BACKOFF_TOLERANCE_M",
    "GraspFailedError",
    "Grasper",
    "HandPlacement",
]

Vector = NDArray[np.float64]

APPROACH_START_M = 0.06  # in front of the bounding plane: past the open fingertips (0.039)
BACKOFF_TOLERANCE_M = 5e-5
_SPEEDS = closure.FingerSpeeds.of_hand()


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


@dataclass(frozen=True)
class FingerClosure:
    proximal_rad: float
    distal_rad: float
    stopped_by: str  # "object", "hand" or "limit"


class Grasper:
    """One trial's hand and object in one PyBullet client."""

    def __init__(
        self,
        client: int,
        body: int,
        link_index: dict[str, int],
        joint_index: dict[str, int],
        obstacle: int,
        obstacle_box: tuple[Vector, Vector],
        hull: int | None = None,
    ) -> None:
        self.client = client
        self.body = body
        self.link_index = link_index
        self.joint_index = joint_index
        self.obstacle = obstacle  # the body distances are measured to
        self.hull = hull  # a concave obstacle's convex hull (a cheap lower bound), or None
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

    def _box_gap(self, finger: str, distal: bool) -> float:
        """Lower bound of a finger link's distance to the object: the gap between the link's
        bounding box and the object's (forward kinematics in Python, no engine call)."""
        segments = hand.finger_segments(
            finger,
            self._joints["f1_spread"],
            self._joints[f"{finger}_proximal"],
            self._joints[f"{finger}_distal"],
        )
        if distal:
            return self._points_gap(segments[1]) - hand.DISTAL_RADIUS_M
        return self._points_gap(segments[0]) - hand.PROXIMAL_RADIUS_M

    def _points_gap(self, points: Sequence[Sequence[float]]) -> float:
        """Gap between the bounding box of hand-frame ``points`` (placed at the palm pose)
        and the object's bounding box."""
        lo, hi = self._box
        total = 0.0
        for c, (r0, r1, r2), low, high in zip(self._c, self._r, lo, hi, strict=True):
            xs = [c + r0 * p[0] + r1 * p[1] + r2 * p[2] for p in points]
            gap = max(low - max(xs), min(xs) - high, 0.0)
            total += gap * gap
        return math.sqrt(total)

    def open_hand(self, spread: float) -> dict[str, float]:
        """OpenRAVE's ReleaseFingers: every finger flat (JF = 0), spread as commanded."""
        joints = {"f1_spread": spread, "f2_spread": spread}
        for f in hand.FINGERS:
            joints[f"{f}_proximal"] = 0.0
            joints[f"{f}_distal"] = closure.coupled_distal(0.0)
        for name, value in joints.items():
            self.set_joint(name, value)
        return joints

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

    # -- closing ------------------------------------------------------------------------------

    def _self_probes(self, finger: str) -> tuple[Probe | None, Probe | None]:
        """The finger's proximal and distal links, each against the links of the hand it
        could meet (or None when there are none).

        Left out: the links joined to it (:data:`hand.ADJACENT_LINKS`); those that the open
        finger already overlaps (primitive knuckles can meet F3's base near spread 150°,
        which the real hand's shapes avoid); and those lying clear of the plane the finger
        closes in by more than its radius, which it cannot reach however far it closes (the
        other links stand still meanwhile): at spread 0 F1 and F2 close beside each other
        and F3 between them.
        """
        import pybullet as pb

        spread = self._joints["f1_spread"]
        (ox, oy, _), (nx, ny, _) = hand.finger_plane(finger, spread)  # the normal is level
        clearance: dict[int, float] = {}  # other link -> its gap to the plane, less its radius
        for other, other_index in self.link_index.items():
            if other.startswith(finger):
                continue
            points, radius = hand.link_hull_points(other, spread, self._joints)
            sides = [nx * (p[0] - ox) + ny * (p[1] - oy) for p in points]
            low, high = min(sides), max(sides)
            gap = 0.0 if low < 0 < high else min(abs(low), abs(high))
            clearance[other_index] = gap - radius
        own_knuckle = self.link_index[f"{finger}_knuckle"]
        clearance[own_knuckle] = 0.0
        probes: list[Probe | None] = []
        for part in ("proximal", "distal"):
            link = f"{finger}_{part}"
            index = self.link_index[link]
            skip = {index}
            for pair in hand.ADJACENT_LINKS:
                if link in pair:
                    skip |= {self.link_index[other] for other in pair if other != link}
            for p in pb.getClosestPoints(
                self.body, self.body, 0.0, linkIndexA=index, physicsClientId=self.client
            ):
                if p[DISTANCE] < -closure.PENETRATION_M:
                    skip.add(p[LINK_INDEX_B])
            reach = hand.LINK_GEOMETRY[link].radius_m + closure.TARGET_GAP_M
            targets = [
                other
                for other, gap in clearance.items()
                if other not in skip and gap - reach <= closure.GAP_TOLERANCE_M
            ]
            probes.append(
                Probe(
                    self.client,
                    self.body,
                    index,
                    self.body,
                    targets,
                    max_radius_m=FAR_QUERY_RADIUS_M,
                )
                if targets
                else None
            )
        return probes[0], probes[1]

    def close_finger(self, finger: str, breakaway: bool) -> FingerClosure:
        target = closure.TARGET_GAP_M
        prox_name, dist_name = f"{finger}_proximal", f"{finger}_distal"
        # A convex obstacle answers with one point per query, a mesh with one per triangle.
        radius = FAR_QUERY_RADIUS_M if self.hull is None else closure.QUERY_RADIUS_M
        prox_obj = Probe(
            self.client, self.body, self.link_index[prox_name], self.obstacle,
            bound=lambda: self._box_gap(finger, distal=False), hull=self.hull,
            max_radius_m=radius,
        )  # fmt: skip
        dist_obj = Probe(
            self.client, self.body, self.link_index[dist_name], self.obstacle,
            bound=lambda: self._box_gap(finger, distal=True), hull=self.hull,
            max_radius_m=radius,
        )  # fmt: skip
        prox_self, dist_self = self._self_probes(finger)
        prox_tracks = [
            Track(probe, _SPEEDS.proximal_coupled) for probe in (prox_obj, prox_self) if probe
        ]
        dist_tracks = [
            Track(probe, _SPEEDS.distal_coupled) for probe in (dist_obj, dist_self) if probe
        ]
        tracks = prox_tracks + dist_tracks
        binding: dict[float, Track] = {}  # angle -> the track nearest there

        def coupled(q: float) -> tuple[float, float, bool]:
            self.set_joint(prox_name, q)
            self.set_joint(dist_name, closure.coupled_distal(q))
            return _step(tracks, q, target, binding)

        q_p, touched = closure.first_contact(coupled, 0.0, closure.PROXIMAL_MAX)
        q_d = closure.coupled_distal(q_p)
        self.set_joint(prox_name, q_p)
        self.set_joint(dist_name, q_d)
        stop = binding.get(q_p)
        stopped_by = "limit" if not touched or stop is None else _obstacle(stop)
        if not breakaway or (touched and stop in dist_tracks):
            return FingerClosure(q_p, q_d, stopped_by)

        # TorqueSwitch: the proximal link is held, the distal closes on alone.
        alone = [t.restart(_SPEEDS.distal_alone) for t in dist_tracks]
        binding.clear()

        def distal_alone(qd: float) -> tuple[float, float, bool]:
            self.set_joint(dist_name, qd)
            return _step(alone, qd, target, binding)

        q_d, touched = closure.first_contact(distal_alone, q_d, closure.DISTAL_MAX)
        self.set_joint(dist_name, q_d)
        stop = binding.get(q_d)
        if touched and stop is not None:
            stopped_by = _obstacle(stop)
        return FingerClosure(q_p, q_d, stopped_by)

    def closing_gap(self, spread: float) -> float:
        """How near a closing hand comes to the object: the smallest hand-object distance over
        the fingers closed together to ``CLOSING_GAP_ANGLES`` (rigid coupling).

        A fixed set of angles makes it a continuous function of the pose (a minimum of
        continuous functions), where the closest approach seen by the closing steps would
        depend on where the steps fell; and it keeps a slope where the open hand is already
        farther than ρ from the object, which would saturate ``no_contact_quality``.
        """
        import pybullet as pb

        self.open_hand(spread)

        def close_to(q: float) -> None:
            for f in hand.FINGERS:
                self.set_joint(f"{f}_proximal", q)
                self.set_joint(f"{f}_distal", closure.coupled_distal(q))

        best = _FAR_M
        if self.hull is None:
            for q in CLOSING_GAP_ANGLES:
                close_to(q)
                best = min(best, self.hand_gap(best))
            return best
        # A concave mesh: the hull's distance at each angle (one query each) bounds the mesh's
        # from below; the mesh is measured nearest-first, only where it could still win.
        lower = []
        for q in CLOSING_GAP_ANGLES:
            close_to(q)
            points = pb.getClosestPoints(self.body, self.hull, _FAR_M, physicsClientId=self.client)
            lower.append((min((p[DISTANCE] for p in points), default=_FAR_M), q))
        for bound, q in sorted(lower):
            if bound >= best:
                break
            close_to(q)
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

        palm_region = self._points_gap(_PALM_REGION_CORNERS)
        candidates = [(palm_region, self.link_index["palm"])]
        candidates += [(palm_region, self.link_index[f"{f}_knuckle"]) for f in hand.FINGERS]
        for f in hand.FINGERS:
            candidates.append((self._box_gap(f, distal=False), self.link_index[f"{f}_proximal"]))
            candidates.append((self._box_gap(f, distal=True), self.link_index[f"{f}_distal"]))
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
            radius = max(bound * 1.02 + 1e-4, closure.MIN_QUERY_RADIUS_M)
            while radius < best * closure.RADIUS_GROWTH:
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
                radius *= closure.RADIUS_GROWTH
        return max(best, 0.0)


# Palm and knuckles at any spread, in the hand frame: |x| <= 0.025 + |(0.05, 0.012)|,
# |y| <= |(0.05, 0.012)|, from the knuckles' underside to the palm surface.
_REACH_XY = math.hypot(hand.KNUCKLE_OFFSET_M, hand.KNUCKLE_WIDTH_M / 2)
_PALM_REGION_CORNERS = [
    (sx * (hand.F12_BASE_X_M + _REACH_XY), sy * _REACH_XY, z)
    for sx in (-1.0, 1.0)
    for sy in (-1.0, 1.0)
    for z in (-2 * hand.PROXIMAL_RADIUS_M, 0.0)
]
CLOSING_GAP_ANGLES = tuple(math.radians(a) for a in range(0, 141, 20))
_FAR_M = 0.5  # a hand this far away is as far as it matters (no_contact_quality saturates)


def _step(
    tracks: list[Track], q: float, target: float, binding: dict[float, Track]
) -> tuple[float, float, bool]:
    """One conservative-advancement answer for :func:`closure.first_contact`. It is marked
    exact (secant steps allowed) only when the nearest track is the one that was nearest at
    the previous angle: a secant through two different links' distances extrapolates
    nothing and could step through a thin part of the object."""
    best, step = nearest(tracks, q, target)
    # Dicts keep insertion order: the last entry is the previous angle's.
    previous = next(reversed(binding.values()), None)
    binding[q] = best
    return step, best.d - target, best.exact and previous is best


def _obstacle(track: Track) -> str:
    return "hand" if track.probe.is_self else "object"
