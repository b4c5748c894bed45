"""What an objective is: a named function of named parameters to maximise, with its space.

The grasp simulator is one; a real robot, a synthetic benchmark or any user function
``package.module:function`` are others (:mod:`graspbo_common.objective` resolves them).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, NamedTuple

from graspbo_common.errors import GraspboError
from graspbo_common.space import ParameterSpace

__all__ = [
    "Objective",
    "ObjectiveError",
    "ObjectiveFunction",
    "Outcome",
    "objective_outcome",
    "objective_value",
]

# It returns a number, or {"value": number, "feasible": bool} (objective_outcome).
ObjectiveFunction = Callable[[Mapping[str, float]], Any]


class ObjectiveError(GraspboError, ValueError):
    """An objective cannot be found, imported or used."""


@dataclass(frozen=True)
class Objective:
    """A named function to maximise over ``space``; ``optimum`` is its known maximum, if any."""

    name: str
    function: ObjectiveFunction = field(repr=False)
    space: ParameterSpace
    optimum: float | None = None
    argmax: tuple[Mapping[str, float], ...] = ()

    def __call__(self, params: Mapping[str, float]) -> float:
        """The value alone (feasible or not: :meth:`outcome` says which)."""
        return self.outcome(params).value

    def outcome(self, params: Mapping[str, float]) -> Outcome:
        return objective_outcome(self.function(self.space.validate(params)))


class Outcome(NamedTuple):
    """A trial's value, and whether the point met the user's constraints: an infeasible
    trial still tells the GP its value, but it never becomes the best grasp, and it teaches
    the failure model where the constraint bites."""

    value: float
    feasible: bool = True


OUTCOME_KEYS = frozenset({"value", "feasible"})


def objective_outcome(raw: Any) -> Outcome:
    """What an objective returned: a number, or a mapping ``{"value": number, "feasible":
    bool}`` (``feasible`` defaults to true), as an :class:`Outcome`; anything else is an
    :class:`ObjectiveError` saying what it was."""
    if not isinstance(raw, Mapping):
        return Outcome(objective_value(raw))
    unknown = sorted(str(k) for k in raw if k not in OUTCOME_KEYS)
    if unknown or "value" not in raw:
        raise ObjectiveError(
            f"objective returned a mapping with keys {sorted(map(str, raw))}: expected "
            "'value' (a number) and optionally 'feasible' (true or false)"
        )
    feasible = raw.get("feasible", True)
    if not (
        isinstance(feasible, bool) or getattr(getattr(feasible, "dtype", None), "kind", "") == "b"
    ):
        raise ObjectiveError(
            f"objective returned feasible={_shown(feasible)}: expected true or false"
        )
    return Outcome(objective_value(raw["value"]), bool(feasible))


def objective_value(raw: Any) -> float:
    """What an objective returned, as the finite float it means, or an
    :class:`ObjectiveError` saying what it returned instead.

    ``float()`` alone would take ``"1.5"`` and ``True`` for numbers, and raise OverflowError
    deep in the optimiser on an integer of 400 digits. NumPy scalars (and one-element
    arrays) convert; NumPy's booleans do not, as Python's do not.
    """
    if (
        isinstance(raw, str | bytes | bool)
        or getattr(getattr(raw, "dtype", None), "kind", "") == "b"
    ):
        raise ObjectiveError(
            f"objective returned {type(raw).__name__} {_shown(raw)}: expected a number"
        )
    try:
        value = float(raw)
    except OverflowError:
        bits = raw.bit_length() if isinstance(raw, int) else "too many"
        raise ObjectiveError(
            f"objective returned an integer of {bits} bits: too large for a float"
        ) from None
    except (TypeError, ValueError):
        raise ObjectiveError(
            f"objective returned {type(raw).__name__} {_shown(raw)}: expected a number"
        ) from None
    if not math.isfinite(value):
        raise ObjectiveError(f"objective returned {value}: expected a finite number")
    return value


def _shown(raw: Any) -> str:
    """At most 60 characters of ``repr(raw)`` (an error line stays one short line)."""
    try:
        text = repr(raw)
    except Exception:
        return "(unprintable)"
    return text if len(text) <= 60 else text[:57] + "..."
