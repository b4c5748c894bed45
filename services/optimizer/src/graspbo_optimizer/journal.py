"""The run journal: every trial state change, one self-checking JSON object per line, fsynced.

``runs/<run-id>/trials.jsonl`` starts with a ``run`` record (everything needed to rebuild the
optimiser) and then holds ``issued``, ``reissued``, ``completed``, ``failed``, ``resumed`` and
``stopped`` records in the order they happened. A trial counts as done only once its
``completed`` or ``failed`` line is on disk (flushed and fsynced), so a crash at any moment
loses nothing that was reported as done.

Each line ends with a ``crc32`` field: the CRC-32 of the line's JSON without that field, so a
line that is valid JSON but not what was written (a torn write that happens to parse, a bit
flip, an edit) is caught, as etcd and Kafka check each record. A journal whose run record
carries a checksum must carry one on every line: deleting the field is an edit like any
other. Journals written before the field existed are read as they are, up to the
``resumed`` record with which a later version went on writing them: from there on every
line carries its checksum too. What a crash can leave is a torn last line; the owner of
a journal (:meth:`Journal.resume`, ``graspbo journal repair``) cuts it off before appending,
into ``trials.jsonl.torn`` beside the journal, and says so; readers skip it. A bad line
anywhere else is corruption that no crash explains: an error naming the line.
"""

from __future__ import annotations

import errno
import json
import logging
import math
import os
import time
import zlib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NoReturn, TypeGuard

from graspbo_common.errors import GraspboError

from graspbo_optimizer.run_lock import RunLock

__all__ = [
    "Journal",
    "JournalError",
    "JournalScan",
    "JournalWriteError",
    "TrialHistory",
    "cut_torn_tail",
    "encode_record",
    "read_journal",
    "replay",
    "scan_journal",
]

log = logging.getLogger("graspbo.journal")

CRC_FIELD = "crc32"
_CRC_MARK = f',"{CRC_FIELD}":"'.encode()
TORN_SUFFIX = ".torn"


class JournalError(GraspboError, ValueError):
    """A journal that cannot be resumed from."""


class JournalWriteError(JournalError):
    """A record could not be written (a full disk, an I/O error); the journal was cut back to
    the records before it, and takes no more."""


# fdatasync writes the data and the metadata needed to read it back (the new length), not
# the timestamps: ~25 % cheaper per trial than fsync here. macOS has no fdatasync.
_sync = getattr(os, "fdatasync", os.fsync)


def encode_record(record: dict[str, Any]) -> bytes:
    """One journal line: the record's compact JSON with its CRC-32 as the last field."""
    body = json.dumps(record, separators=(",", ":")).encode("ascii")
    return body[:-1] + _CRC_MARK + f'{zlib.crc32(body):08x}"}}\n'.encode()


class _BadLineError(Exception):
    """A line that is not a record as written: not JSON, or its checksum does not match."""


def _decode_line(line: bytes) -> tuple[Any, bool]:
    """The line's value, and whether it carried a checksum (that matched)."""
    try:
        value = json.loads(line)
    except (json.JSONDecodeError, UnicodeDecodeError):
        raise _BadLineError("is not JSON") from None
    if isinstance(value, dict) and CRC_FIELD in value:
        mark = line.rfind(_CRC_MARK)
        crc = value.pop(CRC_FIELD)
        if mark < 0 or not isinstance(crc, str) or f"{zlib.crc32(line[:mark] + b'}'):08x}" != crc:
            raise _BadLineError("fails its checksum")
        return value, True
    return value, False


def _checksum_error(record: dict[str, Any], has_crc: bool, checked: bool | None) -> str | None:
    """What is wrong with where a line has (or lacks) its checksum, given whether the lines
    before it carry theirs (None: this is the first line)."""
    if checked and not has_crc:
        return "has no checksum (every line after a checksummed one has one): it was edited"
    if checked is False and has_crc and record.get("event") != "resumed":
        # An old journal goes on with checksums only from the resume that appended to it;
        # anything else is a checksummed journal whose earlier fields were deleted.
        return "has a checksum where the lines before it have none: they were edited"
    return None


def _is_number(value: Any) -> TypeGuard[int | float]:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _shape_error(record: Any) -> str | None:
    """What is wrong with a decoded line as a journal record, or None."""
    if not isinstance(record, dict):
        return f"is a JSON {type(record).__name__}, not a record (an object with an event)"
    event = record.get("event")
    if not isinstance(event, str):
        return "has no event name"
    if event == "run":
        return None if isinstance(record.get("settings"), dict) else "run record has no settings"
    if event not in ("issued", "reissued", "completed", "failed"):
        return None  # resumed, stopped, and events of newer versions carry nothing replay needs
    trial = record.get("trial")
    if not isinstance(trial, int) or isinstance(trial, bool) or trial < 0:
        return f"{event} record has no trial number (expected an integer >= 0)"
    if "attempt" in record and not (
        isinstance(record["attempt"], int) and not isinstance(record["attempt"], bool)
    ):
        return f"{event} record of trial {trial} has a non-integer attempt"
    if event == "issued":
        params = record.get("params")
        if not isinstance(params, dict) or not all(_is_number(v) for v in params.values()):
            return f"issued record of trial {trial} has no params (names to numbers)"
    if event == "completed":
        value = record.get("value")
        if not _is_number(value) or not math.isfinite(value):
            return f"completed record of trial {trial} has no finite value"
        if not isinstance(record.get("feasible", True), bool):
            return f"completed record of trial {trial} has a feasible flag that is not true/false"
    return None


@dataclass
class JournalScan:
    """A journal read line by line: the good records, and the torn tail if there is one."""

    path: Path
    records: list[dict[str, Any]]
    good_bytes: int  # length of the part that holds the good records
    tail: bytes = b""  # a torn last line (not JSON, or failing its checksum)
    tail_line: int = 0
    needs_newline: bool = False  # the last good record lacks its newline (cut right before it)
    corrupt: str = ""  # salvaging: why the first bad line before the last is bad ("": none)


def scan_journal(path: Path, salvage: bool = False) -> JournalScan:
    """Read and check every line; a bad line other than the last raises :class:`JournalError`
    (``salvage``: ends the scan there instead, saying why in ``corrupt``: the records before
    it are the sound prefix)."""
    path = Path(path)
    if not path.exists():
        raise JournalError(f"no journal at {path}: expected runs/<run-id>/trials.jsonl")
    data = path.read_bytes()
    lines = data.split(b"\n")
    if lines and lines[-1] == b"":
        lines.pop()
    scan = JournalScan(path, [], 0)
    offset = 0
    checked: bool | None = None  # whether the lines so far carry checksums
    for number, line in enumerate(lines, start=1):
        end = offset + len(line) + 1
        if not line.strip():
            offset = end
            continue
        try:
            record, has_crc = _decode_line(line)
        except _BadLineError as exc:
            if number == len(lines):  # the torn final write of a killed process
                scan.tail, scan.tail_line = data[offset:], number
                return scan
            bad_line = (
                f"{path}:{number} {exc}: the journal is corrupt before its last line (a crash "
                "only tears the last one)"
            )
            if salvage:
                scan.corrupt = bad_line
                return scan
            raise JournalError(f"{bad_line}; {SALVAGE_HINT}") from None
        problem = _shape_error(record)
        if problem is None:
            problem = _checksum_error(record, has_crc, checked)
            checked = has_crc if checked is None else checked or has_crc
        if problem is not None:
            if salvage and scan.records:
                scan.corrupt = f"{path}:{number} {problem}"
                return scan
            raise JournalError(f"{path}:{number} {problem}: the journal is corrupt; {SALVAGE_HINT}")
        if number == 1 and record["event"] != "run":
            raise JournalError(f"{path}:1 is a {record['event']} record, not the run record")
        scan.records.append(record)
        scan.good_bytes = min(end, len(data))
        scan.needs_newline = end > len(data)
        offset = end
    if not scan.records:
        raise JournalError(f"{path} does not start with a run record")
    return scan


SALVAGE_HINT = (
    "`graspbo journal repair --salvage RUN_DIR` copies the sound records before it into a new "
    "run folder to resume"
)


def read_journal(path: Path) -> list[dict[str, Any]]:
    """The journal's records (a torn last line is left out, the file is not changed)."""
    return scan_journal(path).records


def cut_torn_tail(scan: JournalScan) -> str | None:
    """Truncate the journal after its last good record, keeping the cut bytes in
    ``trials.jsonl.torn``; what was done, in one line, or None if there was nothing to cut.
    Only the journal's owner (who holds the run's lock) may call this."""
    path = scan.path
    message = None
    if scan.tail:
        torn = path.with_name(path.name + TORN_SUFFIX)
        with torn.open("ab") as out:
            out.write(scan.tail + (b"" if scan.tail.endswith(b"\n") else b"\n"))
            out.flush()
            _sync(out.fileno())
        message = (
            f"{path}: cut a torn last record ({len(scan.tail)} bytes at line {scan.tail_line}, "
            f"a write the process did not finish) into {torn.name}"
        )
    with path.open("r+b") as f:
        f.truncate(scan.good_bytes)
        if scan.needs_newline:
            f.seek(scan.good_bytes)
            f.write(b"\n")
        f.flush()
        _sync(f.fileno())
    scan.good_bytes += int(scan.needs_newline)
    scan.tail, scan.tail_line, scan.needs_newline = b"", 0, False
    return message


class Journal:
    """The append-only, fsynced writer of one run's journal; it holds the run's lock.

    A record is one ``write`` of the whole line on an ``O_APPEND`` descriptor, without a
    buffer that could hold half of it back. If the write or its sync fails, the file is cut
    back to where the record began, so the journal still ends with whole records, and every
    later append fails at once: the run must stop. ``write`` is ``os.write``; tests pass one
    that fails as a full disk does.
    """

    def __init__(
        self, path: Path, lock: RunLock, write: Callable[[int, bytes], int] = os.write
    ) -> None:
        self.path = Path(path)
        self._lock = lock
        self._write = write
        self._fd: int | None = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        self._size = os.fstat(self._fd).st_size
        self.failure: JournalWriteError | None = None

    @classmethod
    def create(cls, path: Path) -> Journal:
        """The journal of a new run: refused if the run exists or another process owns it."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        lock = RunLock(path.parent)
        if path.exists() and path.stat().st_size > 0:
            lock.release()
            raise JournalError(f"{path} already exists: resume it with --resume {path.parent}")
        return cls(path, lock)

    @classmethod
    def resume(cls, path: Path) -> tuple[Journal, list[dict[str, Any]]]:
        """Lock the run, cut a torn tail, and open the journal for appending after its records."""
        path = Path(path)
        if not path.parent.is_dir():
            raise JournalError(f"no run directory {path.parent}: expected runs/<run-id>")
        lock = RunLock(path.parent)
        try:
            scan = scan_journal(path)
            message = cut_torn_tail(scan)
        except BaseException:
            lock.release()
            raise
        if message is not None:
            log.warning("%s", message)
        return cls(path, lock), scan.records

    def append(self, event: str, sync: bool = True, **fields: Any) -> dict[str, Any]:
        if self.failure is not None:
            raise self.failure
        assert self._fd is not None, "append to a closed journal"
        record = {"event": event, "t": time.time(), **fields}
        line = encode_record(record)
        try:
            written = 0
            while written < len(line):  # a short write is legal; the rest follows
                written += self._write(self._fd, line[written:])
            if sync:
                _sync(self._fd)
        except OSError as exc:
            self._fail(event, exc)
        self._size += len(line)
        return record

    def _fail(self, event: str, exc: OSError) -> NoReturn:
        cut = "cut back to its last whole record"
        try:
            os.ftruncate(self._fd, self._size)  # type: ignore[arg-type]
        except OSError:
            cut = "its torn last line is cut off by the next resume"
        code = errno.errorcode.get(exc.errno or 0, "error")
        self.failure = JournalWriteError(
            f"cannot write the {event} record to {self.path}: {exc.strerror or exc} ({code}); "
            f"the journal is {cut}"
        )
        raise self.failure from None

    def close(self) -> None:
        """Sync and close (after a failed write only close), and free the run's lock."""
        try:
            if self._fd is not None:
                if self.failure is None:
                    try:
                        _sync(self._fd)
                    except OSError as exc:
                        log.warning(
                            "the journal %s could not be synced at close: %s", self.path, exc
                        )
                os.close(self._fd)
                self._fd = None
        finally:
            self._lock.release()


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
    """``(run record, trial id -> history, stop reason or None)`` from checked records."""
    header = records[0]
    trials: dict[int, TrialHistory] = {}
    stopped: str | None = None
    for r in records[1:]:
        event = r["event"]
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
                    for key in ("value_noise_free", "diagnostics", "worker", "seconds", "feasible")
                    if key in r
                }
            elif event == "failed":
                history.state, history.error = "failed", r.get("error")
    return header, trials, stopped
