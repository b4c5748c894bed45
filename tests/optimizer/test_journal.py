"""The journal on real files: self-checking lines, torn tails cut off on resume, corrupt or
wrong-shaped lines reported as one-line errors naming the line."""

from __future__ import annotations

import json
import logging
import re
from collections import Counter
from pathlib import Path

import pytest
from graspbo_common.errors import GraspboError
from graspbo_common.protocol import ObjectiveSpec
from graspbo_common.synthetic import SYNTHETIC
from graspbo_optimizer.journal import (
    Journal,
    JournalError,
    JournalWriteError,
    encode_record,
    read_journal,
)
from graspbo_optimizer.service import OptimizerService, RunSettings

N_DONE = 4


def _settings(run_id: str = "torn") -> RunSettings:
    return RunSettings(
        run_id=run_id, objective=ObjectiveSpec("branin"), space=SYNTHETIC["branin"].space
    )


def write_run(run_dir: Path, n: int = N_DONE) -> Path:
    """A journal of a run with trials 0..n-1 completed and no stop record."""
    journal = Journal.create(run_dir / "trials.jsonl")
    journal.append("run", settings=_settings().to_json(), started=0.0)
    for k in range(n):
        params = {"x1": -5.0 + k, "x2": float(k)}
        journal.append("issued", sync=False, trial=k, attempt=0, worker="w0", params=params)
        journal.append("completed", trial=k, attempt=0, worker="w0", value=float(-k))
    journal.close()
    return run_dir / "trials.jsonl"


def resume_and_close(run_dir: Path) -> OptimizerService:
    service = OptimizerService.resume(None, run_dir)
    service.close()
    return service


def last_line_bounds(path: Path) -> tuple[int, int]:
    data = path.read_bytes()
    start = data.rindex(b"\n", 0, len(data) - 1) + 1
    return start, len(data)


def test_each_line_is_json_with_a_checksum_that_readers_strip(tmp_path: Path) -> None:
    path = write_run(tmp_path / "run")
    lines = path.read_text().splitlines()
    assert all("crc32" in json.loads(line) for line in lines)
    assert all("crc32" not in r for r in read_journal(path))


def test_a_torn_last_record_at_every_byte_offset_survives_three_resumes(tmp_path: Path) -> None:
    """Cut the last completed record at every byte (0 = gone, its length = no newline), then
    tear each resume's own record too: every resume reads the run, keeps every whole trial."""
    template = write_run(tmp_path / "template")
    start, end = last_line_bounds(template)
    whole = template.read_bytes()
    cases = 0
    for cut in range(start, end):  # end - 1 is the full line without its newline
        run_dir = tmp_path / f"cut{cut}"
        run_dir.mkdir()
        (run_dir / "trials.jsonl").write_bytes(whole[:cut])
        last_kept = cut == end - 1
        for round_ in range(3):
            service = resume_and_close(run_dir)
            assert service.counts["complete"] == N_DONE - 1 + last_kept, (cut, round_)
            assert [t.trial for t in service.optimizer.trials] == list(range(N_DONE))
            assert [k for k, *_ in service._reissue] == ([] if last_kept else [N_DONE - 1])
            # The resume's own record torn at the same relative place.
            path = run_dir / "trials.jsonl"
            r_start, r_end = last_line_bounds(path)
            keep = r_start + (cut - start) * (r_end - r_start) // (end - start)
            path.write_bytes(path.read_bytes()[:keep])
            cases += 1
        records = read_journal(run_dir / "trials.jsonl")
        done = Counter(r["trial"] for r in records if r["event"] == "completed")
        assert set(done) == set(range(N_DONE - 1 + last_kept)) and max(done.values()) == 1
    assert cases == 3 * (end - start)


def test_the_cut_bytes_are_kept_beside_the_journal_and_named_in_one_warning(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    path = write_run(tmp_path / "run")
    start, _ = last_line_bounds(path)
    torn = path.read_bytes()[start : start + 30]
    path.write_bytes(path.read_bytes()[: start + 30])
    with caplog.at_level(logging.WARNING, logger="graspbo.journal"):
        resume_and_close(tmp_path / "run")
    assert (tmp_path / "run" / "trials.jsonl.torn").read_bytes() == torn + b"\n"
    (message,) = [r.getMessage() for r in caplog.records]
    assert "\n" not in message and "30 bytes" in message and "trials.jsonl.torn" in message
    assert read_journal(path)[-1]["event"] == "resumed"


def test_a_valid_json_line_whose_checksum_fails_is_corrupt_when_not_last(tmp_path: Path) -> None:
    path = write_run(tmp_path / "run")
    lines = path.read_text().splitlines(keepends=True)
    assert '"value":-1.0' in lines[4]
    lines[4] = lines[4].replace('"value":-1.0', '"value":-7.0')  # still JSON
    path.write_text("".join(lines))
    with pytest.raises(JournalError, match=r"trials\.jsonl:5 fails its checksum") as info:
        resume_and_close(tmp_path / "run")
    assert "\n" not in str(info.value)


def test_a_line_that_is_not_json_before_the_last_is_an_error_naming_it(tmp_path: Path) -> None:
    path = write_run(tmp_path / "run")
    lines = path.read_text().splitlines(keepends=True)
    lines[2] = lines[2][:20] + "\n"  # the bug's shape: a torn line with records after it
    path.write_text("".join(lines))
    with pytest.raises(JournalError, match=r"trials\.jsonl:3 is not JSON"):
        resume_and_close(tmp_path / "run")


@pytest.mark.parametrize(
    "line",
    [
        "[1,2,3]",
        "null",
        '"completed"',
        '{"trial":3}',
        '{"event":"completed","trial":3}',
        '{"event":"completed","trial":3,"value":"high"}',
        '{"event":"completed","trial":true,"value":1.0}',
        '{"event":"issued","trial":"4","params":{}}',
        '{"event":"issued","trial":4,"params":[0.1,0.2]}',
        '{"event":"issued","trial":4,"params":{"x1":"a"}}',
        '{"event":"reissued","trial":1,"attempt":"2"}',
        '{"event":"failed","trial":-1}',
    ],
)
def test_wrong_shaped_records_are_one_line_errors_naming_the_line(
    tmp_path: Path, line: str
) -> None:
    path = write_run(tmp_path / "run")
    lines = path.read_text().splitlines(keepends=True)
    for where, data in (
        ("middle", [*lines[:3], line + "\n", *lines[3:]]),
        ("end", [*lines, line + "\n"]),
    ):
        path.write_text("".join(data))
        number = data.index(line + "\n") + 1
        with pytest.raises(JournalError, match=rf"trials\.jsonl:{number} ") as info:
            resume_and_close(tmp_path / "run")
        assert "\n" not in str(info.value), where


@pytest.mark.parametrize(
    "header",
    [
        '{"event":"run","settings":{}}',
        '{"event":"run","settings":{"run_id":"x"}}',
        '{"event":"run","settings":[]}',
        '{"event":"issued","trial":0,"params":{}}',
    ],
)
def test_a_broken_run_record_is_a_one_line_error(tmp_path: Path, header: str) -> None:
    path = write_run(tmp_path / "run")
    lines = path.read_text().splitlines(keepends=True)
    # With its checksum: a run record without one is an edit (checked before its settings).
    path.write_bytes(encode_record(json.loads(header)) + "".join(lines[1:]).encode())
    with pytest.raises(JournalError, match=r"trials\.jsonl:1 ") as info:
        resume_and_close(tmp_path / "run")
    assert "\n" not in str(info.value)


def test_a_journal_written_before_checksums_still_resumes(tmp_path: Path) -> None:
    path = write_run(tmp_path / "run")
    plain = [json.loads(line) for line in path.read_text().splitlines()]
    for record in plain:
        record.pop("crc32")
    torn = json.dumps(plain[-1], separators=(",", ":"))[:25]
    text = "".join(json.dumps(r, separators=(",", ":")) + "\n" for r in plain[:-1]) + torn
    path.write_text(text)
    service = resume_and_close(tmp_path / "run")
    assert service.counts["complete"] == N_DONE - 1
    assert [k for k, *_ in service._reissue] == [N_DONE - 1]


def _without_checksum(line: str) -> str:
    record = json.loads(line)
    record.pop("crc32")
    return json.dumps(record, separators=(",", ":")) + "\n"


@pytest.mark.parametrize("line", [4, 2, 9])  # a middle record, the first after the run's, the last
def test_a_record_whose_checksum_was_deleted_is_an_edit_not_an_old_journal(
    tmp_path: Path, line: int
) -> None:
    # S1: deleting the field skipped the check: an edited value of 99 became the run's best.
    path = write_run(tmp_path / "run")
    lines = path.read_text().splitlines(keepends=True)
    edited = _without_checksum(lines[line - 1])
    lines[line - 1] = re.sub(r'"value":-?[0-9.]+', '"value":99.0', edited)
    path.write_text("".join(lines))
    before = path.read_bytes()
    with pytest.raises(JournalError, match=rf"trials\.jsonl:{line} has no checksum") as info:
        resume_and_close(tmp_path / "run")
    assert "\n" not in str(info.value)
    with pytest.raises(JournalError):
        read_journal(path)  # what `journal check` and a resume's plan read
    assert path.read_bytes() == before  # nothing cut, nothing appended


def test_deleting_every_checksum_but_the_last_records_is_an_edit_too(tmp_path: Path) -> None:
    # The run record and the first records stripped, to pass as a journal from before
    # checksums: such a journal goes on with checksums only from a resume's record.
    path = write_run(tmp_path / "run")
    lines = path.read_text().splitlines(keepends=True)
    lines[:5] = [_without_checksum(x) for x in lines[:5]]
    path.write_text("".join(lines))
    with pytest.raises(JournalError, match=r"trials\.jsonl:6 has a checksum where the lines"):
        read_journal(path)


def test_an_old_journal_resumed_twice_reads_on_with_checksums_from_its_resume(
    tmp_path: Path,
) -> None:
    path = write_run(tmp_path / "run")
    path.write_text("".join(_without_checksum(x) for x in path.read_text().splitlines()))
    resume_and_close(tmp_path / "run")  # appends a checksummed resumed record
    service = resume_and_close(tmp_path / "run")
    assert service.counts["complete"] == N_DONE
    events = [r["event"] for r in read_journal(path)]
    assert events[-2:] == ["resumed", "resumed"]


def test_the_encoded_line_checks_itself() -> None:
    line = encode_record({"event": "x", "t": 1.0, "note": ',"crc32":"00000000"}'})
    assert line.endswith(b'"}\n') and json.loads(line)["note"] == ',"crc32":"00000000"}'


def test_a_new_run_refuses_an_existing_journal_in_one_line(tmp_path: Path) -> None:
    write_run(tmp_path / "run")
    with pytest.raises(GraspboError, match="already exists: resume it with --resume"):
        Journal.create(tmp_path / "run" / "trials.jsonl")


class FullDisk:
    """``os.write`` on a disk with ``room`` bytes left: what fits is written, then ENOSPC."""

    def __init__(self, room: int) -> None:
        self.room = room

    def __call__(self, fd: int, data: bytes) -> int:
        import errno
        import os

        if self.room <= 0:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        n = os.write(fd, data[: self.room])
        self.room -= n
        return n


def test_a_full_disk_at_every_byte_of_a_record_leaves_the_journal_whole(tmp_path: Path) -> None:
    template = write_run(tmp_path / "template")
    before = template.read_bytes()
    line = encode_record({"event": "completed", "t": 0.0, "trial": N_DONE, "value": 1.0})
    cases = 0
    for room in range(len(line)):
        run_dir = tmp_path / f"room{room}"
        run_dir.mkdir()
        (run_dir / "trials.jsonl").write_bytes(before)
        journal, _ = Journal.resume(run_dir / "trials.jsonl")
        journal.append("resumed", completed=N_DONE)
        whole = (run_dir / "trials.jsonl").read_bytes()
        journal._write = FullDisk(room)
        with pytest.raises(JournalWriteError, match=r"No space left on device \(ENOSPC\)") as info:
            journal.append("issued", trial=N_DONE, attempt=0, worker="w0", params={"x1": 0.0})
        assert "\n" not in str(info.value) and "cut back to its last whole record" in str(
            info.value
        )
        with pytest.raises(JournalWriteError):  # nothing more is taken once a write failed
            journal.append("completed", trial=N_DONE, attempt=0, worker="w0", value=1.0)
        journal.close()
        assert (run_dir / "trials.jsonl").read_bytes() == whole
        service = resume_and_close(run_dir)  # and it resumes, with nothing lost
        assert service.counts["complete"] == N_DONE and not service._reissue
        cases += 1
    assert cases == len(line)


def test_a_failed_sync_does_not_count_the_record(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import errno

    import graspbo_optimizer.journal as journal_module

    path = write_run(tmp_path / "run")
    before = path.read_bytes()
    journal, _ = Journal.resume(path)
    whole = path.read_bytes()

    def failing_sync(fd: int) -> None:
        raise OSError(errno.EIO, "Input/output error")

    monkeypatch.setattr(journal_module, "_sync", failing_sync)
    with pytest.raises(JournalWriteError, match=r"Input/output error \(EIO\)"):
        journal.append("completed", trial=0, attempt=0, worker="w0", value=1.0)
    journal.close()  # no second error
    assert path.read_bytes() == whole and whole.startswith(before)
