"""OpenRAVE's BarrettHand (the paper's simulator) built from primitives, and its URDF.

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
  the coupled angle for the real BH8-280's TorqueSwitch breakaway (optional, see
  :mod:`graspbo_worker.closure`).

Collision geometry: a box palm, a box knuckle per finger (between its base on the palm and
its proximal joint; OpenRAVE's ``Finger*-0`` collide), capsule proximal and distal links
(smooth closest points and normals). The palm surface is the hand's foremost face when open:
the knuckles lie flush with it and the flat fingers stand proud of it only beyond its edge,
so an object in front of the palm does not start inside the hand.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

__all__ = [
    "ADJACENT_LINKS",
    "DISTAL_BEND_RAD",
    "DISTAL_COUPLING",
    "DISTAL_LENGTH_M",
    "DISTAL_RADIUS_M",
    "DISTAL_RANGE_RAD",
    "F12_BASE_X_M",
    "FINGERS",
    "KNUCKLE_OFFSET_M",
    "LINK_GEOMETRY",
    "PALM_SIZE_M",
    "PROXIMAL_AXIS_Z_M",
    "PROXIMAL_LENGTH_M",
    "PROXIMAL_RADIUS_M",
    "PROXIMAL_RANGE_RAD",
    "SPREAD_RANGE_RAD",
    "LinkGeometry",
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


def _f(x: float) -> str:
    # Fixed formatting keeps the generated URDF byte-identical across runs.
    return f"{x:.6f}".rstrip("0").rstrip(".") if x != 0 else "0"


def _v(*xs: float) -> str:
    return " ".join(_f(x) for x in xs)


def _inertial(mass: float) -> str:
    i = mass * 1e-4
    return (
        f'    <inertial><mass value="{_f(mass)}"/>'
        f'<inertia ixx="{_f(i)}" ixy="0" ixz="0" iyy="{_f(i)}" iyz="0" izz="{_f(i)}"/></inertial>\n'
    )


def _box_link(name: str, geom: LinkGeometry, rgba: str, mass: float) -> str:
    origin = f'<origin xyz="{_v(*geom.centre_m)}"/>'
    shape = f'<box size="{_v(*geom.size_m)}"/>'
    return (
        f'  <link name="{name}">\n'
        + _inertial(mass)
        + f"    <visual>{origin}<geometry>{shape}</geometry>"
        f'<material name="{name}_m"><color rgba="{rgba}"/></material></visual>\n'
        f"    <collision>{origin}<geometry>{shape}</geometry></collision>\n"
        "  </link>\n"
    )


def _capsule_link(name: str, geom: LinkGeometry, rgba: str) -> str:
    length = geom.z1_m - geom.z0_m
    mid = (geom.z0_m + geom.z1_m) / 2
    shape = f'<capsule radius="{_f(geom.radius_m)}" length="{_f(length)}"/>'
    origin = f'<origin xyz="{_v(0, 0, mid)}"/>'
    return (
        f'  <link name="{name}">\n'
        + _inertial(0.1)
        + f"    <visual>{origin}<geometry>{shape}</geometry>"
        f'<material name="{name}_m"><color rgba="{rgba}"/></material></visual>\n'
        f"    <collision>{origin}<geometry>{shape}</geometry></collision>\n"
        "  </link>\n"
    )


def _limit(lo: float, hi: float) -> str:
    return f'<limit lower="{_f(lo)}" upper="{_f(hi)}" effort="5" velocity="1"/>'


def _finger(
    finger: str, base_xyz: tuple[float, float, float], spread: tuple[str, str] | None
) -> str:
    """Knuckle (spread or fixed), proximal and distal links of one finger."""
    out = _box_link(f"{finger}_knuckle", _KNUCKLE, "0.55 0.55 0.6 1", 0.05)
    if spread is None:  # F3: fixed, turned half a turn so that it faces F1 and F2
        out += (
            f'  <joint name="{finger}_base" type="fixed"><parent link="palm"/>'
            f'<child link="{finger}_knuckle"/>'
            f'<origin xyz="{_v(*base_xyz)}" rpy="{_v(0, 0, math.pi)}"/></joint>\n'
        )
    else:
        axis, mimic = spread
        out += (
            f'  <joint name="{finger}_spread" type="revolute"><parent link="palm"/>'
            f'<child link="{finger}_knuckle"/><origin xyz="{_v(*base_xyz)}"/>'
            f'<axis xyz="{axis}"/>{_limit(*SPREAD_RANGE_RAD)}{mimic}</joint>\n'
        )
    # The proximal frame's z runs along the link. rpy = (π/2, 0, 0) turns it to the knuckle's
    # -y (radially out, flat: JF = 0); closing about -x swings it up towards +z.
    out += _capsule_link(f"{finger}_proximal", _PROXIMAL, "0.3 0.3 0.35 1")
    out += (
        f'  <joint name="{finger}_proximal" type="revolute"><parent link="{finger}_knuckle"/>'
        f'<child link="{finger}_proximal"/>'
        f'<origin xyz="{_v(0, -KNUCKLE_OFFSET_M, PROXIMAL_AXIS_Z_M)}" '
        f'rpy="{_v(math.pi / 2, 0, 0)}"/><axis xyz="-1 0 0"/>'
        f"{_limit(*PROXIMAL_RANGE_RAD)}</joint>\n"
    )
    out += _capsule_link(f"{finger}_distal", _DISTAL, "0.2 0.2 0.25 1")
    out += (
        f'  <joint name="{finger}_distal" type="revolute"><parent link="{finger}_proximal"/>'
        f'<child link="{finger}_distal"/>'
        f'<origin xyz="{_v(0, 0, PROXIMAL_LENGTH_M)}"/><axis xyz="-1 0 0"/>'
        f"{_limit(*DISTAL_RANGE_RAD)}"
        f'<mimic joint="{finger}_proximal" multiplier="{_f(DISTAL_COUPLING)}" '
        f'offset="{_f(DISTAL_BEND_RAD)}"/></joint>\n'
    )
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
    return (
        '<?xml version="1.0"?>\n'
        "<!-- OpenRAVE's BarrettHand (src/robots/barretthand.kinbody.xml) from primitives."
        " Generated by `graspbo assets` from graspbo_worker/hand.py: do not edit. -->\n"
        '<robot name="barrett_hand">\n' + body + "</robot>\n"
    )
