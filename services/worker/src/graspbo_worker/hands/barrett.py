"""OpenRAVE's BarrettHand (the paper's simulator) built from primitives, its URDF, and how
it closes (:class:`BarrettHand`, the worker's ``barrett`` hand).

Hand frame (the URDF's base link ``palm``): origin at the centre of the palm surface,
+z = palm normal (the approach direction, towards the object), F1 and F2 spread about axes
at x = -/+ ``F12_BASE_X_M``, F3 on +y.

Kinematics, after OpenRAVE's ``src/robots/barretthand.kinbody.xml`` (see
shared/reference/grasping-facts.md):

- spread ``s`` in [0, π] (OpenRAVE's JF4 and its mimic): F1 turns by -s and F2 by +s about
  palm-normal axes through their bases, so at s = 0 both sit on -y opposite F3 and at
  s = π/2 they face each other. URDF has two joints; the simulator couples them.
- proximal ``JF`` in [0, 140°] about an axis ``KNUCKLE_OFFSET_M`` radially out from the
  finger's base: JF = 0 lays the proximal link flat in the palm plane pointing radially
  OUTWARD (the open hand is flat and wide); 90° points it along the palm normal; 140° leans it
  50° inward.
- distal joint angle (relative to the proximal link) = ``JF / 3 + DISTAL_BEND_RAD``: OpenRAVE's
  rigid mimic ``JF 0.33333 0.8727``. The joint's range, ``DISTAL_RANGE_RAD``, leaves room past
  the coupled angle for the real BH8-280's TorqueSwitch breakaway (optional, see below).

Collision geometry: a box palm, a box knuckle per finger (between its base on the palm and
its proximal joint; OpenRAVE's ``Finger*-0`` collide), capsule proximal and distal links
(smooth closest points and normals). The palm surface is the hand's foremost face when open:
the knuckles lie flush with it and the flat fingers stand proud of it only beyond its edge,
so an object in front of the palm does not start inside the hand.

Closing, like OpenRAVE's grasper (plugins/grasper/grasperplanner.cpp): preshape
ReleaseFingers (every finger flat, the spread as commanded), then each finger in turn (F1,
F2, F3) closes its proximal joint ``q`` with the distal rigidly coupled (``q / 3 + 0.8727``)
until any of its links touches the object or another link of the hand, or ``q`` reaches its
limit (``rigid``, OpenRAVE's behaviour and the default). ``breakaway`` models the real
BH8-280's TorqueSwitch instead: once the proximal link is stopped (or at its limit), the
distal joint keeps closing alone until it touches or reaches its own limit. Self-collision:
every pair of links not joined by a joint, except those that the open finger already
overlaps (primitive knuckles can meet F3's base near spread 150°, which the real hand's
shapes avoid) and those lying clear of the plane the closing finger moves in.
Conservative advancement (:mod:`graspbo_worker.closure`): no point of a link moves faster
than ``v`` metres per radian of its joint (:class:`FingerSpeeds`: its farthest point from the
axis, summed over the joints that move it).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

from graspbo_common.hands import HANDS, HandSpec

from graspbo_worker import closure
from graspbo_worker._pybullet import DISTANCE, LINK_INDEX_B
from graspbo_worker.hands import urdf as u
from graspbo_worker.hands.base import Closing, LinkGeometry, Point, SurfaceSamples
from graspbo_worker.hands.drives import Coupling, FingerDrive
from graspbo_worker.probes import FAR_QUERY_RADIUS_M, Probe, Track, conservative_step

# The hand's links are primitives: one point per pair, cheap at any radius.
_SELF_RADII = closure.QueryRadii(max_m=FAR_QUERY_RADIUS_M)

if TYPE_CHECKING:
    from graspbo_worker.grasper import Grasper

__all__ = [
    "ADJACENT_LINKS",
    "CLOSING_GAP_ANGLES",
    "DISTAL_BEND_RAD",
    "DISTAL_COUPLING",
    "DISTAL_LENGTH_M",
    "DISTAL_MAX",
    "DISTAL_RADIUS_M",
    "DISTAL_RANGE_RAD",
    "F12_BASE_X_M",
    "FINGERS",
    "KNUCKLE_OFFSET_M",
    "LINK_GEOMETRY",
    "MODEL",
    "PALM_SIZE_M",
    "PROXIMAL_AXIS_Z_M",
    "PROXIMAL_LENGTH_M",
    "PROXIMAL_MAX",
    "PROXIMAL_RADIUS_M",
    "PROXIMAL_RANGE_RAD",
    "SPREAD_RANGE_RAD",
    "BarrettHand",
    "FingerClosure",
    "FingerSpeeds",
    "LinkGeometry",
    "clamped_distal",
    "coupled_distal",
    "finger_plane",
    "finger_segments",
    "link_hull_points",
    "urdf",
]

# Palm: x (F1-F2 side) 0.076, y (towards F3) 0.046, 0.012 thick (jhu-lcsr barrett_model).
PALM_SIZE_M = (0.076, 0.046, 0.012)
WRIST_RADIUS_M = 0.045
WRIST_LENGTH_M = 0.068  # from the wrist base to the back of the palm (surface 0.08 above it)
F12_BASE_X_M = 0.025
KNUCKLE_OFFSET_M = 0.05  # base (spread axis) to proximal joint, radially outward
PROXIMAL_LENGTH_M = 0.07
PROXIMAL_RADIUS_M = 0.012
# The proximal axis lies in the palm-surface plane, as OpenRAVE puts the joint at the palm
# frame's height: the flat open finger stands one link radius proud of the palm, beyond the
# palm's edge (|y| >= 0.038, wider than any built-in object).
PROXIMAL_AXIS_Z_M = 0.0
DISTAL_LENGTH_M = 0.055  # joint to fingertip
DISTAL_RADIUS_M = 0.009
KNUCKLE_WIDTH_M = 0.024
PROXIMAL_RANGE_RAD = (0.0, math.radians(140.0))
DISTAL_BEND_RAD = 0.8727
DISTAL_COUPLING = 1.0 / 3.0
# Relative to the proximal link: the bend at JF = 0 up to the bend + 48° (the BH8-280's
# fingertip travel; the rigid coupling reaches bend + 46.7° at JF = 140°).
DISTAL_RANGE_RAD = (DISTAL_BEND_RAD, DISTAL_BEND_RAD + math.radians(48.0))
SPREAD_RANGE_RAD = (0.0, math.pi)

FINGERS = ("f1", "f2", "f3")


def coupled_distal(proximal_rad: float) -> float:
    """OpenRAVE's rigid coupling: distal = JF / 3 + 0.8727 rad."""
    return DISTAL_COUPLING * proximal_rad + DISTAL_BEND_RAD


def _radial(finger: str, spread_rad: float) -> tuple[float, float, float]:
    """``(base x, u_x, u_y)``: the finger's base on the palm (y = 0) and its radial direction."""
    if finger == "f3":
        return 0.0, 0.0, 1.0
    sign = -1.0 if finger == "f1" else 1.0
    return sign * F12_BASE_X_M, sign * math.sin(spread_rad), -math.cos(spread_rad)


def finger_plane(finger: str, spread_rad: float) -> tuple[Point, Point]:
    """``(point, unit normal)`` of the plane a finger closes in (hand frame): through its
    base, spanned by its radial direction and the palm normal."""
    bx, ux, uy = _radial(finger, spread_rad)
    return (bx, 0.0, 0.0), (-uy, ux, 0.0)


def link_hull_points(
    link: str, spread_rad: float, joints: dict[str, float]
) -> tuple[list[Point], float]:
    """Points whose convex hull, grown by the returned radius, is the link's collision shape
    (hand frame; ``joints`` holds the fingers' proximal and distal angles)."""
    if link == "palm":
        hx, hy, hz = PALM_SIZE_M[0] / 2, PALM_SIZE_M[1] / 2, PALM_SIZE_M[2]
        return [(sx * hx, sy * hy, z) for sx in (-1, 1) for sy in (-1, 1) for z in (-hz, 0.0)], 0.0
    finger, part = link.split("_")
    if part == "knuckle":
        bx, ux, uy = _radial(finger, spread_rad)
        (cx, cy, cz), (wx, wy, wz) = _KNUCKLE.centre_m, _KNUCKLE.size_m
        points = []
        for ax in (cx - wx / 2, cx + wx / 2):  # across the finger
            for ay in (cy - wy / 2, cy + wy / 2):  # -ay along u, radially out
                for az in (cz - wz / 2, cz + wz / 2):
                    points.append((bx - uy * ax - ux * ay, -(-ux * ax) - uy * ay, az))
        return points, 0.0
    proximal, distal = finger_segments(
        finger, spread_rad, joints[f"{finger}_proximal"], joints[f"{finger}_distal"]
    )
    if part == "proximal":
        return list(proximal), PROXIMAL_RADIUS_M
    return list(distal), DISTAL_RADIUS_M


def finger_segments(
    finger: str, spread_rad: float, proximal_rad: float, distal_rad: float
) -> tuple[tuple[Point, Point], tuple[Point, Point]]:
    """Forward kinematics in the hand frame: the proximal and distal capsules' segments
    ``((a, b), (a, b))`` (the URDF's, without PyBullet; radii ``PROXIMAL_RADIUS_M`` and
    ``DISTAL_RADIUS_M``).

    A finger moves in the plane of its radial direction ``u`` (from its base outward, in the
    palm plane) and the palm normal ``n``: link directions are ``cos t u + sin t n`` with
    ``t = JF`` (proximal) and ``t = JF + distal`` (distal).
    """
    bx, ux, uy = _radial(finger, spread_rad)
    p0 = (bx + KNUCKLE_OFFSET_M * ux, KNUCKLE_OFFSET_M * uy, PROXIMAL_AXIS_Z_M)
    c1, s1 = math.cos(proximal_rad), math.sin(proximal_rad)
    p1 = (p0[0] + PROXIMAL_LENGTH_M * c1 * ux, p0[1] + PROXIMAL_LENGTH_M * c1 * uy,
          p0[2] + PROXIMAL_LENGTH_M * s1)  # fmt: skip
    t = proximal_rad + distal_rad
    reach = DISTAL_LENGTH_M - DISTAL_RADIUS_M
    c2, s2 = math.cos(t), math.sin(t)
    p2 = (p1[0] + reach * c2 * ux, p1[1] + reach * c2 * uy, p1[2] + reach * s2)
    return (p0, p1), (p1, p2)


_PALM = LinkGeometry("box", size_m=PALM_SIZE_M, centre_m=(0.0, 0.0, -PALM_SIZE_M[2] / 2))
_PROXIMAL = LinkGeometry("capsule", radius_m=PROXIMAL_RADIUS_M, z1_m=PROXIMAL_LENGTH_M)
_DISTAL = LinkGeometry("capsule", radius_m=DISTAL_RADIUS_M, z1_m=DISTAL_LENGTH_M - DISTAL_RADIUS_M)

# Knuckle frame: origin on the spread axis at the palm surface, -y radially outward. The
# housing runs from the palm's edge on F3's side (|y| = 0.023) out to the proximal joint,
# under the palm surface (flush with it), so an object in front of the palm meets the palm
# first.
_KNUCKLE_Y = (PALM_SIZE_M[1] / 2, KNUCKLE_OFFSET_M)
_KNUCKLE_HEIGHT_M = 2 * PROXIMAL_RADIUS_M
_KNUCKLE = LinkGeometry(
    "box",
    size_m=(KNUCKLE_WIDTH_M, _KNUCKLE_Y[1] - _KNUCKLE_Y[0], _KNUCKLE_HEIGHT_M),
    centre_m=(0.0, -(_KNUCKLE_Y[0] + _KNUCKLE_Y[1]) / 2, -_KNUCKLE_HEIGHT_M / 2),
)

LINK_GEOMETRY: dict[str, LinkGeometry] = {
    "palm": _PALM,
    **{f"{f}_knuckle": _KNUCKLE for f in FINGERS},
    **{f"{f}_proximal": _PROXIMAL for f in FINGERS},
    **{f"{f}_distal": _DISTAL for f in FINGERS},
}

# Link pairs not checked for self-collision: those joined by a joint, which touch by
# construction (OpenRAVE's <adjacent> entries for the same reason), and the palm with each
# proximal link, which cannot meet over the joint and spread ranges (the link clears the
# palm's edge by 3.8 mm at worst; a test sweeps it). OpenRAVE lists wam7 with Finger*-1 too.
ADJACENT_LINKS: frozenset[frozenset[str]] = frozenset(
    {frozenset({"palm", f"{f}_knuckle"}) for f in FINGERS}
    | {frozenset({f"{f}_knuckle", f"{f}_proximal"}) for f in FINGERS}
    | {frozenset({f"{f}_proximal", f"{f}_distal"}) for f in FINGERS}
    | {frozenset({"palm", f"{f}_proximal"}) for f in FINGERS}
    | {frozenset({"f1_knuckle", "f2_knuckle"})}  # OpenRAVE: Finger0-0 Finger1-0
)


_f = u.number
_v = u.numbers
_inertial = u.inertial
_box_link = u.box_link
_capsule_link = u.capsule_link
_limit = u.limit


def _finger(
    finger: str, base_xyz: tuple[float, float, float], spread: tuple[str, str] | None
) -> str:
    """Knuckle (spread or fixed), proximal and distal links of one finger."""
    knuckle, proximal, distal = f"{finger}_knuckle", f"{finger}_proximal", f"{finger}_distal"
    out = _box_link(knuckle, _KNUCKLE, "0.55 0.55 0.6 1", 0.05)
    if spread is None:  # F3: fixed, turned half a turn so that it faces F1 and F2
        out += u.joint(f"{finger}_base", "fixed", "palm", knuckle, base_xyz, rpy=(0, 0, math.pi))
    else:
        axis, mimic = spread
        out += u.joint(
            f"{finger}_spread", "revolute", "palm", knuckle, base_xyz, axis=axis,
            tail=_limit(*SPREAD_RANGE_RAD) + mimic,
        )  # fmt: skip
    # The proximal frame's z runs along the link. rpy = (π/2, 0, 0) turns it to the knuckle's
    # -y (radially out, flat: JF = 0); closing about -x swings it up towards +z.
    out += _capsule_link(proximal, _PROXIMAL, "0.3 0.3 0.35 1")
    out += u.joint(
        proximal, "revolute", knuckle, proximal, (0, -KNUCKLE_OFFSET_M, PROXIMAL_AXIS_Z_M),
        rpy=(math.pi / 2, 0, 0), axis="-1 0 0", tail=_limit(*PROXIMAL_RANGE_RAD),
    )  # fmt: skip
    out += _capsule_link(distal, _DISTAL, "0.2 0.2 0.25 1")
    coupling = (
        f'<mimic joint="{proximal}" multiplier="{_f(DISTAL_COUPLING)}" '
        f'offset="{_f(DISTAL_BEND_RAD)}"/>'
    )
    out += u.joint(
        distal, "revolute", proximal, distal, (0, 0, PROXIMAL_LENGTH_M), axis="-1 0 0",
        tail=_limit(*DISTAL_RANGE_RAD) + coupling,
    )  # fmt: skip
    return out


def urdf() -> str:
    """The hand's URDF text (deterministic)."""
    px, py, pz = PALM_SIZE_M
    palm = (
        '  <link name="palm">\n'
        + _inertial(1.0)
        + f'    <visual><origin xyz="{_v(0, 0, -pz / 2)}"/><geometry><box size="{_v(px, py, pz)}"/>'
        '</geometry><material name="palm_m"><color rgba="0.8 0.8 0.82 1"/></material></visual>\n'
        f'    <visual><origin xyz="{_v(0, 0, -pz - WRIST_LENGTH_M / 2)}"/><geometry>'
        f'<cylinder radius="{_f(WRIST_RADIUS_M)}" length="{_f(WRIST_LENGTH_M)}"/></geometry>'
        '<material name="wrist_m"><color rgba="0.7 0.7 0.72 1"/></material></visual>\n'
        f'    <collision><origin xyz="{_v(0, 0, -pz / 2)}"/><geometry>'
        f'<box size="{_v(px, py, pz)}"/></geometry></collision>\n'
        "  </link>\n"
    )
    body = palm
    body += _finger("f1", (-F12_BASE_X_M, 0.0, 0.0), ("0 0 -1", ""))
    body += _finger(
        "f2",
        (F12_BASE_X_M, 0.0, 0.0),
        ("0 0 1", '<mimic joint="f1_spread" multiplier="1" offset="0"/>'),
    )
    body += _finger("f3", (0.0, 0.0, 0.0), None)
    # The comment names the module the hand was first built in (hand.py, now this module):
    # the file keeps its bytes.
    return (
        '<?xml version="1.0"?>\n'
        "<!-- OpenRAVE's BarrettHand (src/robots/barretthand.kinbody.xml) from primitives."
        " Generated by `graspbo assets` from graspbo_worker/hand.py: do not edit. -->\n"
        '<robot name="barrett_hand">\n' + body + "</robot>\n"
    )


# -- closing ----------------------------------------------------------------------------------

PROXIMAL_MAX = PROXIMAL_RANGE_RAD[1]
DISTAL_MAX = DISTAL_RANGE_RAD[1]
# Angles at which a grasp that touched nothing measures its gap (every finger closed to each).
CLOSING_GAP_ANGLES = tuple(math.radians(a) for a in range(0, 141, 20))


def clamped_distal(q: float) -> float:
    """The rigidly coupled distal angle, within the distal joint's range."""
    return min(coupled_distal(q), DISTAL_RANGE_RAD[1])


@dataclass(frozen=True)
class FingerSpeeds:
    """Largest speed (m/rad) of a point of each link per radian of the moving joint."""

    proximal_coupled: float
    distal_coupled: float
    distal_alone: float

    @classmethod
    def of_hand(cls) -> FingerSpeeds:
        lp = PROXIMAL_LENGTH_M + PROXIMAL_RADIUS_M
        ld = DISTAL_LENGTH_M
        return cls(
            proximal_coupled=lp,
            distal_coupled=PROXIMAL_LENGTH_M + ld + DISTAL_COUPLING * ld,
            distal_alone=ld,
        )


_SPEEDS = FingerSpeeds.of_hand()

# The BH8-280's drive (Barrett's data sheet): 1.0 s from open to closed (140° of the proximal
# joint) and 15 N at the fingertip. The proximal motor's limit is 15 N at the tip of the
# straight finger (0.125 m); the distal's after a breakaway, 15 N at its own tip (0.055 m).
# After a breakaway the distal closes at the rate the rigid coupling gives it.
PROXIMAL_SPEED_RAD_S = PROXIMAL_RANGE_RAD[1] / 1.0
FINGERTIP_FORCE_N = 15.0
PROXIMAL_TORQUE_NM = FINGERTIP_FORCE_N * (PROXIMAL_LENGTH_M + DISTAL_LENGTH_M)
DISTAL_TORQUE_NM = FINGERTIP_FORCE_N * DISTAL_LENGTH_M


def finger_drive(finger: str, breakaway: bool) -> FingerDrive:
    distal = Coupling(
        f"{finger}_distal",
        ratio=DISTAL_COUPLING,
        offset=DISTAL_BEND_RAD,
        velocity=PROXIMAL_SPEED_RAD_S * DISTAL_COUPLING,
        effort=DISTAL_TORQUE_NM,
        limit=DISTAL_RANGE_RAD[1],
    )
    return FingerDrive(
        finger,
        f"{finger}_proximal",
        direction=1.0,
        velocity=PROXIMAL_SPEED_RAD_S,
        effort=PROXIMAL_TORQUE_NM,
        limit=PROXIMAL_RANGE_RAD[1],
        coupled=distal,
        breakaway=breakaway,
    )


@dataclass(frozen=True)
class FingerClosure:
    proximal_rad: float
    distal_rad: float
    stopped_by: str  # "object", "hand" or "limit"


class BarrettHand:
    """OpenRAVE's BarrettHand behind :class:`graspbo_worker.hands.base.HandModel`."""

    spec: HandSpec = HANDS["barrett"]
    urdf_name = "barrett_like.urdf"
    links = LINK_GEOMETRY
    fingers = FINGERS
    # Capsule fingers: the engine's closest point per triangle is the contact. The palm and
    # knuckle boxes stay as OpenRAVE reports them too.
    contact_samples: Mapping[str, SurfaceSamples] = {}
    self_collision_exempt = ADJACENT_LINKS

    def urdf(self) -> str:
        return urdf()

    def drives(self, closure_name: str) -> tuple[FingerDrive, ...]:
        return tuple(finger_drive(f, closure_name == "breakaway") for f in FINGERS)

    def open(self, grasper: Grasper, params: Mapping[str, float]) -> dict[str, float]:
        """OpenRAVE's ReleaseFingers: every finger flat (JF = 0), spread as commanded."""
        spread = params.get("spread_rad", 0.0)
        joints = {"f1_spread": spread, "f2_spread": spread}
        for f in FINGERS:
            joints[f"{f}_proximal"] = 0.0
            joints[f"{f}_distal"] = clamped_distal(0.0)
        for name, value in joints.items():
            grasper.set_joint(name, value)
        return joints

    def close(self, grasper: Grasper, closure_name: str) -> Closing:
        """F1, F2, F3 in turn (``rigid``, or ``breakaway``: the TorqueSwitch)."""
        joints = dict(grasper.joints)
        stops: dict[str, str] = {}
        for f in FINGERS:
            finger = close_finger(grasper, f, closure_name == "breakaway")
            joints[f"{f}_proximal"] = finger.proximal_rad
            joints[f"{f}_distal"] = finger.distal_rad
            stops[f] = finger.stopped_by
        return Closing(joints, stops)

    def gap_configurations(self, params: Mapping[str, float]) -> Sequence[dict[str, float]]:
        """Every finger closed together to 0°, 20°, ..., 140° (rigid coupling)."""
        configurations = []
        for q in CLOSING_GAP_ANGLES:
            joints = {}
            for f in FINGERS:
                joints[f"{f}_proximal"] = q
                joints[f"{f}_distal"] = clamped_distal(q)
            configurations.append(joints)
        return configurations

    def link_bounds(self, grasper: Grasper) -> list[tuple[float, int]]:
        """Palm and knuckles: the box of where they can be at any spread; the finger links:
        their segments' bounding boxes less their radius."""
        index = grasper.link_index
        palm_region = grasper.points_gap(_PALM_REGION_CORNERS)
        bounds = [(palm_region, index["palm"])]
        bounds += [(palm_region, index[f"{f}_knuckle"]) for f in FINGERS]
        for f in FINGERS:
            bounds.append((_box_gap(grasper, f, distal=False), index[f"{f}_proximal"]))
            bounds.append((_box_gap(grasper, f, distal=True), index[f"{f}_distal"]))
        return bounds


# Palm and knuckles at any spread, in the hand frame: |x| <= 0.025 + |(0.05, 0.012)|,
# |y| <= |(0.05, 0.012)|, from the knuckles' underside to the palm surface.
_REACH_XY = math.hypot(KNUCKLE_OFFSET_M, KNUCKLE_WIDTH_M / 2)
_PALM_REGION_CORNERS = [
    (sx * (F12_BASE_X_M + _REACH_XY), sy * _REACH_XY, z)
    for sx in (-1.0, 1.0)
    for sy in (-1.0, 1.0)
    for z in (-2 * PROXIMAL_RADIUS_M, 0.0)
]


def _box_gap(grasper: Grasper, finger: str, distal: bool) -> float:
    """Lower bound of a finger link's distance to the object: the gap between the link's
    bounding box and the object's (forward kinematics in Python, no engine call)."""
    joints = grasper.joints
    segments = finger_segments(
        finger,
        joints["f1_spread"],
        joints[f"{finger}_proximal"],
        joints[f"{finger}_distal"],
    )
    if distal:
        return grasper.points_gap(segments[1]) - DISTAL_RADIUS_M
    return grasper.points_gap(segments[0]) - PROXIMAL_RADIUS_M


def _self_probes(grasper: Grasper, finger: str) -> tuple[Probe | None, Probe | None]:
    """The finger's proximal and distal links, each against the links of the hand it
    could meet (or None when there are none).

    Left out: the links joined to it (:data:`ADJACENT_LINKS`); those that the open
    finger already overlaps (primitive knuckles can meet F3's base near spread 150°,
    which the real hand's shapes avoid); and those lying clear of the plane the finger
    closes in by more than its radius, which it cannot reach however far it closes (the
    other links stand still meanwhile): at spread 0 F1 and F2 close beside each other
    and F3 between them.
    """
    import pybullet as pb

    joints = grasper.joints
    spread = joints["f1_spread"]
    (ox, oy, _), (nx, ny, _) = finger_plane(finger, spread)  # the normal is level
    clearance: dict[int, float] = {}  # other link -> its gap to the plane, less its radius
    for other, other_index in grasper.link_index.items():
        if other.startswith(finger):
            continue
        points, radius = link_hull_points(other, spread, joints)
        sides = [nx * (p[0] - ox) + ny * (p[1] - oy) for p in points]
        low, high = min(sides), max(sides)
        gap = 0.0 if low < 0 < high else min(abs(low), abs(high))
        clearance[other_index] = gap - radius
    own_knuckle = grasper.link_index[f"{finger}_knuckle"]
    clearance[own_knuckle] = 0.0
    probes: list[Probe | None] = []
    for part in ("proximal", "distal"):
        link = f"{finger}_{part}"
        index = grasper.link_index[link]
        skip = {index}
        for pair in ADJACENT_LINKS:
            if link in pair:
                skip |= {grasper.link_index[other] for other in pair if other != link}
        for p in pb.getClosestPoints(
            grasper.body, grasper.body, 0.0, linkIndexA=index, physicsClientId=grasper.client
        ):
            if p[DISTANCE] < -closure.PENETRATION_M:
                skip.add(p[LINK_INDEX_B])
        reach = LINK_GEOMETRY[link].radius_m + closure.TARGET_GAP_M
        targets = [
            other
            for other, gap in clearance.items()
            if other not in skip and gap - reach <= closure.GAP_TOLERANCE_M
        ]
        probes.append(
            Probe(
                grasper.client,
                grasper.body,
                index,
                grasper.body,
                targets,
                radii=_SELF_RADII,
            )
            if targets
            else None
        )
    return probes[0], probes[1]


def close_finger(grasper: Grasper, finger: str, breakaway: bool) -> FingerClosure:
    target = closure.TARGET_GAP_M
    prox_name, dist_name = f"{finger}_proximal", f"{finger}_distal"
    radii = grasper.link_radii
    prox_obj = Probe(
        grasper.client, grasper.body, grasper.link_index[prox_name], grasper.obstacle,
        bound=_bound(grasper, finger, distal=False), hull=grasper.hull, radii=radii,
    )  # fmt: skip
    dist_obj = Probe(
        grasper.client, grasper.body, grasper.link_index[dist_name], grasper.obstacle,
        bound=_bound(grasper, finger, distal=True), hull=grasper.hull, radii=radii,
    )  # fmt: skip
    prox_self, dist_self = _self_probes(grasper, finger)
    prox_tracks = [
        Track(probe, _SPEEDS.proximal_coupled) for probe in (prox_obj, prox_self) if probe
    ]
    dist_tracks = [Track(probe, _SPEEDS.distal_coupled) for probe in (dist_obj, dist_self) if probe]
    tracks = prox_tracks + dist_tracks
    binding: dict[float, Track] = {}  # angle -> the track nearest there

    def coupled(q: float) -> tuple[float, float, bool]:
        grasper.set_joint(prox_name, q)
        grasper.set_joint(dist_name, clamped_distal(q))
        return conservative_step(tracks, q, target, binding)

    q_p, touched = closure.first_contact(coupled, 0.0, PROXIMAL_MAX)
    q_d = clamped_distal(q_p)
    grasper.set_joint(prox_name, q_p)
    grasper.set_joint(dist_name, q_d)
    stop = binding.get(q_p)
    stopped_by = "limit" if not touched or stop is None else _obstacle(stop)
    if not breakaway or (touched and stop in dist_tracks):
        return FingerClosure(q_p, q_d, stopped_by)

    # TorqueSwitch: the proximal link is held, the distal closes on alone.
    alone = [t.restart(_SPEEDS.distal_alone) for t in dist_tracks]
    binding.clear()

    def distal_alone(qd: float) -> tuple[float, float, bool]:
        grasper.set_joint(dist_name, qd)
        return conservative_step(alone, qd, target, binding)

    q_d, touched = closure.first_contact(distal_alone, q_d, DISTAL_MAX)
    grasper.set_joint(dist_name, q_d)
    stop = binding.get(q_d)
    if touched and stop is not None:
        stopped_by = _obstacle(stop)
    return FingerClosure(q_p, q_d, stopped_by)


def _bound(grasper: Grasper, finger: str, distal: bool) -> Callable[[], float]:
    return lambda: _box_gap(grasper, finger, distal)


def _obstacle(track: Track) -> str:
    return "hand" if track.probe.is_self else "object"


MODEL = BarrettHand()
