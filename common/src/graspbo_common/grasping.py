"""How a grasp trial closes the hand: the choices both the optimiser and the worker name.

- ``closure``: ``rigid`` (default) is OpenRAVE's BarrettHand, whose distal joint is rigidly
  ``JF / 3 + 0.8727`` rad and whose finger stops at the first collision of any link it moves;
  ``breakaway`` is the real BH8-280's TorqueSwitch: once the proximal link is stopped, the
  distal keeps closing alone.
- ``procedure``: ``place`` (default; the paper's set-up, the hand on an arm) puts the palm at
  the commanded pose and backs a start pose that collides with the object off along the
  approach axis until it is free; ``approach`` (OpenRAVE's grasper for a free-flying hand)
  moves the open hand along the approach axis from outside until a link touches, then backs
  off by ``distance_m`` (the standoff). Both then close the fingers one after the other.
"""

from __future__ import annotations

from graspbo_common.errors import GraspboError

__all__ = [
    "CLOSURES",
    "DEFAULT_CLOSURE",
    "DEFAULT_PROCEDURE",
    "PROCEDURES",
    "GraspModeError",
    "check_closure",
    "check_procedure",
]

CLOSURES = ("rigid", "breakaway")
PROCEDURES = ("place", "approach")
DEFAULT_CLOSURE = "rigid"
DEFAULT_PROCEDURE = "place"


class GraspModeError(GraspboError, ValueError):
    """A closure or procedure name that is not one of the choices."""


def check_closure(name: str) -> str:
    if name not in CLOSURES:
        raise GraspModeError(f"unknown closure {name!r}: expected one of {', '.join(CLOSURES)}")
    return name


def check_procedure(name: str) -> str:
    if name not in PROCEDURES:
        raise GraspModeError(f"unknown procedure {name!r}: expected one of {', '.join(PROCEDURES)}")
    return name
