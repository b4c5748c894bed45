"""``--space FILE.toml`` is read by the optimiser on its own host and sent to the workers in
every request; a run journaled when requests named the file still resumes (issue 30, X1/X2).
The real ``graspbo run`` with real workers."""

from __future__ import annotations

import json
from pathlib import Path

from graspbo_optimizer.journal import encode_record, read_journal
from launching import SLOW_OBJECTIVE, assert_each_trial_completed_once
from support import run_graspbo

FAST = ("--workers", "1", "--stop-ei", "0", "--no-record", "--quiet", "--json")
# Outside slow.py's own SPACE ([0, 1] each): a worker that fell back on it would refuse every
# trial, so a completed trial shows that the worker used the space the request carried.
SPACE = "[parameters.a]\nlow = 0.2\nhigh = 0.4\n[parameters.b]\nlow = -1.5\nhigh = -0.5\n"
INLINE = [{"name": "a", "low": 0.2, "high": 0.4}, {"name": "b", "low": -1.5, "high": -0.5}]


def _run(cwd: Path, *args: str) -> dict:
    out = run_graspbo("run", *args, cwd=cwd, timeout=180)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout)


def _inside(records: list[dict]) -> bool:
    issued = [r["params"] for r in records if r.get("event") == "issued"]
    return bool(issued) and all(0.2 <= p["a"] <= 0.4 and -1.5 <= p["b"] <= -0.5 for p in issued)


def test_a_space_file_is_read_by_the_optimiser_and_sent_inline(tmp_path: Path) -> None:
    (tmp_path / "slow.py").write_text(SLOW_OBJECTIVE)
    (tmp_path / "space.toml").write_text(SPACE)
    summary = _run(
        tmp_path, "--objective", "slow:quality", "--space", "space.toml", *FAST,
        "--max-trials", "3",
    )  # fmt: skip
    assert summary["objective"]["space"] == INLINE and "space_file" not in summary["objective"]
    records = read_journal(Path(summary["run_dir"]) / "trials.jsonl")
    assert records[0]["settings"]["objective"]["space"] == INLINE
    assert_each_trial_completed_once(records, 3)
    assert _inside(records)


def test_a_run_journaled_with_a_space_file_resumes_in_the_space_its_record_holds(
    tmp_path: Path,
) -> None:
    (tmp_path / "slow.py").write_text(SLOW_OBJECTIVE)
    (tmp_path / "space.toml").write_text(SPACE)
    summary = _run(
        tmp_path, "--objective", "slow:quality", "--space", "space.toml", *FAST,
        "--max-trials", "3",
    )  # fmt: skip
    run_dir = Path(summary["run_dir"])
    journal = run_dir / "trials.jsonl"
    # The run record as protocol 1 wrote it: the file's name for the workers to read, and
    # the space the optimiser read from it.
    lines = journal.read_bytes().splitlines(keepends=True)
    header = json.loads(lines[0])
    del header["crc32"]
    objective = header["settings"]["objective"]
    del objective["space"]
    objective["space_file"] = "space.toml"
    journal.write_bytes(encode_record(header) + b"".join(lines[1:]))
    # The file is gone (or changed, or named from another folder): the record is enough.
    (tmp_path / "space.toml").unlink()

    (tmp_path / "other.toml").write_text(SPACE.replace("high = 0.4", "high = 0.5"))
    refused = run_graspbo("run", "--resume", str(run_dir), "--space", "other.toml", cwd=tmp_path)
    assert refused.returncode == 2 and refused.stderr.count("\n") == 1, refused.stderr
    assert "--space other.toml (a different space; the run's: a [0.2, 0.4], b [-1.5, -0.5])" in (
        refused.stderr
    )

    resumed = _run(tmp_path, "--resume", str(run_dir), *FAST, "--max-trials", "6")
    assert resumed["objective"]["space"] == INLINE
    records = read_journal(journal)
    assert_each_trial_completed_once(records, 6)
    assert _inside(records)


def test_a_protocol_1_run_record_reads_as_its_inline_space_or_as_none() -> None:
    from graspbo_common.protocol import ObjectiveSpec, ParameterSpec
    from graspbo_common.synthetic import SYNTHETIC
    from graspbo_optimizer.service import RunSettings, settings_of_header

    settings = RunSettings(
        run_id="r", objective=ObjectiveSpec("branin"), space=SYNTHETIC["branin"].space
    )
    record = settings.to_json()
    # Every run record of protocol 1 had the field, null unless --space was given.
    del record["objective"]["space"]
    record["objective"]["space_file"] = None
    assert settings_of_header({"settings": record}, Path("j")).objective == ObjectiveSpec("branin")
    record["objective"]["space_file"] = "/no/such/space.toml"
    migrated = settings_of_header({"settings": record}, Path("j")).objective
    assert migrated.space == (ParameterSpec("x1", -5.0, 10.0), ParameterSpec("x2", 0.0, 15.0))
