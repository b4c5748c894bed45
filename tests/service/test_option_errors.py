"""A bad value on the command line is one line naming it and exit status 2, checked before
anything is started or computed: the real ``graspbo`` command."""

from __future__ import annotations

import contextlib
import os
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from support import GRASPBO, run_graspbo

from graspbo.launch import free_port

BAD_NUMBERS = [
    ("run", "--seed", "-1"),
    ("run", "--seed", "1.5"),
    ("run", "--lengthscale", "0"),
    ("run", "--lengthscale", "-1"),
    ("run", "--lengthscale", "nan"),
    ("run", "--noise-variance", "-1"),
    ("run", "--trial-timeout", "-1"),
    ("run", "--trial-timeout", "0"),
    ("run", "--max-attempts", "0"),
    ("run", "--max-trials", "0"),
    ("run", "--wait-for-workers", "-3"),
    ("run", "--noise-position-m", "inf"),
    ("run", "--noise-rotation-rad", "-0.1"),
    ("run", "--noise-output", "nan"),
    ("run", "--n-initial", "0"),
    ("run", "--refit-every", "0"),
    ("run", "--stop-ei", "-1"),
    ("run", "--stop-patience", "0"),
    ("run", "--record-every", "0"),
    ("run", "--workers", "0"),
    ("run", "--port", "70000"),
    ("optimizer", "--seed", "-1"),
    ("optimizer", "--max-attempts", "0"),
    ("optimize", "--trials", "0"),
    ("optimize", "--lengthscale", "0"),
    ("evaluate", "--seed", "-2"),
    ("evaluate", "--noise-position-m", "-1"),
    ("scan", "--grid", "1"),
    ("scan", "--workers", "0"),
    ("worker", "--lease-ms", "0"),
]
REQUIRED = {
    "optimize": ["--objective", "branin"],
    "evaluate": ["--object", "mug"],
    "scan": ["--object", "mug", "--out", "x.npz"],
}


def one_error_line(out: subprocess.CompletedProcess[str], command: str) -> str:
    assert out.returncode == 2, out.stderr
    assert "Traceback" not in out.stderr
    lines = out.stderr.splitlines()
    assert len(lines) == 1, out.stderr
    assert lines[0].startswith(f"graspbo {command}: error: ")
    return lines[0]


@pytest.mark.parametrize(("command", "flag", "value"), BAD_NUMBERS)
def test_a_number_out_of_range_is_one_line_naming_the_option(
    tmp_path: Path, command: str, flag: str, value: str
) -> None:
    # A value that got past the parser would fail later on the unknown objective instead.
    extra = REQUIRED.get(
        command, ["--objective", "no_such_objective"] if command != "worker" else []
    )
    out = run_graspbo(command, *extra, f"{flag}={value}", cwd=tmp_path, timeout=60)
    line = one_error_line(out, command)
    assert f"argument {flag}: expected " in line
    assert not list(tmp_path.iterdir())  # nothing created


@pytest.mark.parametrize(
    ("command", "flag"),
    [("router", "--listen"), ("worker", "--connect"), ("optimizer", "--connect")],
)
@pytest.mark.parametrize("endpoint", ["foo", "tcp:127.0.0.1:7447", "/tmp/x"])
def test_a_malformed_endpoint_is_one_line_naming_it(
    tmp_path: Path, command: str, flag: str, endpoint: str
) -> None:
    extra = ["--objective", "branin"] if command == "optimizer" else []
    out = run_graspbo(command, *extra, flag, endpoint, cwd=tmp_path, timeout=60)
    line = one_error_line(out, command)
    assert f"{flag} {endpoint!r} is not a Zenoh endpoint" in line


def test_out_that_is_a_file_and_a_space_that_is_a_directory(tmp_path: Path) -> None:
    (tmp_path / "plain").write_text("")
    out = run_graspbo("run", "--objective", "branin", "--out", "plain", cwd=tmp_path)
    assert one_error_line(out, "run").endswith("--out plain is a file: expected a folder")
    out = run_graspbo("optimize", "--objective", "branin", "--space", ".", cwd=tmp_path)
    assert one_error_line(out, "optimize").endswith(
        "space file . is a directory: expected a TOML file"
    )


@pytest.mark.parametrize("command", ["optimize", "optimizer", "run"])
def test_a_space_that_is_not_a_regular_file_is_refused_before_it_is_read(
    tmp_path: Path, command: str
) -> None:
    # /dev/zero never ends: read whole, it took every byte of memory (issue 30, S10).
    started = time.monotonic()
    out_folder = [] if command == "optimize" else ["--out", "o"]
    out = run_graspbo(
        command, "--objective", "branin", "--space", "/dev/zero", *out_folder, cwd=tmp_path,
        timeout=60,
    )  # fmt: skip
    assert one_error_line(out, command).endswith(
        "space file /dev/zero is not a regular file: expected a TOML file"
    )
    assert time.monotonic() - started < 30
    assert list(tmp_path.iterdir()) == []


def test_a_space_too_large_for_a_request_is_refused_naming_the_option(tmp_path: Path) -> None:
    (tmp_path / "wide.toml").write_text(
        "".join(f"[parameters.p{i}]\nlow = 0\nhigh = 1\n" for i in range(65))
    )
    out = run_graspbo("run", "--objective", "branin", "--space", "wide.toml", cwd=tmp_path)
    assert one_error_line(out, "run").endswith(
        "--space wide.toml: space has 65 parameters: expected at most 64"
    )
    assert sorted(p.name for p in tmp_path.iterdir()) == ["wide.toml"]


@pytest.fixture
def read_only_dir(tmp_path: Path) -> Iterator[Path]:
    """A read-only tmpfs: as root, chmod would not stop a write."""
    target = tmp_path / "ro"
    target.mkdir()
    mount = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "ro,size=1m", "tmpfs", str(target)],
        capture_output=True,
        text=True,
        check=False,
    )
    if mount.returncode != 0:
        pytest.skip(f"cannot mount a read-only tmpfs here: {mount.stderr.strip()}")
    try:
        yield target
    finally:
        subprocess.run(["umount", str(target)], check=False)


def test_out_on_a_read_only_file_system_is_one_line_before_anything_starts(
    read_only_dir: Path, tmp_path: Path
) -> None:
    started = time.monotonic()
    out = run_graspbo(
        "run", "--objective", "branin", "--out", str(read_only_dir), "--run-id", "r", cwd=tmp_path
    )
    line = one_error_line(out, "run")
    assert f"--out {read_only_dir} cannot be written: Read-only file system" in line
    assert time.monotonic() - started < 15  # no router, no workers were waited for


def test_scan_out_is_checked_before_the_scan_and_named_as_written(
    read_only_dir: Path, tmp_path: Path
) -> None:
    started = time.monotonic()
    out = run_graspbo("scan", "--object", "mug", "--grid", "101", "--out", str(read_only_dir / "m"))
    line = one_error_line(out, "scan")
    assert f"--out {read_only_dir}/m.npz cannot be written: Read-only file system" in line
    assert time.monotonic() - started < 15  # a 101 x 101 scan takes minutes here
    out = run_graspbo("scan", "--object", "mug", "--grid", "2", "--out", "plain.txt", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert out.stderr.rstrip().endswith("-> plain.txt.npz")
    assert (tmp_path / "plain.txt.npz").exists() and not (tmp_path / "plain.txt").exists()


def test_more_workers_than_cores_warns(tmp_path: Path) -> None:
    many = str((os.cpu_count() or 1) + 1)
    out = run_graspbo(
        "run", "--objective", "branin", "--workers", many, "--run-id", "a b", cwd=tmp_path
    )
    assert f"--workers {many} is more than the {os.cpu_count()} cores here" in out.stderr
    assert out.returncode == 2


def test_a_second_worker_with_a_taken_id_is_refused(tmp_path: Path) -> None:
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    procs = [
        subprocess.Popen(
            [GRASPBO, "router", "--listen", endpoint],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
    ]
    try:
        time.sleep(0.5)
        first = subprocess.Popen(
            [GRASPBO, "worker", "--connect", endpoint, "--id", "twin", "--no-warmup"],
            stderr=subprocess.PIPE,
            text=True,
        )
        procs.append(first)
        assert first.stderr is not None
        while "serving on" not in first.stderr.readline():
            assert first.poll() is None, "the first worker did not start"
        out = run_graspbo(
            "worker", "--connect", endpoint, "--id", "twin", "--no-warmup", timeout=60
        )
        line = one_error_line(out, "worker")
        assert "worker id 'twin' is already serving on this router" in line
        assert first.poll() is None  # the first one serves on
    finally:
        for p in reversed(procs):
            with contextlib.suppress(ProcessLookupError):
                p.terminate()
            p.wait(timeout=10)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (
            ("--hand", "robotiq"),
            "unknown hand 'robotiq': expected one of barrett, parallel",
        ),
        (
            ("--hand", "parallel", "--dims", "distance_m,spread_rad"),
            "grasp parameter 'spread_rad' does not apply to the parallel hand: expected some of "
            "distance_m, offset_m, lateral_m, azimuth_rad, elevation_rad, roll_rad",
        ),
        (
            ("--hand", "parallel", "--closure", "breakaway"),
            "closure 'breakaway' does not apply to the parallel hand: expected rigid",
        ),
    ],
)
@pytest.mark.parametrize("command", ["run", "optimizer"])
def test_a_hand_or_a_parameter_it_lacks_is_one_line_before_anything_starts(
    tmp_path: Path, command: str, args: tuple[str, ...], message: str
) -> None:
    started = time.monotonic()
    out = run_graspbo(command, "--object", "cuboid", *args, cwd=tmp_path, timeout=60)
    assert one_error_line(out, command).endswith(message)
    assert not list(tmp_path.iterdir())  # nothing created
    assert time.monotonic() - started < 15  # no router, no workers were waited for


def test_version_is_the_installed_packages() -> None:
    from importlib.metadata import version

    out = run_graspbo("--version", timeout=60)
    assert out.returncode == 0
    assert out.stdout.strip() == f"graspbo {version('graspbo')}"


def test_every_option_of_every_command_says_what_it_is() -> None:
    import argparse

    from graspbo.cli import build_parser

    parser = build_parser()
    (sub,) = (a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    missing = {
        f"graspbo {name} {a.option_strings[-1]}"
        for name, command in sub.choices.items()
        for a in command._actions
        if a.option_strings and not a.help
    }
    assert not missing, sorted(missing)
