"""What an objective is: a named function of named parameters to maximise, with its space.

The grasp simulator is one; a real robot, a synthetic benchmark or any user function
``package.module:function`` are others (:mod:`graspbo_common.objective` resolves them).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

from graspbo_common.errors import GraspboError
from graspbo_common.space import ParameterSpace

__all__ = ["Objective", "ObjectiveError", "ObjectiveFunction"]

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
        return float(self.function(self.space.validate(params)))
