"""What an objective is: a named function of named parameters to maximise, with its space.

The grasp simulator is one; a real robot, a synthetic benchmark or any user function
``package.module:function`` are others (:mod:`graspbo_common.objective` resolves them).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from graspbo_common.errors import GraspboError
from graspbo_common.space import ParameterSpace

__all__ = ["Objective", "ObjectiveError", "ObjectiveFunction", "objective_value"]

ObjectiveFunction = Callable[[Mapping[str, float]], float]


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
        return objective_value(self.function(self.space.validate(params)))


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
