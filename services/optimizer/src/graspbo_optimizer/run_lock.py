"""The exclusive lock on a run directory: one process at a time owns a run's journal.

``runs/<run-id>/lock`` is ``flock``-ed for as long as the owner runs and holds its PID, so a
second ``run --resume`` or ``optimizer --resume`` of the same run is refused with the holder
named. The kernel drops the lock when the holder dies (even by SIGKILL), so a lock file left
by a dead process never blocks. The file is never removed: unlinking it would let a process
that opened the old file and one that creates a new one both hold "the" lock.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
from pathlib import Path

from graspbo_common.errors import GraspboError

__all__ = ["RunLock", "RunLockedError"]

LOCK_NAME = "lock"


class RunLockedError(GraspboError, RuntimeError):
    """Another live process owns the run."""


class RunLock:
    """A held lock on one run directory; :meth:`release` (or the process's end) frees it."""

    def __init__(self, run_dir: Path) -> None:
        self.path = Path(run_dir) / LOCK_NAME
        # os.open's descriptors are not inherited: the workers this process starts do not
        # keep the run locked after it dies.
        try:
            self._fd: int | None = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            raise GraspboError(
                f"cannot lock run {Path(run_dir)}: {self.path}: {exc.strerror or exc}"
            ) from None
        try:
            fcntl.flock(self._fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = _read_pid(self._fd)
            os.close(self._fd)
            self._fd = None
            who = f"process {holder}" if holder else "another process"
            raise RunLockedError(
                f"run {Path(run_dir)} is in use by {who} (it holds {self.path}): "
                "wait for that run to end or stop it, then resume"
            ) from None
        os.ftruncate(self._fd, 0)
        os.pwrite(self._fd, f"{os.getpid()}\n".encode(), 0)

    @property
    def held(self) -> bool:
        return self._fd is not None

    def release(self) -> None:
        if self._fd is not None:
            with contextlib.suppress(OSError):
                os.ftruncate(self._fd, 0)
            os.close(self._fd)  # closing the last descriptor drops the flock
            self._fd = None


def _read_pid(fd: int) -> int | None:
    try:
        text = os.pread(fd, 32, 0).decode("ascii", errors="replace").strip()
    except OSError:
        return None
    return int(text) if text.isdigit() else None
