"""examples/robot/, as its README says: a router, the robot's worker from a worker-only install,
and an optimiser that has the space file but not the robot's module. Real processes, a real
Zenoh router on loopback.

The README's three commands are read from its ``sh`` block and run with only these
substitutions: a free port for 7447, a fresh virtual environment in the test's folder for
``~/graspbo-worker`` (made with ``uv venv`` / ``uv pip install``, which install the same
packages from the cache CI already has, where pip would download 100 MB of PyBullet), and this
checkout's ``graspbo``.
"""

from __future__ import annotations

import json
import os
import re
import shlex
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
from support import GRASPBO

from graspbo.launch import free_port

REPO = Path(__file__).resolve().parents[2]
EXAMPLE = REPO / "examples" / "robot"


def readme_commands() -> list[str]:
    """The non-comment lines of the README's ``sh`` block, in order."""
    text = (EXAMPLE / "README.md").read_text()
    block = re.search(r"```sh\n(.*?)```", text, re.S)
    assert block is not None, "examples/robot/README.md has no sh block"
    return [x for x in block.group(1).splitlines() if x.strip() and not x.startswith("#")]


def _uv() -> list[str]:
    """uv as the test command found it (`uv run` sets UV), else the one on PATH or pip's."""
    found = os.environ.get("UV") or shutil.which("uv")
    return [found] if found else ["python3", "-m", "uv"]


def worker_only_install(venv: Path) -> None:
    uv = _uv()
    subprocess.run([*uv, "venv", "-q", "--python", sys.executable, str(venv)], check=True)
    subprocess.run(
        [*uv, "pip", "install", "-q", "--python", str(venv / "bin" / "python"),
         str(REPO / "common"), str(REPO / "services" / "worker")],
        check=True, cwd=REPO, timeout=600,
    )  # fmt: skip


@pytest.fixture(scope="module")
def worker_venv(tmp_path_factory: pytest.TempPathFactory) -> Path:
    venv = tmp_path_factory.mktemp("robot") / "graspbo-worker"
    worker_only_install(venv)
    return venv


def _popen(argv: list[str], cwd: Path, log: Path, env: dict[str, str]) -> subprocess.Popen[bytes]:
    with log.open("ab") as out:
        return subprocess.Popen(
            argv, cwd=cwd, env=env, stdout=out, stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL, start_new_session=True,
        )  # fmt: skip


def _wait_for(log: Path, text: str, proc: subprocess.Popen[bytes], timeout: float = 60) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if text in log.read_text(errors="replace"):
            return
        if proc.poll() is not None:
            break
        time.sleep(0.1)
    pytest.fail(f"never logged {text!r}:\n{log.read_text(errors='replace')}")


def _stop(procs: list[subprocess.Popen[bytes]]) -> None:
    for proc in reversed(procs):
        if proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(timeout=15)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()


def test_the_worker_only_install_has_the_worker_command_and_no_optimiser(
    worker_venv: Path,
) -> None:
    python = str(worker_venv / "bin" / "python")
    found = subprocess.run(
        [python, "-c", "import importlib.util as u; print(u.find_spec('graspbo_optimizer'))"],
        capture_output=True, text=True, check=True,
    )  # fmt: skip
    assert found.stdout.strip() == "None"
    helped = subprocess.run(
        [str(worker_venv / "bin" / "graspbo-worker"), "--help"],
        capture_output=True, text=True, check=True,
    )  # fmt: skip
    assert helped.stdout.startswith("usage: graspbo-worker")


def test_the_readme_runs_a_robot_for_20_trials(worker_venv: Path, tmp_path: Path) -> None:
    router_line, install_line, worker_line, optimizer_line = readme_commands()
    assert install_line.startswith("python3 -m venv ~/graspbo-worker && ")
    assert "pip install ./common ./services/worker" in install_line  # done by the fixture
    endpoint = f"tcp/127.0.0.1:{free_port()}"

    def argv(line: str) -> list[str]:
        words = shlex.split(line.replace("tcp/127.0.0.1:7447", endpoint))
        words = [w.replace("~/graspbo-worker", str(worker_venv)) for w in words]
        return [GRASPBO, *words[1:]] if words[0] == "graspbo" else words

    env = {**os.environ, "ROBOT_SECONDS": "0.05", "ROBOT_JAM_RATE": "0.1"}
    cd, sep, worker_command = worker_line.partition(" && ")
    assert cd == "cd examples/robot" and sep
    procs: list[subprocess.Popen[bytes]] = []
    try:
        procs.append(_popen(argv(router_line), REPO, tmp_path / "router.log", env))
        time.sleep(0.5)
        log = tmp_path / "worker.log"
        procs.append(_popen(argv(worker_command), EXAMPLE, log, env))
        _wait_for(log, "serving on", procs[-1])
        assert "pybullet" not in Path(f"/proc/{procs[-1].pid}/maps").read_text()
        # From the checkout's root: `robot` cannot be imported there.
        optimizer = [
            *argv(optimizer_line), "--json", "--quiet", "--no-record", "--out",
            str(tmp_path / "runs"),
        ]  # fmt: skip
        out = subprocess.run(
            optimizer, cwd=REPO, env=env, capture_output=True, text=True, timeout=300, check=False
        )
    finally:
        _stop(procs)
    assert out.returncode == 0, out.stderr + (tmp_path / "worker.log").read_text()
    summary = json.loads(out.stdout)
    counts = summary["counts"]
    assert counts["complete"] + counts["failed"] == 20 and counts["complete"] >= 15, counts
    assert summary["workers_seen"] == ["robot-1"]


def test_the_systemd_unit_runs_the_readmes_worker(worker_venv: Path, tmp_path: Path) -> None:
    unit = (EXAMPLE / "graspbo-robot-worker.service").read_text()
    fields = dict(
        line.split("=", 1) for line in unit.splitlines() if "=" in line and line[0] != "#"
    )
    assert fields["WorkingDirectory"] == "/opt/robot"
    command = shlex.split(fields["ExecStart"])
    assert command[0] == "/opt/graspbo-worker/bin/graspbo-worker"
    assert "--allow" in command and "robot:grasp_quality" in command
    assert "ProtectHome" not in unit  # the robot's code lives where WorkingDirectory says
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    command = [str(worker_venv / "bin" / "graspbo-worker")] + [
        endpoint if w.startswith("tcp/") else w for w in command[1:]
    ]
    procs = [
        _popen([GRASPBO, "router", "--listen", endpoint], REPO, tmp_path / "r.log", {**os.environ})
    ]
    try:
        time.sleep(0.5)
        log = tmp_path / "unit.log"
        procs.append(_popen(command, EXAMPLE, log, {**os.environ}))
        _wait_for(log, "serving on", procs[-1])
    finally:
        _stop(procs)
