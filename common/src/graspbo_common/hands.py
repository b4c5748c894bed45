"""The hands a trial can close, as far as the optimiser needs to know them (NumPy-free).

A hand's grasp space depends on two of its sizes (see :mod:`graspbo_common.objects`): how far
in front of the palm surface its closing fingers reach (the far end of ``distance_m``) and
its half-width across the closing plane (the margin of ``offset_m`` and ``lateral_m``), and on
which grasp parameters it has at all (a parallel-jaw gripper has no finger spread). The
worker's model of each hand (``graspbo_worker.hands``) has tests that check these numbers
against its kinematics.
"""

from __future__ import annotations

from dataclasses import dataclass

from graspbo_common.errors import GraspboError

__all__ = ["DEFAULT_HAND", "HANDS", "HandSpec", "UnknownHandError", "get_hand"]


class UnknownHandError(GraspboError, ValueError):
    """A hand name that is not one of :data:`HANDS`."""


@dataclass(frozen=True)
class HandSpec:
    name: str
    reach_m: float  # farthest point of a closing finger in front of the palm surface
    half_width_m: float  # half the hand's extent across the closing plane
    parameters: tuple[str, ...]  # the grasp parameters this hand has
    description: str
    closures: tuple[str, ...] = ("rigid",)  # the closures it has (graspbo_common.grasping)


_POSE = ("distance_m", "offset_m", "lateral_m", "azimuth_rad", "elevation_rad", "roll_rad")

HANDS: dict[str, HandSpec] = {
    spec.name: spec
    for spec in (
        # OpenRAVE's BarrettHand: the distal tip at JF = 58° reaches 0.105 m; the palm box is
        # 0.076 m across the closing plane (F1/F2's links reach 0.037).
        HandSpec(
            "barrett",
            reach_m=0.105,
            half_width_m=0.038,
            parameters=(*_POSE, "spread_rad"),
            description="OpenRAVE's BarrettHand (the paper's): three fingers, rigid coupling",
            closures=("rigid", "breakaway"),
        ),
        # The Franka Hand's geometry: the pads' tips reach 0.0469 m in front of the palm
        # surface (the hand body's front face); the body is 0.04 m across the closing plane.
        # One closing: both jaws close together, each stopping at its own contact (its name
        # is the default closure's, rigid).
        HandSpec(
            "parallel",
            reach_m=0.0469,
            half_width_m=0.02,
            parameters=_POSE,
            description="a parallel-jaw gripper with the Franka Hand's geometry: two jaws "
            "of 0-40 mm each, each stopping at its own contact",
        ),
    )
}

DEFAULT_HAND = "barrett"


def get_hand(name: str) -> HandSpec:
    try:
        return HANDS[name]
    except KeyError:
        raise UnknownHandError(
            f"unknown hand {name!r}: expected one of {', '.join(HANDS)}"
        ) from None
