"""Issue 30's probe of the command line: values that used to fork thousands of processes,
overflow a timer, allocate tens of GiB or slip through as NaN are one line naming the
option, exit status 2, and nothing created. The real ``graspbo`` command."""

from __future__ import annotations

import math
import os
import subprocess
import time
from pathlib import Path

import pytest
from support import run_graspbo

CAP = 4 * (os.cpu_count() or 1)  # worker processes: four per core
MESH = ["--object", "mug"]


def one_error_line(out: subprocess.CompletedProcess[str], command: str) -> str:
    assert out.returncode == 2, out.stderr
    assert "Traceback" not in out.stderr
    lines = out.stderr.splitlines()
    assert len(lines) == 1, out.stderr
    assert lines[0].startswith(f"graspbo {command}: error: ")
    return lines[0]


SCAN = [*MESH, "--out", "x.npz"]

# (command, the arguments before the bad one, the bad option, its value, what the line says)
REFUSED = [
    # H1: a fork bomb (scan) or a BlockingIOError traceback (run).
    ("scan", SCAN, "--workers", "1000000", f"expected an integer from 1 to {CAP}"),
    ("run", ["--objective", "branin"], "--workers", "1000000", "4 per core"),
    # T1: a ValueError traceback after the run folder existed.
    ("run", ["--objective", "branin"], "--trial-timeout", "1e300", "in (0, 86400] s"),
    ("optimizer", ["--objective", "branin"], "--wait-for-workers", "1e300", "(0, 86400]"),
    ("worker", [], "--asset-timeout", "1e300", "in (0, 86400] s"),
    # H3: NaN link poses a few seconds later, and a healthy worker benched.
    ("run", [], "--noise-position-m", "1e300", "in [0, 1] m"),
    ("run", [], "--noise-rotation-rad", "7", f"in [0, {math.pi:g}] rad"),
    ("run", [], "--noise-output", "1e300", "in [0, 10]"),
    ("evaluate", MESH, "--noise-position-m", "1e300", "in [0, 1] m"),
    ("scan", SCAN, "--noise-rotation-rad", "1e300", "rad"),
    # S4: a NaN margin made every EI NaN.
    ("run", ["--objective", "branin"], "--xi", "nan", "expected paper, per_point or a finite"),
    ("optimize", ["--objective", "branin"], "--xi", "inf", "expected paper, per_point or a"),
    ("optimize", ["--objective", "branin"], "--xi", "lots", "in [0, 1000], got 'lots'"),
    ("optimize", ["--objective", "branin"], "--trial-timeout", "0", "in (0, 86400] s"),
    # S5: no upper bound: a length scale, a noise variance or a kappa of 1e300 broke the GP or
    # the sigma points far from the option; a lease of 1e14 ms never notices a dead worker.
    ("optimize", ["--objective", "branin"], "--ubo-kappa", "1e300", "in [-100, 100]"),
    ("optimize", ["--objective", "branin"], "--lengthscale", "1e300", "in (0, 1000]"),
    ("optimize", ["--objective", "branin"], "--noise-variance", "1e300", "in (0, 1000]"),
    ("worker", [], "--lease-ms", "100000000000000", "expected an integer from 100 to 60000"),
    # T7: a ValueError traceback from logging.
    ("worker", [], "--log-level", "LOUD", "expected one of DEBUG, INFO, WARNING"),
]


@pytest.mark.parametrize(("command", "before", "flag", "value", "says"), REFUSED)
def test_an_absurd_value_is_one_line_naming_the_option_with_its_range(
    tmp_path: Path, command: str, before: list[str], flag: str, value: str, says: str
) -> None:
    started = time.monotonic()
    out = run_graspbo(command, *before, flag, value, cwd=tmp_path, timeout=60)
    line = one_error_line(out, command)
    assert f"argument {flag}: " in line and says in line, line
    assert time.monotonic() - started < 30
    assert not list(tmp_path.iterdir())  # nothing created


@pytest.mark.parametrize(
    ("command", "flag", "says"),
    [
        ("run", "--workers", "(default 2; at most 4 per core)"),
        ("run", "--trial-timeout", "(in (0, 86400] s)"),
        ("run", "--noise-position-m", "(in [0, 1] m)"),
        ("optimize", "--xi", "fixed number in [0, 1000]"),
        ("scan", "--workers", "at most 4 per core"),
        ("optimize", "--lengthscale", "(in (0, 1000])"),
        ("optimize", "--ubo-kappa", "(in [-100, 100])"),
    ],
)
def test_the_range_an_option_refuses_is_in_its_help(command: str, flag: str, says: str) -> None:
    out = run_graspbo(command, "--help", timeout=60)
    assert out.returncode == 0, out.stderr
    text = " ".join(out.stdout.split())
    assert flag in text and says in text


@pytest.mark.parametrize(
    ("args", "says"),
    [
        (["--lengthscale-prior", "1e300,1"], "expected MEDIAN in (0, 1000] and SD in (0, 100]"),
        (["--noise-prior", "0.1,1e300"], "expected MEDIAN in (0, 1000] and SD in (0, 100]"),
        (
            ["--strategy", "ubo", "--input-noise", "1e300,1"],
            "input noise 1e+300 on x1 is wider than its whole range (15)",
        ),
    ],
)
def test_an_absurd_prior_or_input_noise_is_one_line(
    tmp_path: Path, args: list[str], says: str
) -> None:
    out = run_graspbo("optimize", "--objective", "branin", *args, cwd=tmp_path, timeout=60)
    assert says in one_error_line(out, "optimize")
    assert not list(tmp_path.iterdir())


def test_a_scan_grid_too_large_is_refused_with_its_size_before_any_array(tmp_path: Path) -> None:
    # T5: NumPy was asked for 74.5 GiB of coordinates and failed with a traceback.
    started = time.monotonic()
    out = run_graspbo("scan", *SCAN, "--grid", "100000", cwd=tmp_path, timeout=60)
    line = one_error_line(out, "scan")
    assert "--grid 100000 in 2-D is 10,000,000,000 grasps (about 894.1 GiB" in line, line
    assert "expected at most 4,194,304 (--grid 2048 in 2-D)" in line
    assert time.monotonic() - started < 30
    assert not list(tmp_path.iterdir())


def test_a_mesh_file_that_is_a_device_is_not_called_empty(tmp_path: Path) -> None:
    # C9: /dev/zero's size is 0: "is empty" sent the user looking for a file with no bytes.
    out = run_graspbo(
        "evaluate", "--object-file", "/dev/zero", "--set", "distance_m=0", cwd=tmp_path
    )
    line = one_error_line(out, "evaluate")
    assert "mesh file /dev/zero is not a regular file: expected a file (.obj" in line, line
    assert not list(tmp_path.iterdir())


def test_resume_of_a_folder_that_is_not_a_run_leaves_no_lock_in_it(tmp_path: Path) -> None:
    # C2: the lock was taken (and its file created) before the journal was looked for.
    (tmp_path / "photos").mkdir()
    (tmp_path / "photos" / "cat.jpg").write_bytes(b"\xff\xd8")
    out = run_graspbo("run", "--resume", "photos", cwd=tmp_path)
    line = one_error_line(out, "run")
    assert line.endswith("--resume photos: not a run (it has no trials.jsonl): expected "
                         "runs/<run-id>")  # fmt: skip
    assert sorted(p.name for p in (tmp_path / "photos").iterdir()) == ["cat.jpg"]


def test_a_refused_ubo_run_does_not_create_its_out_folder(tmp_path: Path) -> None:
    # C2: UBO's missing input noise was found by the optimiser, after --out was made.
    out = run_graspbo("run", "--objective", "branin", "--strategy", "ubo", "--out", "o",
                      cwd=tmp_path)  # fmt: skip
    assert "--strategy ubo needs the input noise" in one_error_line(out, "run")
    assert not list(tmp_path.iterdir())


# S10: options that were taken and then ignored: each is now a one-line error, nothing made.
IGNORED = [
    ("evaluate", ["--object", "sphere", "--set", "distance_m=0.01", "--set", "distance_m=0.02"],
     "--set distance_m is given twice: give each parameter once"),
    ("run", ["--space", "space.toml", "--max-trials", "1"],
     "--space space.toml: the grasp objective's space comes from --object and --dims"),
    ("run", ["--resume", "runs/r1", "--out", "elsewhere"],
     "--out elsewhere: a resumed run stays in its own folder (runs/r1); leave --out out"),
    ("worker", ["--allow", "no_such_module_here:f"],
     "--allow 'no_such_module_here:f': objective module 'no_such_module_here' does not import"),
    ("worker", ["--allow", "json.dumps"], "--allow 'json.dumps': expected MODULE:FUNCTION"),
]  # fmt: skip


@pytest.mark.parametrize(("command", "args", "says"), IGNORED)
def test_an_option_that_would_be_ignored_is_refused(
    tmp_path: Path, command: str, args: list[str], says: str
) -> None:
    (tmp_path / "space.toml").write_text('[[parameter]]\nname = "x"\nlow = 0\nhigh = 1\n')
    before = sorted(p.name for p in tmp_path.iterdir())
    out = run_graspbo(command, *args, cwd=tmp_path, timeout=60)
    line = one_error_line(out, command)
    assert says in line, line
    assert sorted(p.name for p in tmp_path.iterdir()) == before
