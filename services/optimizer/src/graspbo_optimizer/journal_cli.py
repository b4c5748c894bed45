"""``graspbo journal check | repair RUN_DIR``: the state of a run's journal, and cutting a
torn last record off it without resuming the run."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from graspbo_common.errors import GraspboError

from graspbo_optimizer.journal import cut_torn_tail, replay, scan_journal
from graspbo_optimizer.run_lock import RunLock

JOURNAL_NAME = "trials.jsonl"


def register(sub: Any) -> None:
    p = sub.add_parser(
        "journal",
        help="check a run's journal, or cut a torn last record off it",
        description="check: report the journal's state (exit 0 sound, 1 torn last record, 2 "
        "corrupt). repair: cut a torn last record into trials.jsonl.torn (what a resume does "
        "first); a journal corrupt before its last line is left as it is.",
    )
    p.add_argument("action", choices=["check", "repair"])
    p.add_argument("run_dir", type=Path, metavar="RUN_DIR", help="runs/<run-id>")
    p.set_defaults(handler=_journal)


def _journal(args: argparse.Namespace) -> int:
    run_dir: Path = args.run_dir
    if not run_dir.is_dir():
        raise GraspboError(f"no run directory {run_dir}: expected runs/<run-id>")
    path = run_dir / JOURNAL_NAME
    if args.action == "check":
        scan = scan_journal(path)
        print(f"{path}: {_state(scan.records)}")
        if scan.tail:
            print(
                f"{path}:{scan.tail_line} is a torn last record ({len(scan.tail)} bytes): "
                f"`graspbo journal repair {run_dir}` or a resume cuts it off"
            )
            return 1
        return 0
    lock = RunLock(run_dir)
    try:
        scan = scan_journal(path)
        message = cut_torn_tail(scan)
    finally:
        lock.release()
    print(message or f"{path}: nothing to repair ({_state(scan.records)})")
    return 0


def _state(records: list[dict[str, Any]]) -> str:
    _, trials, stopped = replay(records)
    states = [h.state for h in trials.values()]
    counts = ", ".join(
        f"{states.count(s)} {name}"
        for s, name in (("completed", "completed"), ("failed", "failed"), ("issued", "in flight"))
    )
    end = f"stopped by {stopped}" if stopped else "not stopped (resumable)"
    return f"{len(records)} records, trials {counts}; {end}"
