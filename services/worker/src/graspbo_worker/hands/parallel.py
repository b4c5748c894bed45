"""A parallel-jaw gripper with the Franka Hand's geometry, built from boxes, and its URDF.

Sources (the Franka Hand's description, read with the project's search tool):

- ``frankaemika/franka_ros``, ``franka_description/robots/common/franka_hand.xacro`` (the
  same numbers in ``frankaemika/franka_description``,
  ``end_effectors/common/franka_hand.xacro``): two prismatic finger joints at
  ``xyz="0 0 0.0584"`` above the hand's flange frame, axes ``0 1 0`` and ``0 -1 0``,
  ``lower="0.0" upper="0.04"`` (each finger 0-40 mm from the centre, the second a
  ``<mimic>`` of the first); each finger's collision boxes in its own frame: the rubber
  fingertip pad ``17.5 x 15.2 x 18.5 mm`` at ``(0, 7.58, 45.25) mm``, the screw mount
  ``22 x 15 x 20 mm`` at ``(0, 18.5, 11) mm``, the diagonal web ``17.5 x 7 x 23.5 mm`` at
  ``(0, 15.9, 28.35) mm`` turned 30° about x; the TCP at 0.1034 m (the pads' middle).
  ``google-deepmind/mujoco_menagerie``, ``franka_emika_panda/mjx_hand.xml``: the same pad
  box (half sizes ``0.00875 0.0076 0.00825``) and the hand body's coarse capsule.
- The hand body: franka_ros's collision mesh ``franka_description/meshes/collision/hand.stl``,
  measured as PyBullet ships it (``pybullet_data/franka_panda/meshes/collision/hand.obj``,
  bounds x ±0.0316, y -0.104 .. 0.1004, z up to 0.066 m; about ±0.019 m in x over its front
  46 mm) and the menagerie's visual ``hand_3.obj`` (front face at z = 0.0657-0.066 m,
  y ±0.1026 m).
- libfranka (``gripper.h``): ``Gripper::grasp(width, speed, force, epsilon_inner = 0.005,
  epsilon_outer = 0.005)``: the fingers close together until they hold the object; the
  maximum opening is 80 mm (``GripperState::max_width``).

Hand frame (the URDF's base link ``palm``), as every hand's (:mod:`graspbo_worker.hands.base`):
origin at the centre of the palm surface, the hand body's front face, 0.066 m in front of
the Franka flange; +z = palm normal = approach direction; the jaws move along ±y (``left``
on +y, ``right`` on -y), so at zero roll they close horizontally across the approach axis
and ``offset_m`` slides the gripper up and down the object; x (vertical at zero roll) is
across the closing plane.

Primitives (hand frame, metres; ``q`` = a jaw's opening, the distance of its pad's inner
face from the centre plane y = 0):

- palm: box x 0.04 (the body's front 46 mm are about ±0.019), y 0.204 (±0.102), z 0.066
  (flange to palm surface); the flange disc (±0.0316, its rear 10 mm) is left out, 56 mm
  behind the palm surface, out of reach of an object in front of it.
- pad: box 0.0175 x 0.0152 x 0.0185, inner face at y = ±q (Franka's 7.58 mm centre is 7.6
  here, so that the opening is exactly 2 q), z 0.0284 .. 0.0469. :data:`REACH_M` = 0.0469:
  the pad's tip is the farthest any point of a jaw gets in front of the palm surface.
- finger: box 0.022 x 0.015 x 0.0284 between the palm surface and the pad, inner face 11 mm
  outboard of the pad's (the screw mount's inner face). Franka's screw mount starts 6.6 mm
  inside the hand body's slot (here it starts at the palm surface, so that the palm surface
  stays the hand's foremost face between the jaws), and the diagonal web's slant, which
  reaches 3.6 mm further in just below the pad, is left out.

:data:`HALF_WIDTH_M` = 0.02 (the palm; fingers 0.011, pads 0.00875) is the hand's
half-extent across the closing plane. Jaw travel ``q`` in [0, 0.04] (:data:`OPEN_M`): the
pads meet at q = 0, 80 mm apart when open.

Closing (``close``): both jaws close from ``OPEN_M`` together and symmetrically, as
``Gripper::grasp`` drives them, and **each jaw stops on its own** at its first contact with
the object (the same conservative advancement to ``closure.TARGET_GAP_M`` as every hand, a
jaw's points moving 1 m per metre of travel), or at q = 0. A rigidly coupled pair would
stop both jaws when the first touches, leaving the other in the air whenever the object is
not centred between them (any lateral offset, any pose noise, any object not symmetric
about the closing plane). The real gripper does not end like that: the first jaw pushes
the object (or the compliant arm lets the hand shift) until both jaws hold it, which in
the object's frame, with the object where it was put, is each jaw stopping at its own
contact: what a compliant parallel closure does, and what Dex-Net's parallel-jaw
``close_fingers`` computes. The jaws cannot meet each other before q = 0, so the order of
the two stops does not matter and each jaw closes once, alone.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING

from graspbo_common.hands import HANDS, HandSpec

from graspbo_worker import closure
from graspbo_worker.hands import urdf as u
from graspbo_worker.hands.base import Closing, LinkGeometry, Point, SurfaceSamples, box_corners
from graspbo_worker.hands.drives import FingerDrive
from graspbo_worker.probes import Probe, Track, conservative_step

if TYPE_CHECKING:
    from graspbo_worker.grasper import Grasper

__all__ = [
    "FINGER_SIZE_M",
    "HALF_WIDTH_M",
    "JAWS",
    "JOINT_Z_M",
    "LINK_GEOMETRY",
    "MODEL",
    "OPEN_M",
    "PAD_SIZE_M",
    "PALM_SIZE_M",
    "REACH_M",
    "ParallelJawHand",
    "link_corners",
    "urdf",
]

FLANGE_TO_PALM_M = 0.066
PALM_SIZE_M = (0.04, 0.204, FLANGE_TO_PALM_M)
JOINT_Z_M = 0.0584 - FLANGE_TO_PALM_M  # the finger joints, 7.6 mm behind the palm surface
OPEN_M = 0.04  # a jaw's travel: the pad's inner face 0 .. 40 mm from the centre
PAD_SIZE_M = (0.0175, 0.0152, 0.0185)
PAD_ABOVE_JOINT_M = 0.04525  # the pad's centre above the finger joint (franka_hand.xacro)
PAD_BASE_Z_M = JOINT_Z_M + PAD_ABOVE_JOINT_M - PAD_SIZE_M[2] / 2  # 28.4 mm before the palm
FINGER_SIZE_M = (0.022, 0.015, PAD_BASE_Z_M)
FINGER_INSET_M = 0.011  # the finger's inner face, outboard of the pad's
REACH_M = PAD_BASE_Z_M + PAD_SIZE_M[2]
HALF_WIDTH_M = max(PALM_SIZE_M[0], FINGER_SIZE_M[0], PAD_SIZE_M[0]) / 2

JAWS = ("left", "right")
# The Franka Hand's data sheet: 70 N continuous grasping force, 0.05 m/s per finger.
JAW_FORCE_N = 70.0
JAW_SPEED_M_S = 0.05
_SIGN = {"left": 1.0, "right": -1.0}
# Openings at which a grasp that touched nothing measures its gap: 10 mm apart, less than a
# pad's or a finger's thickness, so together they cover every place a jaw passes through.
GAP_OPENINGS_M = (0.04, 0.03, 0.02, 0.01, 0.0)


def _pad(side: str) -> LinkGeometry:
    s = _SIGN[side]
    size_y = PAD_SIZE_M[1]
    # The link frame is at the joint, (0, ±q, JOINT_Z_M): the pad's inner face at its y = 0.
    return LinkGeometry("box", size_m=PAD_SIZE_M, centre_m=(0.0, s * size_y / 2, PAD_ABOVE_JOINT_M))


def _finger(side: str) -> LinkGeometry:
    s = _SIGN[side]
    y = FINGER_INSET_M + FINGER_SIZE_M[1] / 2
    z = -JOINT_Z_M + FINGER_SIZE_M[2] / 2  # from the palm surface to the pad
    return LinkGeometry("box", size_m=FINGER_SIZE_M, centre_m=(0.0, s * y, z))


_PALM = LinkGeometry("box", size_m=PALM_SIZE_M, centre_m=(0.0, 0.0, -PALM_SIZE_M[2] / 2))

LINK_GEOMETRY: dict[str, LinkGeometry] = {
    "palm": _PALM,
    **{f"{side}_finger": _finger(side) for side in JAWS},
    **{f"{side}_pad": _pad(side) for side in JAWS},
}


# PyBullet's collision margin of a URDF box: the box is its shape shrunk by this much and
# grown back by a ball of this radius, so its edges and corners are rounded with it.
BOX_MARGIN_M = 0.001


def _pad_face_samples() -> SurfaceSamples:
    """A pad's gripping face as PyBullet has it (its link frame: the face is y = 0): the
    rounded rim of the shrunk face, four capsules of radius ``BOX_MARGIN_M`` along its edges
    (two along the approach axis z, two across it) and four balls at its corners. A face
    contact's extent is decided by the corners that touch (an edge lying on a face has its
    nearest point anywhere along it), a line contact's by where the edges meet the line,
    and the extent is what the wrench space's torques depend on (contacts between them,
    with the same normal, add nothing)."""
    m = BOX_MARGIN_M
    hx = PAD_SIZE_M[0] / 2 - m
    z0 = PAD_ABOVE_JOINT_M - PAD_SIZE_M[2] / 2 + m
    z1 = PAD_ABOVE_JOINT_M + PAD_SIZE_M[2] / 2 - m
    corners = [((x, m, z), (x, m, z)) for x in (-hx, hx) for z in (z0, z1)]
    along = [((x, m, z0), (x, m, z1)) for x in (-hx, hx)]
    across = [((-hx, m, z), (hx, m, z)) for z in (z0, z1)]
    return SurfaceSamples(m, tuple(corners + along + across))


def _palm_face_samples() -> SurfaceSamples:
    """The palm surface (the hand body's front face, z = 0 in the hand frame) as PyBullet
    has it: its shrunk outline's four corners and four edges, radius ``BOX_MARGIN_M``, as
    for the pads. The palm lies flat on an object's face wherever ``distance_m`` is 0."""
    m = BOX_MARGIN_M
    hx, hy = PALM_SIZE_M[0] / 2 - m, PALM_SIZE_M[1] / 2 - m
    corners = [((x, y, -m), (x, y, -m)) for x in (-hx, hx) for y in (-hy, hy)]
    along_y = [((x, -hy, -m), (x, hy, -m)) for x in (-hx, hx)]
    along_x = [((-hx, y, -m), (hx, y, -m)) for y in (-hy, hy)]
    return SurfaceSamples(m, tuple(corners + along_y + along_x))


def _mirrored(samples: SurfaceSamples) -> SurfaceSamples:
    """The right pad's: y -> -y."""
    flip = tuple(((a[0], -a[1], a[2]), (b[0], -b[1], b[2])) for a, b in samples.segments)
    return SurfaceSamples(samples.radius_m, flip)


def joint_name(side: str) -> str:
    return f"{side}_finger"


def link_corners(link: str, joints: Mapping[str, float]) -> list[Point]:
    """The corners of a link's box in the hand frame, the jaws at ``joints`` (openings, m)."""
    geometry = LINK_GEOMETRY[link]
    if link == "palm":
        return box_corners(geometry)
    side = link.split("_", maxsplit=1)[0]
    return box_corners(geometry, (0.0, _SIGN[side] * joints[joint_name(side)], JOINT_Z_M))


def _prismatic(side: str) -> str:
    return u.joint(
        joint_name(side), "prismatic", "palm", f"{side}_finger", (0, 0, JOINT_Z_M),
        axis=u.numbers(0, _SIGN[side], 0),
        tail=f'<limit lower="0" upper="{u.number(OPEN_M)}" effort="100" velocity="0.2"/>',
    )  # fmt: skip


def _fixed(side: str) -> str:
    return u.joint(f"{side}_pad", "fixed", f"{side}_finger", f"{side}_pad", (0, 0, 0))


def urdf() -> str:
    """The gripper's URDF text (deterministic). No ``<mimic>``: each jaw stops on its own."""
    body = u.box_link("palm", _PALM, "0.9 0.9 0.92 1", 0.73)
    for side in JAWS:
        body += u.box_link(
            f"{side}_finger", LINK_GEOMETRY[f"{side}_finger"], "0.85 0.85 0.87 1", 0.015
        )
        body += _prismatic(side)
        body += u.box_link(f"{side}_pad", LINK_GEOMETRY[f"{side}_pad"], "0.26 0.26 0.26 1", 0.005)
        body += _fixed(side)
    return (
        '<?xml version="1.0"?>\n'
        "<!-- A parallel-jaw gripper with the Franka Hand's geometry (franka_description"
        " franka_hand.xacro) from primitives. Generated by `graspbo assets` from"
        " graspbo_worker/hands/parallel.py: do not edit. -->\n"
        '<robot name="parallel_jaw">\n' + body + "</robot>\n"
    )


class ParallelJawHand:
    """The parallel-jaw gripper behind :class:`graspbo_worker.hands.base.HandModel`."""

    spec: HandSpec = HANDS["parallel"]
    urdf_name = "parallel_jaw.urdf"
    links = LINK_GEOMETRY
    fingers = JAWS
    # The pads' gripping faces and the palm surface: a patch on a face or a line along a
    # cylinder's side, not the engine's one point per triangle (the fingers' boxes, which
    # touch an object only beside the pads, are reported as the engine answers).
    contact_samples: Mapping[str, SurfaceSamples] = {
        "palm": _palm_face_samples(),
        "left_pad": _pad_face_samples(),
        "right_pad": _mirrored(_pad_face_samples()),
    }

    # The jaws slide on the palm's guides and the pads are fixed to the fingers.
    self_collision_exempt = frozenset(
        {frozenset({"palm", f"{side}_finger"}) for side in JAWS}
        | {frozenset({f"{side}_finger", f"{side}_pad"}) for side in JAWS}
    )

    def urdf(self) -> str:
        return urdf()

    def drives(self, closure_name: str) -> tuple[FingerDrive, ...]:
        return tuple(
            FingerDrive(side, joint_name(side), -1.0, JAW_SPEED_M_S, JAW_FORCE_N, 0.0)
            for side in JAWS
        )

    def open(self, grasper: Grasper, params: Mapping[str, float]) -> dict[str, float]:
        """Both jaws at their full opening (80 mm between the pads)."""
        joints = {joint_name(side): OPEN_M for side in JAWS}
        for name, value in joints.items():
            grasper.set_joint(name, value)
        return joints

    def close(self, grasper: Grasper, closure_name: str) -> Closing:
        joints: dict[str, float] = {}
        stops: dict[str, str] = {}
        for side in JAWS:
            joints[joint_name(side)], stops[side] = _close_jaw(grasper, side)
        return Closing(joints, stops)

    def gap_configurations(self, params: Mapping[str, float]) -> Sequence[dict[str, float]]:
        return [{joint_name(side): q for side in JAWS} for q in GAP_OPENINGS_M]

    def link_bounds(self, grasper: Grasper) -> list[tuple[float, int]]:
        joints = grasper.joints
        return [
            (grasper.points_gap(link_corners(link, joints)), grasper.link_index[link])
            for link in LINK_GEOMETRY
        ]


def _close_jaw(grasper: Grasper, side: str) -> tuple[float, str]:
    """Close one jaw from ``OPEN_M`` until its finger or pad touches the object, or to 0.

    ``t`` = travel so far (m); every point of the jaw moves at 1 m per metre of travel, so
    ``(d - TARGET_GAP_M) / 1`` is a safe step (conservative advancement).
    """
    joint = joint_name(side)
    tracks = []
    for link in (f"{side}_pad", f"{side}_finger"):
        probe = Probe(
            grasper.client,
            grasper.body,
            grasper.link_index[link],
            grasper.obstacle,
            bound=_box_bound(grasper, link),
            hull=grasper.hull,
            radii=grasper.link_radii,
        )
        tracks.append(Track(probe, 1.0))
    binding: dict[float, Track] = {}

    def at(t: float) -> tuple[float, float, bool]:
        grasper.set_joint(joint, OPEN_M - t)
        return conservative_step(tracks, t, closure.TARGET_GAP_M, binding)

    t, touched = closure.first_contact(at, 0.0, OPEN_M)
    q = max(OPEN_M - t, 0.0)
    grasper.set_joint(joint, q)
    stopped_by = "object" if touched and binding.get(t) is not None else "limit"
    return q, stopped_by


def _box_bound(grasper: Grasper, link: str) -> Callable[[], float]:
    """A link's box against the object's bounding box: a free lower bound of its distance."""

    def bound() -> float:
        return grasper.points_gap(link_corners(link, grasper.joints))

    return bound


MODEL = ParallelJawHand()
