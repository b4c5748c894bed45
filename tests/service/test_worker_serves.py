"""Workers say what they serve: a worker imports its --allow entries at start, and an optimiser
sends trials only to workers that serve its objective, or stops in one line."""

from __future__ import annotations

import contextlib
import json
import os
import subprocess
import textwrap
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from support import GRASPBO, run_graspbo

from graspbo.launch import free_port

ROBOT = textwrap.dedent(
    """
    from graspbo_worker.evaluator import TrialEvaluator

    def quality(params):
        return -abs(params["a"] - 0.3)

    class Robot(TrialEvaluator):
        pass

    NOT_AN_EVALUATOR = dict
    """
)
SPACE = '[[parameters]]\nname = "a"\nlow = 0.0\nhigh = 1.0\n'


@pytest.fixture
def robot_dir(tmp_path: Path) -> Path:
    (tmp_path / "robot.py").write_text(ROBOT)
    (tmp_path / "broken.py").write_text("import no_such_driver\n")
    return tmp_path


@pytest.mark.parametrize(
    ("option", "said"),
    [
        (["--allow", "robto:quality"], "--allow 'robto:quality': objective module 'robto' does "
         "not import: ModuleNotFoundError: No module named 'robto'"),
        (["--allow", "broken:f"], "--allow 'broken:f': objective module 'broken' does not "
         "import: ModuleNotFoundError: No module named 'no_such_driver'"),
        (["--allow", "robot:nothing"], "--allow 'robot:nothing': robot has no function "
         "'nothing'"),
        (["--evaluator", "robot:NOT_AN_EVALUATOR"], "--evaluator 'robot:NOT_AN_EVALUATOR' is a "
         "type, not a subclass of graspbo_worker.evaluator.TrialEvaluator"),
    ],
)  # fmt: skip
def test_a_worker_that_cannot_serve_what_it_is_given_says_so_at_start(
    robot_dir: Path, option: list[str], said: str
) -> None:
    out = run_graspbo(
        "worker", "--connect", f"tcp/127.0.0.1:{free_port()}", *option, cwd=robot_dir, timeout=60
    )
    assert out.returncode == 2
    assert out.stderr.strip().splitlines() == [f"graspbo worker: error: {said}"]


def _start(argv: list[str], cwd: Path, log: Path) -> subprocess.Popen[bytes]:
    with log.open("ab") as out:
        return subprocess.Popen(
            [GRASPBO, *argv], cwd=cwd, stdout=out, stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL, env={**os.environ},
        )  # fmt: skip


def _wait_for(log: Path, text: str, timeout: float = 60) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and text not in log.read_text(errors="replace"):
        time.sleep(0.1)
    assert text in log.read_text(errors="replace"), log.read_text(errors="replace")


@contextlib.contextmanager
def serving(
    worker: list[str], cwd: Path, logs: Path
) -> Iterator[tuple[str, subprocess.Popen[bytes]]]:
    """A router on a free loopback port and ``graspbo worker --connect it *worker`` once it
    serves; both stopped at the end. Yields the endpoint and the worker."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    procs = [_start(["router", "--listen", endpoint], cwd, logs / "router.log")]
    try:
        time.sleep(0.5)
        procs.append(_start(["worker", "--connect", endpoint, *worker], cwd, logs / "worker.log"))
        _wait_for(logs / "worker.log", "serving on")
        yield endpoint, procs[-1]
    finally:
        for proc in reversed(procs):
            proc.terminate()
            proc.wait(timeout=15)


def test_an_optimiser_sends_nothing_to_workers_that_do_not_serve_its_objective(
    robot_dir: Path, tmp_path: Path
) -> None:
    elsewhere = tmp_path / "optimiser-host"  # `robot` does not import from here
    elsewhere.mkdir()
    (elsewhere / "space.toml").write_text(SPACE)
    worker = ["--id", "robot-1", "--allow", "robot:quality"]
    with serving(worker, robot_dir, tmp_path) as (endpoint, _):
        wrong = run_graspbo(
            "optimizer", "--connect", endpoint, "--objective", "robot:other", "--space",
            "space.toml", "--wait-for-workers", "3", "--max-trials", "5", "--no-record",
            "--quiet", "--out", "runs", cwd=elsewhere, timeout=60,
        )  # fmt: skip
        right = run_graspbo(
            "optimizer", "--connect", endpoint, "--objective", "robot:quality", "--space",
            "space.toml", "--max-trials", "6", "--no-record", "--quiet", "--json", "--out",
            "runs", cwd=elsewhere, timeout=120,
        )  # fmt: skip
    assert wrong.returncode == 2, wrong.stderr
    assert wrong.stderr.strip().splitlines()[-1] == (
        "graspbo optimizer: error: no worker that serves robot:other joined within 3 s: the "
        "live worker serves branin, grasp, hartmann3, hartmann6, robot:quality, "
        "six_hump_camel; start one with `graspbo worker --allow robot:other`"
    )
    journals = list((elsewhere / "runs").glob("*/trials.jsonl"))
    issued = [
        r for j in journals for r in map(json.loads, j.read_text().splitlines())
        if r["event"] == "issued" and "robot-other" in str(j)
    ]  # fmt: skip
    assert issued == []  # nothing spent
    assert right.returncode == 0, right.stderr
    assert json.loads(right.stdout)["counts"]["complete"] == 6


def test_a_worker_with_an_evaluator_serves_grasp_trials_with_it(
    robot_dir: Path, tmp_path: Path
) -> None:
    (robot_dir / "robot.py").write_text(
        ROBOT
        + textwrap.dedent(
            """
            from graspbo_worker.evaluator import Evaluation

            class Constant(TrialEvaluator):
                def serves(self):
                    return ("grasp",)

                def evaluate_grasp(self, spec, params, noise_seed):
                    return Evaluation(value=0.25 + params["distance_m"], seconds=0.0)
            """
        )
    )
    with serving(["--evaluator", "robot:Constant"], robot_dir, tmp_path) as (endpoint, worker):
        assert "pybullet" not in Path(f"/proc/{worker.pid}/maps").read_text()
        out = run_graspbo(
            "optimizer", "--connect", endpoint, "--object", "mug", "--dims", "2",
            "--max-trials", "4", "--no-record", "--quiet", "--json", "--report-executions",
            "0", "--out", str(tmp_path / "runs"), cwd=tmp_path, timeout=120,
        )  # fmt: skip
    assert out.returncode == 0, out.stderr
    summary = json.loads(out.stdout)
    best = summary["best"]
    assert best["value"] == pytest.approx(0.25 + best["params"]["distance_m"])
