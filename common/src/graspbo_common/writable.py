"""Checking that an output can be written before the work that produces it is done, and
writing one whole or not at all."""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path

from graspbo_common.errors import GraspboError

__all__ = ["check_writable_dir", "check_writable_file", "write_atomically"]


def _why(exc: OSError) -> str:
    return exc.strerror or type(exc).__name__


def check_writable_file(path: Path, flag: str) -> None:
    """Create ``path``'s folder and make sure ``path`` can be written (what is there is kept;
    a file the check creates is removed again). Being root, ``os.access`` would say yes to a
    read-only mount, so the check writes."""
    if path.is_dir():
        raise GraspboError(f"{flag} {path} is a directory: expected a file name")
    existed = path.exists()
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with path.open("ab"):
            pass
    except OSError as exc:
        raise GraspboError(f"{flag} {path} cannot be written: {_why(exc)}") from None
    if not existed:
        with contextlib.suppress(OSError):
            path.unlink()


def check_writable_dir(path: Path, flag: str) -> None:
    """Create the folder ``path`` and make sure a file can be written in it."""
    if path.exists() and not path.is_dir():
        raise GraspboError(f"{flag} {path} is a file: expected a folder")
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=path):
            pass
    except OSError as exc:
        raise GraspboError(f"{flag} {path} cannot be written: {_why(exc)}") from None


def write_atomically(path: Path, data: bytes) -> str | None:
    """Write ``path`` whole or not at all (a full disk must not leave half a file in its
    place): the bytes go to ``<path>.<pid>.partial``, which then replaces ``path``; two
    processes writing the same path (workers on one host caching one mesh) each write their
    own. Why it failed, or None."""
    partial = path.with_name(f"{path.name}.{os.getpid()}.partial")
    try:
        partial.write_bytes(data)
        partial.replace(path)
    except OSError as exc:
        with contextlib.suppress(OSError):
            partial.unlink()
        return exc.strerror or str(exc)
    return None
