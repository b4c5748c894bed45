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
- ``physics``: ``dynamic`` closes the hand on a free object that the fingers push and pull
  into the palm, in PyBullet's dynamics, until it comes to rest; ``kinematic`` (for now the
  default: the dynamic closing does not yet come to rest reliably on every object and pose,
  docs/physics.md) is OpenRAVE's grasper (the paper's), the object welded in place while
  each finger closes to its first touch.
- ``score``: what a trial reports to the optimiser: ``quality`` (the wrench-space quality,
  the paper's), ``held`` (1 when the lift-and-shake test held the object, else 0) or
  ``quality_if_held`` (the quality when held, else a value below every held grasp). The
  last two need the lift-and-shake test (``lift_test``), which ``dynamic`` physics has.
- ``object_mass_kg``: the free object's mass (default: the solid mesh at 1000 kg/m³).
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
    "DEFAULT_PHYSICS",
    "DEFAULT_PROCEDURE",
    "DEFAULT_SCORE",
    "DEFAULT_TOUCH_M",
    "LEGACY_PHYSICS",
    "MAX_TOUCH_M",
    "MIN_TOUCH_M",
    "PHYSICS",
    "PROCEDURES",
    "SCORES",
    "GraspModeError",
    "add_grasping_arguments",
    "check_closure",
    "check_dynamic_options",
    "check_lift",
    "check_mass",
    "check_physics",
    "check_procedure",
    "check_score",
    "check_touch",
]

CLOSURES = ("rigid", "breakaway")
PHYSICS = ("dynamic", "kinematic")
DEFAULT_PHYSICS = "dynamic"
# A message or journal that names no physics predates the dynamic closing: it meant this.
LEGACY_PHYSICS = "kinematic"
SCORES = ("quality", "held", "quality_if_held")
DEFAULT_SCORE = "quality"
MAX_OBJECT_MASS_KG = 100.0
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


def check_physics(name: str) -> str:
    if name not in PHYSICS:
        raise GraspModeError(f"unknown physics {name!r}: expected one of {', '.join(PHYSICS)}")
    return name


def check_score(name: str, physics: str | None = None, lift_test: bool = True) -> str:
    """``name`` if it is a score that the settings can give, else a one-line error."""
    if name not in SCORES:
        raise GraspModeError(f"unknown score {name!r}: expected one of {', '.join(SCORES)}")
    if name != "quality" and physics == "kinematic":
        raise GraspModeError(
            f"score {name!r} needs the lift-and-shake test, which only physics 'dynamic' has"
        )
    if name != "quality" and not lift_test:
        raise GraspModeError(f"score {name!r} needs the lift-and-shake test: add --lift-test")
    return name


def check_lift(lift_test: bool, physics: str) -> bool:
    if lift_test and physics == "kinematic":
        raise GraspModeError("the lift-and-shake test needs physics 'dynamic' (a free object)")
    return lift_test


def check_mass(value: float | None) -> float | None:
    """A free object's mass in kg (None: from its mesh), finite and positive."""
    if value is None:
        return None
    if not 0.0 < value <= MAX_OBJECT_MASS_KG:  # also rejects NaN
        raise GraspModeError(
            f"object mass {value!r} kg: expected a number above 0 and at most "
            f"{MAX_OBJECT_MASS_KG:g} kg"
        )
    return float(value)


def check_dynamic_options(args: Any, lift: bool = True) -> None:
    """``--physics``, ``--lift-test``, ``--score`` and ``--object-mass-kg`` of a command that
    took :func:`add_grasping_arguments` (``lift``: whether the command can lift at all)."""
    check_physics(args.physics)
    if args.lift_test and not lift:
        raise GraspModeError("--lift-test does not apply to this command")
    check_lift(args.lift_test, args.physics)
    check_score(args.score, args.physics, args.lift_test)
    check_mass(args.object_mass_kg)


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
    from graspbo_common.cli_types import FloatRange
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
        "--physics",
        default=DEFAULT_PHYSICS,
        help=f"{' | '.join(PHYSICS)} (default {DEFAULT_PHYSICS}: the hand closes on a free "
        "object; kinematic: OpenRAVE's grasper, the object welded, the paper's set-up and the "
        "control)",
    )
    group.add_argument(
        "--lift-test",
        action="store_true",
        help="after closing, lift and shake the object (dynamic physics): held, slip_m",
    )
    group.add_argument(
        "--score",
        default=DEFAULT_SCORE,
        help=f"{' | '.join(SCORES)}: what a trial reports (default {DEFAULT_SCORE}; the others "
        "need --lift-test)",
    )
    group.add_argument(
        "--object-mass-kg",
        type=FloatRange(0.0, MAX_OBJECT_MASS_KG, low_open=True, unit="kg"),
        default=None,
        metavar="KG",
        help=f"the free object's mass, (0, {MAX_OBJECT_MASS_KG:g}] kg (default: its solid "
        "mesh at 1000 kg/m³)",
    )
    group.add_argument(
        "--touch-tolerance-m",
        type=FloatRange(MIN_TOUCH_M, MAX_TOUCH_M, unit="m"),
        default=DEFAULT_TOUCH_M,
        metavar="M",
        help=f"a hand link this near the object is a contact (default {DEFAULT_TOUCH_M:g}; "
        f"{MIN_TOUCH_M:g} to {MAX_TOUCH_M:g} m)",
    )
