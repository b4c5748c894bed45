"""Objectives: a function of named parameters returning a float to maximise, with its space.

An objective is what a trial evaluates. The grasp simulator is one; a real robot, a synthetic
benchmark or any user function ``package.module:function`` are others. Both the optimiser
(to know the space) and the worker (to call the function) resolve objectives by name.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable, Mapping
from types import ModuleType
from typing import Any

from graspbo_common.objective_types import Objective, ObjectiveError
from graspbo_common.space import ParameterError, ParameterSpace
from graspbo_common.synthetic import SYNTHETIC

__all__ = [
    "Objective",
    "ObjectiveError",
    "import_function",
    "load_objective",
    "objective_space",
    "split_spec",
]


def _working_directory_on_path() -> None:
    if "" not in sys.path and "." not in sys.path:
        sys.path.insert(0, "")


def _import(module_name: str) -> ModuleType:
    """Import a user's objective module, from the installed packages or from where the
    command runs: the working directory joins the import path as it does for ``python
    script.py``, and stays (the function may import its neighbours when it is called)."""
    _working_directory_on_path()
    try:
        return importlib.import_module(module_name)
    except Exception as exc:
        raise ObjectiveError(
            f"objective module {module_name!r} does not import: {type(exc).__name__}: {exc}"
        ) from None


def _space_next_to(module: Any, function: Any, attr: str) -> ParameterSpace | None:
    for candidate in (
        getattr(function, "space", None),
        getattr(module, f"{attr}_space", None),
        getattr(module, "SPACE", None),
    ):
        if candidate is None:
            continue
        if isinstance(candidate, ParameterSpace):
            return candidate
        if isinstance(candidate, Mapping):
            return ParameterSpace.from_dict(candidate)
        raise ObjectiveError(
            f"the space next to {module.__name__}:{attr} is a {type(candidate).__name__}: "
            "expected a graspbo_common.ParameterSpace or a {'parameters': ...} mapping"
        )
    return None


def split_spec(spec: str) -> tuple[str, str]:
    """``package.module:function`` as (module, function), checked for its form only: nothing
    is imported (the optimiser of a robot's run never imports the robot's module)."""
    module_name, _, attr = spec.partition(":")
    if not all(part.isidentifier() for part in module_name.split(".")) or not attr.isidentifier():
        raise ObjectiveError(f"objective {spec!r} is not of the form package.module:function")
    return module_name, attr


def import_function(spec: str) -> Callable[..., Any]:
    """Import ``package.module:function`` (or a class) and return it, or raise one line
    saying why it cannot be: the module does not import, or has no such callable."""
    module_name, attr = split_spec(spec)
    module = _import(module_name)
    function = getattr(module, attr, None)
    if not callable(function):
        raise ObjectiveError(f"{module_name} has no function {attr!r}")
    return function


def objective_space(spec: str, space: ParameterSpace | None = None) -> ParameterSpace:
    """The space of the objective ``spec``: ``space`` when given (a user function's module
    is then not imported: it may need a robot's drivers that only its workers have), else
    the one :func:`load_objective` finds."""
    if space is not None:
        if ":" in spec:
            split_spec(spec)
            return space
        return load_objective(spec, space).space
    return load_objective(spec).space


def load_objective(spec: str, space: ParameterSpace | None = None) -> Objective:
    """Resolve ``spec``: a built-in synthetic name or ``package.module:function``.

    The space of a user function is ``space`` (read from ``--space FILE.toml`` by the
    optimiser, or carried by a trial request), else an attribute ``function.space``,
    ``<function>_space`` or ``SPACE`` in its module. Nothing here reads a file: a worker
    resolves objectives for requests from the network.
    """
    if ":" not in spec:
        if spec in SYNTHETIC:
            objective = SYNTHETIC[spec]
            if space is not None:
                return Objective(spec, objective.function, space)
            return objective
        raise ObjectiveError(
            f"unknown objective {spec!r}: expected one of {', '.join(sorted(SYNTHETIC))} "
            "or package.module:function"
        )
    module_name, attr = split_spec(spec)
    function = import_function(spec)
    module = sys.modules[module_name]
    if space is None:
        try:
            space = _space_next_to(module, function, attr)
        except ParameterError as exc:
            raise ObjectiveError(f"objective {spec}: {exc}") from None
    if space is None:
        raise ObjectiveError(
            f"objective {spec} has no parameter space: pass --space FILE.toml or define "
            f"{attr}.space, {attr}_space or SPACE in {module_name}"
        )
    return Objective(spec, function, space)
