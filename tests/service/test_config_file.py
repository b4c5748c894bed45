"""``--config FILE.toml``: a run's options from a file, the command line overriding it; every
run writes ``runs/<id>/config.toml``, which repeats the run."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from support import run_graspbo


def _trials(run_dir: str) -> list[tuple[int, str, object]]:
    """Each trial's issued point and value, in the journal's order."""
    records = [json.loads(x) for x in Path(run_dir, "trials.jsonl").read_text().splitlines()]
    return [
        (r["trial"], r["event"], r.get("params", r.get("value")))
        for r in records
        if r["event"] in ("issued", "completed")
    ]


def test_a_config_file_runs_the_run_and_its_config_toml_repeats_it(tmp_path: Path) -> None:
    (tmp_path / "run.toml").write_text(
        'objective = "branin"\nmax-trials = 7\nseed = 3\nno_record = true\nquiet = true\n'
        "workers = 1\n"
    )
    first = run_graspbo("run", "--config", "run.toml", "--json", cwd=tmp_path, timeout=120)
    assert first.returncode == 0, first.stderr
    summary = json.loads(first.stdout)
    assert summary["counts"]["complete"] == 7
    written = Path(summary["run_dir"], "config.toml")
    again = run_graspbo("run", "--config", str(written), cwd=tmp_path, timeout=120)
    assert again.returncode == 0, again.stderr
    runs = sorted(p for p in (tmp_path / "runs").iterdir() if p.is_dir())
    assert len(runs) == 2
    assert _trials(str(runs[0])) == _trials(str(runs[1]))  # one worker: the same trials


def test_the_command_line_overrides_the_file(tmp_path: Path) -> None:
    (tmp_path / "run.toml").write_text(
        'objective = "branin"\nmax_trials = 9\nno_record = true\nworkers = 1\n'
    )
    out = run_graspbo(
        "run", "--config", "run.toml", "--max-trials", "4", "--quiet", "--json",
        cwd=tmp_path, timeout=120,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout)["counts"]["trials"] == 4


@pytest.mark.parametrize(
    ("text", "said"),
    [
        ("objectve = 'branin'\n", "unknown key 'objectve': not an option of this command"),
        ("max_trials = 'many'\n", "max_trials = 'many': expected an integer"),
        ("max_trials = 0\n", "max_trials = 0: "),
        ("no_record = 'yes'\n", "no_record = 'yes': expected true or false (a flag)"),
        ("strategy = 'gradient'\n", "strategy = 'gradient': expected one of bo, ubo, random"),
        ("seed = [1, 2]\n", "seed = [1, 2]: expected a string or a number"),
        ("max_trials = \n", "not valid TOML"),
    ],
)
def test_a_bad_config_file_is_one_line_naming_the_file_and_the_key(
    tmp_path: Path, text: str, said: str
) -> None:
    (tmp_path / "bad.toml").write_text(text)
    out = run_graspbo("run", "--config", "bad.toml", cwd=tmp_path, timeout=60)
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1, out.stderr
    assert lines[0].startswith("graspbo run: error: --config bad.toml: "), lines
    assert said in lines[0], lines
    assert not (tmp_path / "runs").exists()  # nothing started


@pytest.mark.parametrize("path", ["/dev/zero", "."])
def test_a_config_that_is_no_regular_file_is_refused_unread(tmp_path: Path, path: str) -> None:
    out = run_graspbo("run", "--config", path, cwd=tmp_path, timeout=60)
    assert out.returncode == 2
    (line,) = out.stderr.strip().splitlines()
    assert line.startswith(f"graspbo run: error: --config {path} is ")
    assert line.endswith(": expected a TOML file")
