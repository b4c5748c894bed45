"""How a grasp trial closes the hand: the choices both the optimiser and the worker name.

- ``closure``: ``rigid`` (default) is OpenRAVE's BarrettHand, whose distal joint is rigidly
  ``JF / 3 + 0.8727`` rad and whose finger stops at the first collision of any link it moves;
  ``breakaway`` is the real BH8-280's TorqueSwitch: once the proximal link is stopped, the
  distal keeps closing alone. A hand has the closures its spec lists
  (:attr:`graspbo_common.hands.HandSpec.closures`): the parallel-jaw gripper has one, its
  jaws' closing, under the default's name ``rigid``.
- ``procedure``: ``place`` (default; the paper's set-up, the hand on an arm) puts the palm at
  the commanded pose and backs a start pose that collides with the object off along the
  approach axis until it is free; ``approach`` (OpenRAVE's grasper for a free-flying hand)
  moves the open hand along the approach axis from outside until a link touches, then backs
  off by ``distance_m`` (the standoff). Both then close the fingers one after the other.
- ``touch_m``: how near a hand link must be to the object to count as a contact, the same for
  every link. The paper does not say; 0.3 mm is the default (the worker README says why) and
  any value in ``[MIN_TOUCH_M, MAX_TOUCH_M]`` can be chosen.
"""

from __future__ import annotations

from typing import Any

from graspbo_common.errors import GraspboError

__all__ = [
    "CLOSURES",
    "DEFAULT_CLOSURE",
    "DEFAULT_PROCEDURE",
    "DEFAULT_TOUCH_M",
    "MAX_TOUCH_M",
    "MIN_TOUCH_M",
    "PROCEDURES",
    "GraspModeError",
    "add_grasping_arguments",
    "check_closure",
    "check_procedure",
    "check_touch",
]

CLOSURES = ("rigid", "breakaway")
PROCEDURES = ("place", "approach")
DEFAULT_CLOSURE = "rigid"
DEFAULT_PROCEDURE = "place"
DEFAULT_TOUCH_M = 3e-4
# A closing finger stops 0.1 mm (+-0.02) from the object: a smaller tolerance would drop the
# finger's own contact. Past 5 mm a link visibly apart from the object would count.
MIN_TOUCH_M = 1.5e-4
MAX_TOUCH_M = 5e-3


class GraspModeError(GraspboError, ValueError):
    """A closure or procedure name that is not one of the choices."""


def check_closure(name: str, hand: str | None = None) -> str:
    """``name`` if it is a closure (of ``hand``, when given), else a one-line error."""
    if name not in CLOSURES:
        raise GraspModeError(f"unknown closure {name!r}: expected one of {', '.join(CLOSURES)}")
    if hand is not None:
        from graspbo_common.hands import get_hand

        spec = get_hand(hand)
        if name not in spec.closures:
            raise GraspModeError(
                f"closure {name!r} does not apply to the {hand} hand: expected "
                f"{' or '.join(spec.closures)}"
            )
    return name


def check_procedure(name: str) -> str:
    if name not in PROCEDURES:
        raise GraspModeError(f"unknown procedure {name!r}: expected one of {', '.join(PROCEDURES)}")
    return name


def check_touch(value: float) -> float:
    if not MIN_TOUCH_M <= value <= MAX_TOUCH_M:  # also rejects NaN
        raise GraspModeError(
            f"touch tolerance {value!r} m: expected {MIN_TOUCH_M:g} to {MAX_TOUCH_M:g} m "
            "(a closing finger stops 0.1 mm from the object)"
        )
    return float(value)


def add_grasping_arguments(group: Any) -> None:
    """``--hand``, ``--closure``, ``--procedure`` and ``--touch-tolerance-m`` on an argparse
    parser or group (every command that grasps: run, optimizer, evaluate, scan)."""
    from graspbo_common.hands import DEFAULT_HAND, HANDS

    group.add_argument(
        "--hand",
        default=DEFAULT_HAND,
        help=f"{' | '.join(HANDS)} (default {DEFAULT_HAND}: OpenRAVE's BarrettHand, the paper's)",
    )
    group.add_argument(
        "--closure",
        default=DEFAULT_CLOSURE,
        help=f"{' | '.join(CLOSURES)} (default {DEFAULT_CLOSURE}: OpenRAVE's rigid coupling)",
    )
    group.add_argument(
        "--procedure",
        default=DEFAULT_PROCEDURE,
        help=f"{' | '.join(PROCEDURES)} (default {DEFAULT_PROCEDURE}: the palm where commanded)",
    )
    group.add_argument(
        "--touch-tolerance-m",
        type=float,
        default=DEFAULT_TOUCH_M,
        metavar="M",
        help=f"a hand link this near the object is a contact (default {DEFAULT_TOUCH_M:g})",
    )
