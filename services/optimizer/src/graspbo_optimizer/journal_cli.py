"""``graspbo journal check | repair [--salvage] RUN_DIR``: the state of a run's journal,
cutting a torn last record off it without resuming the run, and salvaging the sound records
before a corrupt line into a new run folder."""

from __future__ import annotations

import argparse
import os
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
    p.add_argument(
        "--salvage",
        action="store_true",
        help="repair: a journal corrupt before its last line is copied, up to its first bad "
        "line, into a new run folder (--into) to resume; RUN_DIR is left as it is",
    )
    p.add_argument(
        "--into",
        type=Path,
        default=None,
        metavar="NEW_DIR",
        help="--salvage: the new run folder (default RUN_DIR-salvaged; must not exist)",
    )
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
    if args.into is not None and not args.salvage:
        raise GraspboError("--into names the folder of --salvage: add --salvage or drop it")
    if args.salvage:
        return _salvage(run_dir, args.into or run_dir.with_name(run_dir.name + "-salvaged"))
    lock = RunLock(run_dir)
    try:
        scan = scan_journal(path)
        message = cut_torn_tail(scan)
    finally:
        lock.release()
    print(message or f"{path}: nothing to repair ({_state(scan.records)})")
    return 0


def _salvage(run_dir: Path, into: Path) -> int:
    """The sound records before a corrupt line, with the run's mesh, in a new run folder."""
    import shutil

    from graspbo_optimizer.object_asset import OBJECT_ASSET

    scan = scan_journal(run_dir / JOURNAL_NAME, salvage=True)
    if not scan.corrupt:
        raise GraspboError(
            f"{run_dir / JOURNAL_NAME} is not corrupt before its last line: nothing to salvage "
            f"(`graspbo journal repair {run_dir}` cuts a torn last record)"
        )
    if not scan.records:
        raise GraspboError(f"{scan.corrupt}: no sound record before it, nothing to salvage")
    if into.exists():
        raise GraspboError(f"--into {into} exists: name a new folder for the salvaged run")
    data = (run_dir / JOURNAL_NAME).read_bytes()[: scan.good_bytes]
    into.mkdir(parents=True)
    try:
        with (into / JOURNAL_NAME).open("xb") as out:
            out.write(data + (b"\n" if scan.needs_newline else b""))
            out.flush()
            os.fsync(out.fileno())
        if (run_dir / OBJECT_ASSET).is_file():
            shutil.copy2(run_dir / OBJECT_ASSET, into / OBJECT_ASSET)
    except OSError as exc:
        shutil.rmtree(into, ignore_errors=True)
        raise GraspboError(f"cannot write the salvaged run {into}: {exc.strerror or exc}") from None
    print(f"{scan.corrupt}")
    print(
        f"salvaged {len(scan.records)} records before it into {into / JOURNAL_NAME} "
        f"({_state(scan.records)}); `graspbo run --resume {into}` continues from there"
    )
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
