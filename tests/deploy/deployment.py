"""Real graspbo services started by the deployment tests, their journals, and their clean-up."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import time
from collections.abc import Callable
from pathlib import Path

import pytest
from graspbo_optimizer import journal
from launching import assert_each_trial_completed_once as each_trial_completed_once
from launching import pid_alive
from support import GRASPBO

REPO = Path(__file__).resolve().parents[2]
DEPLOY = REPO / "deploy"


class Services:
    """Background processes of one test; ``end_all`` kills each by its PID and reaps it."""

    def __init__(self, cwd: Path, env: dict[str, str] | None = None) -> None:
        self.cwd = cwd
        self.env = {**os.environ, **(env or {})}
        self.procs: list[tuple[str, subprocess.Popen[bytes], Path]] = []

    def start(self, name: str, *argv: str, prefix: tuple[str, ...] = ()) -> subprocess.Popen[bytes]:
        """``graspbo ARGV`` (after ``prefix``, e.g. ``ip netns exec NS``), logging to NAME.log."""
        log = self.cwd / f"{name}.log"
        with log.open("ab") as out:
            proc = subprocess.Popen(
                [*prefix, GRASPBO, *argv],
                cwd=self.cwd,
                env=self.env,
                stdout=out,
                stderr=subprocess.STDOUT,
                stdin=subprocess.DEVNULL,
                start_new_session=True,
            )
        self.procs.append((name, proc, log))
        return proc

    def log(self, name: str) -> str:
        path = self.cwd / f"{name}.log"
        return path.read_text(errors="replace") if path.exists() else ""

    def logs(self) -> str:
        return "\n".join(f"--- {n}:\n{self.log(n)}" for n, _, _ in self.procs)

    def wait_for_log(self, name: str, text: str, timeout: float = 30) -> None:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if text in self.log(name):
                return
            time.sleep(0.05)
        pytest.fail(f"{name} never logged {text!r}:\n{self.logs()}")

    def end_all(self) -> None:
        for _, proc, _ in self.procs:
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.kill(proc.pid, signal.SIGCONT)
                os.kill(proc.pid, signal.SIGKILL)
        for _, proc, _ in self.procs:
            with contextlib.suppress(subprocess.TimeoutExpired):
                proc.wait(timeout=10)
        alive = [p.pid for _, p, _ in self.procs if pid_alive(p.pid)]
        assert not alive, f"processes left running: {alive}"


def read_journal(path: Path) -> list[dict]:
    """The journal's records so far (its last line may be half written while a run goes)."""
    return journal.read_journal(path) if path.exists() else []


def wait_for_journal(
    path: Path,
    predicate: Callable[[list[dict]], bool],
    what: str,
    timeout: float = 60,
    services: Services | None = None,
) -> list[dict]:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        records = read_journal(path)
        if predicate(records):
            return records
        time.sleep(0.02)
    pytest.fail(f"timed out waiting for {what}" + (f":\n{services.logs()}" if services else ""))


def assert_each_trial_completed_once(records: list[dict], n: int) -> None:
    """None lost, none duplicated, none unexpected, and none failed."""
    each_trial_completed_once(records, n)
    assert not [r for r in records if r.get("event") == "failed"]
