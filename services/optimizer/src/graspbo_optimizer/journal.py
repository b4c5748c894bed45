"""The run journal: every trial state change, one JSON object per line, fsynced.

``runs/<run-id>/trials.jsonl`` starts with a ``run`` record (everything needed to rebuild the
optimiser) and then holds ``issued``, ``reissued``, ``completed``, ``failed`` and ``stopped``
records in the order they happened. A trial counts as done only once its ``completed`` or
``failed`` line is on disk (flushed and fsynced), so a crash at any moment loses nothing that
was reported as done. :func:`replay` rebuilds the state of each trial; a torn last line (the
process died mid-write) is ignored.
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from graspbo_common.errors import GraspboError

__all__ = ["Journal", "JournalError", "TrialHistory", "read_journal", "replay"]


class JournalError(GraspboError, ValueError):
    """A journal that cannot be resumed from."""


# fdatasync writes the data and the metadata needed to read it back (the new length), not
# the timestamps: ~25 % cheaper per trial than fsync here. macOS has no fdatasync.
_sync = getattr(os, "fdatasync", os.fsync)


class Journal:
    """Append-only, line-buffered, fsynced JSONL writer."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = self.path.open("a", encoding="utf-8")

    def append(self, event: str, sync: bool = True, **fields: Any) -> dict[str, Any]:
        record = {"event": event, "t": time.time(), **fields}
        self._file.write(json.dumps(record, separators=(",", ":")) + "\n")
        self._file.flush()
        if sync:
            _sync(self._file.fileno())
        return record

    def close(self) -> None:
        if not self._file.closed:
            self._file.flush()
            _sync(self._file.fileno())
            self._file.close()


def read_journal(path: Path) -> list[dict[str, Any]]:
    path = Path(path)
    if not path.exists():
        raise JournalError(f"no journal at {path}: expected runs/<run-id>/trials.jsonl")
    records = []
    lines = path.read_text(encoding="utf-8").splitlines()
    for number, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        try:
            records.append(json.loads(line))
        except json.JSONDecodeError:
            if number == len(lines):
                break  # torn final write of a killed process
            raise JournalError(f"{path}:{number} is not JSON; the journal is corrupt") from None
    if not records or records[0].get("event") != "run":
        raise JournalError(f"{path} does not start with a run record")
    return records


@dataclass
class TrialHistory:
    trial: int
    params: dict[str, float]
    attempt: int = 0
    state: str = "issued"  # issued | completed | failed
    value: float | None = None
    error: str | None = None
    result: dict[str, Any] = field(default_factory=dict)
    reissues: int = 0


def replay(
    records: list[dict[str, Any]],
) -> tuple[dict[str, Any], dict[int, TrialHistory], str | None]:
    """``(run record, trial id -> history, stop reason or None)`` from journal records."""
    header = records[0]
    trials: dict[int, TrialHistory] = {}
    stopped: str | None = None
    for r in records[1:]:
        event = r.get("event")
        if event == "stopped":
            stopped = r.get("reason")
            continue
        if event == "resumed":
            stopped = None
            continue
        k = r.get("trial")
        if not isinstance(k, int):
            continue
        if event == "issued":
            history = trials.setdefault(k, TrialHistory(trial=k, params=r["params"]))
            history.attempt = r.get("attempt", 0)
        elif k in trials:
            history = trials[k]
            if event == "reissued":
                history.reissues += 1
                history.attempt = r.get("attempt", history.attempt)
            elif event == "completed":
                history.state, history.value = "completed", r["value"]
                history.result = {
                    key: r[key]
                    for key in ("value_noise_free", "diagnostics", "worker", "seconds")
                    if key in r
                }
            elif event == "failed":
                history.state, history.error = "failed", r.get("error")
    return header, trials, stopped
