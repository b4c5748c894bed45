"""The run directory's lock on real files and real processes."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from graspbo_optimizer.run_lock import RunLock, RunLockedError


def test_a_second_owner_is_refused_naming_the_holders_pid(tmp_path: Path) -> None:
    first = RunLock(tmp_path)
    with pytest.raises(RunLockedError, match=rf"in use by process {os.getpid()} ") as info:
        RunLock(tmp_path)
    assert "\n" not in str(info.value)
    first.release()
    RunLock(tmp_path).release()  # free again once released


def test_a_lock_left_by_a_killed_process_does_not_block(tmp_path: Path) -> None:
    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import sys, time; from graspbo_optimizer.run_lock import RunLock; "
            f"RunLock({str(tmp_path)!r}); print('held', flush=True); time.sleep(60)",
        ],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert holder.stdout is not None and holder.stdout.readline() == "held\n"
        with pytest.raises(RunLockedError, match=rf"process {holder.pid} "):
            RunLock(tmp_path)
    finally:
        os.kill(holder.pid, signal.SIGKILL)
        holder.wait()
    assert (tmp_path / "lock").read_text() == f"{holder.pid}\n"  # the dead holder's PID stays
    lock = RunLock(tmp_path)
    assert (tmp_path / "lock").read_text() == f"{os.getpid()}\n"
    lock.release()


def test_the_lock_is_not_inherited_by_child_processes(tmp_path: Path) -> None:
    lock = RunLock(tmp_path)
    # close_fds=False: only the descriptor's own close-on-exec flag keeps it from the child.
    child = subprocess.Popen(
        [sys.executable, "-c", "import time; print('ready', flush=True); time.sleep(60)"],
        close_fds=False,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        # Past exec: the kernel resumes a vfork parent before it closes close-on-exec files.
        assert child.stdout is not None and child.stdout.readline() == "ready\n"
        lock.release()
        RunLock(tmp_path).release()  # the child does not hold it
    finally:
        child.kill()
        child.wait()
