"""The pieces of the experiments' JSON that several of the report's sections read."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, NotRequired, TypedDict

__all__ = ["Count", "Grasp", "Verdict", "load"]


def load(out: Path, relative: str) -> dict[str, Any] | None:
    """An experiment's JSON file under ``out``, or None where it has not run."""
    path = out / relative
    return json.loads(path.read_text()) if path.exists() else None


class Verdict(TypedDict):
    """A two-sided Mann-Whitney test of one method against another, p < 0.05."""

    result: str  # "better", "worse" or "no clear difference"
    p: float
    final: NotRequired[Verdict]  # the same test on the incumbent at the last trial


class Count(TypedDict):
    """Trials to a target over runs: quartiles (None where runs that never got there decide
    it) and how many of the runs got there."""

    median: float | None
    q25: float | None
    q75: float | None
    reached: int
    runs: int


class Grasp(TypedDict):
    distance_m: float
    offset_m: float
