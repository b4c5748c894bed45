"""A BarrettHand BH8-280-like hand built from primitives, and its URDF.

Hand frame (the URDF's base link ``palm``): origin at the centre of the palm surface,
+z = palm normal (towards the object), F1 and F2 at x = -/+ ``F12_BASE_X_M``, F3 on +y.

Kinematics (BarrettHand manual and OpenRAVE's model, see shared/reference/grasping-facts.md):

- spread ``s`` in [0, π]: F1 turns by -s and F2 by +s about palm-normal axes through their
  bases, so at s = 0 both sit at y = -``KNUCKLE_OFFSET_M`` opposite F3 and at s = π/2 they
  face each other. URDF has two joints; the simulator couples them (``mimic`` documents it).
- proximal ``q`` in [0, 140°] about an axis ``KNUCKLE_HEIGHT_M`` above the palm, 0 = finger
  straight out along +z, closing towards the palm centre.
- distal joint = ``q / 3`` (coupled) in [0, 48°] on top of a fixed bend ``DISTAL_BEND_RAD``
  built into the joint's origin; TorqueSwitch breakaway lets it close further alone.

Collision geometry is a box palm and capsule links (smooth closest points and normals).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

__all__ = [
    "DISTAL_BEND_RAD",
    "DISTAL_COUPLING",
    "DISTAL_LENGTH_M",
    "DISTAL_RADIUS_M",
    "DISTAL_RANGE_RAD",
    "F12_BASE_X_M",
    "FINGERS",
    "KNUCKLE_HEIGHT_M",
    "KNUCKLE_OFFSET_M",
    "LINK_GEOMETRY",
    "PALM_SIZE_M",
    "PROXIMAL_LENGTH_M",
    "PROXIMAL_RADIUS_M",
    "PROXIMAL_RANGE_RAD",
    "SPREAD_RANGE_RAD",
    "LinkGeometry",
    "urdf",
]

PALM_SIZE_M = (0.076, 0.10, 0.012)  # x (F1-F2), y (closing direction), thickness
WRIST_RADIUS_M = 0.045
WRIST_LENGTH_M = 0.068  # from the wrist base to the back of the palm (surface 0.08 above it)
F12_BASE_X_M = 0.025
KNUCKLE_OFFSET_M = 0.05
KNUCKLE_HEIGHT_M = 0.008
PROXIMAL_LENGTH_M = 0.07
PROXIMAL_RADIUS_M = 0.012
DISTAL_LENGTH_M = 0.055  # joint to fingertip
DISTAL_RADIUS_M = 0.009
PROXIMAL_RANGE_RAD = (0.0, math.radians(140.0))
DISTAL_BEND_RAD = 0.8727
DISTAL_RANGE_RAD = (0.0, math.radians(48.0))
DISTAL_COUPLING = 1.0 / 3.0
SPREAD_RANGE_RAD = (0.0, math.pi)

FINGERS = ("f1", "f2", "f3")


@dataclass(frozen=True)
class LinkGeometry:
    """A link's primitive in its own frame: a box (``size_m``) or a capsule along local z
    (segment from ``z0_m`` to ``z1_m``, ``radius_m``)."""

    shape: str
    size_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    centre_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    radius_m: float = 0.0
    z0_m: float = 0.0
    z1_m: float = 0.0
    collision: bool = True  # False: drawn only (the knuckles)

    def to_dict(self) -> dict[str, Any]:
        if self.shape == "box":
            return {
                "shape": "box",
                "size_m": list(self.size_m),
                "centre_m": list(self.centre_m),
                "collision": self.collision,
            }
        return {
            "shape": "capsule",
            "radius_m": self.radius_m,
            "from_m": [0.0, 0.0, self.z0_m],
            "to_m": [0.0, 0.0, self.z1_m],
            "collision": self.collision,
        }


_PALM = LinkGeometry("box", size_m=PALM_SIZE_M, centre_m=(0.0, 0.0, -PALM_SIZE_M[2] / 2))
_PROXIMAL = LinkGeometry("capsule", radius_m=PROXIMAL_RADIUS_M, z1_m=PROXIMAL_LENGTH_M)
_DISTAL = LinkGeometry("capsule", radius_m=DISTAL_RADIUS_M, z1_m=DISTAL_LENGTH_M - DISTAL_RADIUS_M)

_KNUCKLE = LinkGeometry(
    "box",
    size_m=(0.02, KNUCKLE_OFFSET_M, KNUCKLE_HEIGHT_M),
    centre_m=(0.0, -KNUCKLE_OFFSET_M / 2, KNUCKLE_HEIGHT_M / 2),
    collision=False,
)

LINK_GEOMETRY: dict[str, LinkGeometry] = {
    "palm": _PALM,
    **{f"{f}_knuckle": _KNUCKLE for f in FINGERS},
    **{f"{f}_proximal": _PROXIMAL for f in FINGERS},
    **{f"{f}_distal": _DISTAL for f in FINGERS},
}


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


def _finger(
    finger: str, base_xyz: tuple[float, float, float], spread: tuple[str, str] | None
) -> str:
    """Knuckle (spread or fixed), proximal and distal links of one finger."""
    grey = "0.55 0.55 0.6 1"
    out = f'  <link name="{finger}_knuckle">\n' + _inertial(0.05)
    out += (
        f'    <visual><origin xyz="{_v(*_KNUCKLE.centre_m)}"/>'
        f'<geometry><box size="{_v(*_KNUCKLE.size_m)}"/></geometry>'
        f'<material name="{finger}_knuckle_m"><color rgba="{grey}"/></material></visual>\n'
        "  </link>\n"
    )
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
            f'<axis xyz="{axis}"/>'
            f'<limit lower="{_f(SPREAD_RANGE_RAD[0])}" upper="{_f(SPREAD_RANGE_RAD[1])}" '
            f'effort="5" velocity="1"/>{mimic}</joint>\n'
        )
    out += _capsule_link(f"{finger}_proximal", _PROXIMAL, "0.3 0.3 0.35 1")
    out += (
        f'  <joint name="{finger}_proximal" type="revolute"><parent link="{finger}_knuckle"/>'
        f'<child link="{finger}_proximal"/>'
        f'<origin xyz="{_v(0, -KNUCKLE_OFFSET_M, KNUCKLE_HEIGHT_M)}"/><axis xyz="-1 0 0"/>'
        f'<limit lower="{_f(PROXIMAL_RANGE_RAD[0])}" upper="{_f(PROXIMAL_RANGE_RAD[1])}" '
        'effort="5" velocity="1"/></joint>\n'
    )
    out += _capsule_link(f"{finger}_distal", _DISTAL, "0.2 0.2 0.25 1")
    out += (
        f'  <joint name="{finger}_distal" type="revolute"><parent link="{finger}_proximal"/>'
        f'<child link="{finger}_distal"/>'
        f'<origin xyz="{_v(0, 0, PROXIMAL_LENGTH_M)}" rpy="{_v(-DISTAL_BEND_RAD, 0, 0)}"/>'
        '<axis xyz="-1 0 0"/>'
        f'<limit lower="{_f(DISTAL_RANGE_RAD[0])}" upper="{_f(DISTAL_RANGE_RAD[1])}" '
        'effort="5" velocity="1"/>'
        f'<mimic joint="{finger}_proximal" multiplier="{_f(DISTAL_COUPLING)}" offset="0"/>'
        "</joint>\n"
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
        "<!-- BarrettHand BH8-280-like hand from primitives. Generated by `graspbo assets`"
        " from graspbo_worker/hand.py: do not edit. -->\n"
        '<robot name="barrett_like_hand">\n' + body + "</robot>\n"
    )
