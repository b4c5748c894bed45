"""A request is data: the worker's evaluator builds an objective's space from what the request
carries and opens no file for it, whatever its names look like (issue 30, X1/X2)."""

from __future__ import annotations

import builtins
import io
import os
import pathlib
from pathlib import Path
from typing import Any, NoReturn

import pytest
from graspbo_common.protocol import ObjectiveSpec, ParameterSpec, TrialRequest
from graspbo_common.space import ParameterError, ParameterSpace
from graspbo_worker.evaluator import RequestError, TrialEvaluator


def _request(objective: ObjectiveSpec, params: dict[str, float]) -> TrialRequest:
    return TrialRequest(run_id="r", trial=0, attempt=0, objective=objective, params=params)


def guard_file_reads(monkeypatch: pytest.MonkeyPatch) -> list[str]:
    """From now on every way the evaluator could read a file fails the test, and is listed."""
    tried: list[str] = []

    def refuse(what: str) -> Any:
        def opened(*args: Any, **_kwargs: Any) -> NoReturn:
            tried.append(f"{what}{args[:1]}")
            raise AssertionError(f"the evaluator tried {what}{args[:1]}")

        return opened

    for owner, name in [
        (builtins, "open"),
        (io, "open"),
        (io, "open_code"),
        (os, "open"),
        (pathlib.Path, "open"),
        (pathlib.Path, "read_text"),
        (pathlib.Path, "read_bytes"),
    ]:
        monkeypatch.setattr(owner, name, refuse(f"{owner.__name__}.{name}"))
    monkeypatch.setattr(ParameterSpace, "from_toml", refuse("ParameterSpace.from_toml"))
    return tried


def test_an_inline_space_whose_names_are_files_here_is_read_as_names(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # Files named like the parameters, in the worker's working directory: if a name were
    # ever taken for a path, these are what would be read.
    for name in ("x1", "x2"):
        (tmp_path / name).write_text("[parameters.x1]\nlow = 5.0\nhigh = 6.0\n")
    monkeypatch.chdir(tmp_path)
    evaluator = TrialEvaluator()
    space = (ParameterSpec("x1", 0.0, 1.0), ParameterSpec("x2", 0.0, 1.0))
    # The guard is set only now: the test's own files are written and the modules imported.
    tried = guard_file_reads(monkeypatch)
    value = evaluator.evaluate(
        _request(ObjectiveSpec("branin", space=space), {"x1": 0.5, "x2": 0.5})
    )
    assert value.value < 0
    with pytest.raises(ParameterError, match=r"'x1'=5.5 is outside its bounds \[0.0, 1.0\]"):
        evaluator.evaluate(_request(ObjectiveSpec("branin", space=space), {"x1": 5.5, "x2": 0.5}))
    # A second run's space for the same objective is its own, not the first one's, cached.
    other = (ParameterSpec("x1", 5.0, 6.0), ParameterSpec("x2", 0.0, 1.0))
    evaluator.evaluate(_request(ObjectiveSpec("branin", space=other), {"x1": 5.5, "x2": 0.5}))
    assert tried == []


def test_an_objective_that_is_not_served_opens_nothing_either(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    evaluator = TrialEvaluator()
    tried = guard_file_reads(monkeypatch)
    spec = ObjectiveSpec("etc.passwd:read", space=(ParameterSpec("etc_passwd", 0.0, 1.0),))
    with pytest.raises(RequestError, match="is not served by this worker"):
        evaluator.evaluate(_request(spec, {"etc_passwd": 0.5}))
    assert tried == []
