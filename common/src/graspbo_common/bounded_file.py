"""Read a file a user named, but only a regular file, and only up to a size.

``/dev/zero``, a FIFO, a directory or a file larger than the limit is refused before more than
``limit + 1`` bytes are read: a command must not hang or fill its memory on what a user
pointed it at. The checks are on the opened file, so a path swapped after them cannot slip
something else in; ``O_NONBLOCK`` keeps the open of a FIFO from waiting for a writer.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

__all__ = ["read_bounded"]


def _read_at_most(fd: int, limit: int) -> bytes:
    chunks: list[bytes] = []
    size = 0
    while size < limit:
        chunk = os.read(fd, limit - size)
        if not chunk:
            break
        chunks.append(chunk)
        size += len(chunk)
    return b"".join(chunks)


def read_bounded(
    path: Path, limit: int, label: str, expected: str, error: type[Exception]
) -> bytes:
    """The bytes of ``path``, or ``error("<label> ...: expected <expected>")`` saying why not
    (``label`` names the file as the message should, e.g. ``space file runs/x.toml``)."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    except FileNotFoundError:
        raise error(f"{label} does not exist") from None
    except OSError as exc:
        raise error(
            f"{label} cannot be read ({exc.strerror or exc}): expected {expected}"
        ) from None
    try:
        st = os.fstat(fd)
        if stat.S_ISDIR(st.st_mode):
            raise error(f"{label} is a directory: expected {expected}")
        if not stat.S_ISREG(st.st_mode):
            raise error(f"{label} is not a regular file: expected {expected}")
        if st.st_size > limit:
            raise error(
                f"{label} is {st.st_size} bytes: expected {expected} of at most {_mib(limit)}"
            )
        raw = _read_at_most(fd, limit + 1)  # a file that grew since fstat
    except OSError as exc:
        raise error(
            f"{label} cannot be read ({exc.strerror or exc}): expected {expected}"
        ) from None
    finally:
        os.close(fd)
    if len(raw) > limit:
        raise error(f"{label} is over {_mib(limit)}: expected {expected} of at most {_mib(limit)}")
    return raw


def _mib(limit: int) -> str:
    return f"{limit >> 20} MiB"
