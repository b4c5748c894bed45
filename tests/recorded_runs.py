"""Real ``graspbo run`` runs made by the recording tests: the run folder, its summary and its
journal, read back."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from graspbo_common.space import ParameterSpace
from support import run_graspbo

QUIET = ("--quiet", "--json")


@dataclass
class Run:
    run_dir: Path
    summary: dict[str, Any]
    journal: list[dict[str, Any]]

    @property
    def recording(self) -> Path:
        return self.run_dir / "recording.rrd"

    @property
    def completed(self) -> dict[int, dict[str, Any]]:
        return {r["trial"]: r for r in self.journal if r.get("event") == "completed"}

    @property
    def space(self) -> ParameterSpace:
        return ParameterSpace.from_dict(self.journal[0]["settings"]["space"])

    def params(self, trial: int) -> dict[str, float]:
        (issued, *_) = [
            r for r in self.journal if r.get("event") == "issued" and r["trial"] == trial
        ]
        return issued["params"]

    def value(self, trial: int) -> float:
        (done,) = [r for r in self.journal if r.get("event") == "completed" and r["trial"] == trial]
        return float(done["value"])


def start(out: Path, run_id: str, *args: str) -> Run:
    """``graspbo run ARGS`` to completion in ``out/run_id`` (failing the test if it fails)."""
    done = run_graspbo("run", *args, "--out", str(out), "--run-id", run_id, *QUIET, timeout=120)
    assert done.returncode == 0, done.stderr
    run_dir = out / run_id
    journal = [json.loads(line) for line in (run_dir / "trials.jsonl").read_text().splitlines()]
    return Run(run_dir, json.loads(done.stdout), journal)
