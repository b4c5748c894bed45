"""graspbo: robot grasps found by Bayesian optimisation over a distributed trial service.

The library in one import place (docs/api.md)::

    from graspbo import Optimizer, Parameter, ParameterSpace

    space = ParameterSpace.of([Parameter("x", 0.0, 1.0)])
    opt = Optimizer(space, seed=0)
    for _ in range(20):
        trial = opt.ask()
        opt.tell(trial.trial, -((trial.params["x"] - 0.3) ** 2))

Names are loaded on first use, so that ``import graspbo`` (and the ``graspbo`` command) does
not pay for SciPy until the optimiser is used.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from graspbo_common import (
        GraspboError,
        Objective,
        ObjectiveError,
        Parameter,
        ParameterError,
        ParameterSpace,
        load_objective,
    )
    from graspbo_common.objective_types import Outcome
    from graspbo_optimizer.loop import RunResult, run_sequential
    from graspbo_optimizer.optimizer import (
        BOConfig,
        Optimizer,
        OptimizerError,
        Trial,
        TrialRecord,
    )
    from graspbo_optimizer.study import StudyError, load_study

_WHERE = {
    "GraspboError": "graspbo_common",
    "Objective": "graspbo_common",
    "ObjectiveError": "graspbo_common",
    "Parameter": "graspbo_common",
    "ParameterError": "graspbo_common",
    "ParameterSpace": "graspbo_common",
    "load_objective": "graspbo_common",
    "Outcome": "graspbo_common.objective_types",
    "RunResult": "graspbo_optimizer.loop",
    "run_sequential": "graspbo_optimizer.loop",
    "BOConfig": "graspbo_optimizer.optimizer",
    "Optimizer": "graspbo_optimizer.optimizer",
    "OptimizerError": "graspbo_optimizer.optimizer",
    "Trial": "graspbo_optimizer.optimizer",
    "TrialRecord": "graspbo_optimizer.optimizer",
    "StudyError": "graspbo_optimizer.study",
    "load_study": "graspbo_optimizer.study",
}

__all__ = [
    "BOConfig",
    "GraspboError",
    "Objective",
    "ObjectiveError",
    "Optimizer",
    "OptimizerError",
    "Outcome",
    "Parameter",
    "ParameterError",
    "ParameterSpace",
    "RunResult",
    "StudyError",
    "Trial",
    "TrialRecord",
    "load_objective",
    "load_study",
    "run_sequential",
]


def __getattr__(name: str) -> Any:
    module = _WHERE.get(name)
    if module is None:
        raise AttributeError(f"module 'graspbo' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *_WHERE])
