"""Real graspbo processes started in the background by tests, and their clean-up."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import textwrap
import threading
import time
from collections import Counter
from pathlib import Path
from typing import Any

import pytest
from graspbo_common import keys
from graspbo_common.protocol import (
    ObjectiveSpec,
    TrialError,
    TrialRequest,
    TrialResult,
    decode_reply,
    encode,
)
from graspbo_optimizer.journal import read_journal
from support import GRASPBO

SLOW_OBJECTIVE = textwrap.dedent(
    """
    import os
    import time

    def quality(params):
        time.sleep(float(os.environ.get("GRASPBO_TEST_SLEEP_S", "0.2")))
        return -((params["a"] - 0.3) ** 2 + (params["b"] - 0.7) ** 2)

    SPACE = {"parameters": [{"name": "a", "low": 0.0, "high": 1.0},
                            {"name": "b", "low": 0.0, "high": 1.0}]}
    """
)


def wait_for_worker(router: Any, worker_id: str) -> None:
    """Until ``worker_id`` announces itself on the router's session (at most 60 s)."""
    alive = threading.Event()
    sub = router.liveliness().declare_subscriber(
        keys.worker_alive(worker_id), lambda _s: alive.set(), history=True
    )
    assert alive.wait(60), f"worker {worker_id} never announced itself"
    sub.undeclare()


def trial_request(objective: ObjectiveSpec, params: dict[str, float], trial: int = 0) -> bytes:
    """A trial request's payload, as the optimiser sends it."""
    return encode(
        TrialRequest(
            run_id="r", trial=trial, attempt=0, objective=objective, params=params, noise_seed=trial
        )
    )


def ask_worker(
    session: Any, worker_id: str, payload: bytes, timeout: float = 20.0
) -> list[tuple[bool, bytes]]:
    """Every reply of a worker to one query: ``(ok, payload)``."""
    replies: list[tuple[bool, bytes]] = []
    for reply in session.get(keys.worker_trial(worker_id), payload=payload, timeout=timeout):
        if reply.ok is not None:
            replies.append((True, reply.ok.payload.to_bytes()))
        else:
            replies.append((False, reply.err.payload.to_bytes()))
    return replies


def one_reply(
    session: Any, worker_id: str, payload: bytes, timeout: float = 20.0
) -> TrialResult | TrialError:
    """The one reply of a worker to one request, decoded (failing the test on anything else)."""
    replies = ask_worker(session, worker_id, payload, timeout)
    assert len(replies) == 1 and replies[0][0], replies
    return decode_reply(replies[0][1])


def pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # A zombie still answers kill(0); it has ended all the same.
    with contextlib.suppress(OSError):
        if Path(f"/proc/{pid}/stat").read_text().split()[2] == "Z":
            return False
    return True


class Launch:
    """A ``graspbo run`` started in the background in a test folder."""

    def __init__(self, cwd: Path, *args: str, sleep_s: float = 0.2) -> None:
        self.cwd = cwd
        self.args = args
        env = {**os.environ, "GRASPBO_TEST_SLEEP_S": str(sleep_s)}
        self.log = (cwd / "launch.log").open("ab")
        self.proc = subprocess.Popen(
            [GRASPBO, "run", *args],
            cwd=cwd,
            env=env,
            stdout=self.log,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            start_new_session=True,
        )
        self.pids: set[int] = {self.proc.pid}

    def run_dir(self, timeout: float = 60) -> Path:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            found = list((self.cwd / "runs").glob("*/processes.json"))
            if found:
                return found[0].parent
            if self.proc.poll() is not None:
                pytest.fail(f"graspbo run exited early: {(self.cwd / 'launch.log').read_text()}")
            time.sleep(0.05)
        pytest.fail("graspbo run wrote no processes.json")

    def processes(self) -> list[dict]:
        data = json.loads((self.run_dir() / "processes.json").read_text())
        self.pids.update(p["pid"] for p in data)
        return data

    def workers(self) -> list[dict]:
        return [p for p in self.processes() if p["role"] == "worker"]

    def journal(self) -> list[dict]:
        """The journal's records so far (its last line may be half written while a run goes)."""
        path = self.run_dir() / "trials.jsonl"
        return read_journal(path) if path.exists() else []

    def wait_for(self, predicate, timeout: float = 60, what: str = "condition") -> list[dict]:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            records = self.journal()
            if predicate(records):
                return records
            if self.proc.poll() is not None and not predicate(self.journal()):
                pytest.fail(f"run ended before {what}: {(self.cwd / 'launch.log').read_text()}")
            time.sleep(0.02)
        pytest.fail(f"timed out waiting for {what}")

    def wait(self, timeout: float = 180) -> int:
        return self.proc.wait(timeout=timeout)

    def end_everything(self) -> None:
        for pid in list(self.pids):
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.kill(pid, signal.SIGCONT)
                os.kill(pid, signal.SIGKILL)
        with contextlib.suppress(Exception):
            self.proc.wait(timeout=10)
        self.log.close()


def completed(records: list[dict]) -> list[dict]:
    return [r for r in records if r.get("event") == "completed"]


def in_flight_on(
    records: list[dict], worker: str, issued_within_s: float | None = None
) -> int | None:
    """The trial the journal shows as issued to ``worker`` and not yet back; with
    ``issued_within_s``, only one issued that recently (so that it is surely still running
    when the test acts on it a moment later)."""
    current = None
    for r in records:
        if r.get("event") in ("issued", "reissued") and r.get("worker") == worker:
            current = (r["trial"], r["attempt"], r["t"])
        elif (
            r.get("event") in ("completed", "failed")
            and current
            and current[:2]
            == (
                r["trial"],
                r["attempt"],
            )
        ):
            current = None
    if current is None:
        return None
    if issued_within_s is not None and time.time() - current[2] > issued_within_s:
        return None
    return current[0]


def assert_each_trial_completed_once(records: list[dict], n: int) -> None:
    """None lost (every trial 0..n-1 completed), none duplicated, none unexpected."""
    done = Counter(r["trial"] for r in completed(records))
    lost = sorted(set(range(n)) - set(done))
    twice = sorted(k for k, c in done.items() if c > 1)
    unexpected = sorted(set(done) - set(range(n)))
    assert not lost, f"{len(lost)} trials never completed: {lost[:20]}"
    assert not twice, f"{len(twice)} trials completed more than once: {twice[:20]}"
    assert not unexpected, f"trials outside 0..{n - 1} completed: {unexpected[:20]}"
