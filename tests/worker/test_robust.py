"""The robust quality of a grasp: its quality over N executions with pose noise."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from graspbo_worker.dynamics import SimulationError
from graspbo_worker.pose import PoseNoise
from graspbo_worker.simulator import EvaluationError, GraspSimulator
from support import run_graspbo

PALM_ON_SPHERE = {"distance_m": 0.0, "offset_m": 0.0}
NOISE = PoseNoise(0.002, 0.02, 0.01)


@pytest.fixture(scope="module")
def sim() -> Iterator[GraspSimulator]:
    simulator = GraspSimulator()
    yield simulator
    simulator.close()


def test_the_same_seed_gives_the_same_robust_value(sim: GraspSimulator) -> None:
    a = sim.robust_quality("sphere", PALM_ON_SPHERE, NOISE, 24, seed=5)
    b = sim.robust_quality("sphere", PALM_ON_SPHERE, NOISE, 24, seed=5)
    c = sim.robust_quality("sphere", PALM_ON_SPHERE, NOISE, 24, seed=6)
    assert a == b
    assert a.mean != c.mean
    assert a.noise_free == c.noise_free  # the commanded grasp itself has no noise


def test_without_pose_error_every_execution_is_the_commanded_grasp(sim: GraspSimulator) -> None:
    # Output noise alone: the executions are the commanded grasp, so mean = p10 = noise-free.
    r = sim.robust_quality("mug", {"distance_m": 0.02, "offset_m": 0.01}, PoseNoise(0, 0, 0.5), 8)
    assert r.mean == pytest.approx(r.noise_free) and r.p10 == pytest.approx(r.noise_free)
    assert r.sd == pytest.approx(0.0, abs=1e-12)


def test_the_palm_contact_grasp_is_worth_less_when_executed(sim: GraspSimulator) -> None:
    # The kinematic grasper's palm-on-object grasp at distance 0 is the sphere's best
    # commanded one (the welded object's knife edge), but 2 mm of
    # pose error takes the palm off the object (or into it) about half the time.
    r = sim.robust_quality("sphere", PALM_ON_SPHERE, NOISE, 32, seed=0, physics="kinematic")
    assert r.p10 <= r.mean < r.noise_free
    assert 0.0 < r.force_closure_share < 1.0
    assert r.executions == 32 and r.seed == 0


def test_an_execution_that_does_not_come_to_rest_is_counted_not_scored(
    sim: GraspSimulator, monkeypatch: pytest.MonkeyPatch
) -> None:
    grasp = {"distance_m": 0.02, "offset_m": 0.0}
    trial = sim._trial
    calls: list[object] = []

    def every_third_fails(*args: object) -> object:
        if len(calls) % 3 == 2:  # call 0 is the commanded grasp: executions 2, 5 and 8 fail
            calls.append(None)
            raise SimulationError("the closing did not come to rest (injected)")
        calls.append(trial(*args))  # type: ignore[arg-type]
        return calls[-1]

    monkeypatch.setattr(sim, "_trial", every_third_fails)
    r = sim.robust_quality("sphere", grasp, NOISE, 8, seed=1, physics="dynamic")
    settled = [t for t in calls[1:] if t is not None]
    assert r.failed_executions == 3 and r.executions == 8 and len(settled) == 5
    assert r.mean == pytest.approx(np.mean([t.quality for t in settled]))  # type: ignore[attr-defined]
    closures = sum(bool(t.force_closure) for t in settled)  # type: ignore[attr-defined]
    assert r.force_closure_share == closures / 8  # a failed execution holds nothing


def test_every_execution_failing_is_an_error(
    sim: GraspSimulator, monkeypatch: pytest.MonkeyPatch
) -> None:
    trial = sim._trial
    calls = {"n": 0}

    def all_but_the_first_fail(*args: object) -> object:
        calls["n"] += 1
        if calls["n"] > 1:
            raise SimulationError("the closing did not come to rest (injected)")
        return trial(*args)  # type: ignore[arg-type]

    monkeypatch.setattr(sim, "_trial", all_but_the_first_fail)
    with pytest.raises(EvaluationError, match="did not come to rest"):
        sim.robust_quality("sphere", PALM_ON_SPHERE, NOISE, 4, physics="dynamic")


def test_robust_needs_at_least_one_execution(sim: GraspSimulator) -> None:
    with pytest.raises(EvaluationError, match="at least 1 execution"):
        sim.robust_quality("sphere", PALM_ON_SPHERE, NOISE, 0)


def test_evaluate_robust_on_the_command_line() -> None:
    args = ["evaluate", "--object", "mug", "--set", "distance_m=0.02", "--set", "offset_m=0.01"]
    noisy = [*args, "--noise-position-m", "0.002", "--seed", "3", "--json"]
    out = run_graspbo(*noisy, "--robust", "8", check=True)
    robust = json.loads(out.stdout)["robust"]
    assert set(robust) >= {"mean", "p10", "sd", "noise_free", "force_closure_share"}
    assert robust["executions"] == 8 and robust["seed"] == 3
    again = run_graspbo(*noisy, "--robust", "8", check=True)
    assert json.loads(again.stdout)["robust"] == robust
    for extra, message in [
        (["--robust", "4"], "--robust needs pose noise"),
        (["--robust", "0", "--noise-position-m", "0.002"], "expected an integer from 1 to 1024"),
        (["--robust", "4", "--noise-position-m", "-1"], "--noise-position-m"),
    ]:
        done = run_graspbo(*args, *extra)
        assert done.returncode == 2, done.stderr
        assert message in done.stderr and len(done.stderr.strip().splitlines()) == 1


def test_a_robust_scan_keeps_both_maps_and_draws_them_side_by_side(tmp_path: Path) -> None:
    out, png = tmp_path / "robust.npz", tmp_path / "robust.png"
    args = ["scan", "--object", "sphere", "--grid", "5", "--workers", "2", "--out", str(out)]
    args += ["--physics", "kinematic"]  # the welded object's knife edge, below
    noise = ["--robust", "4", "--noise-position-m", "0.002", "--noise-rotation-rad", "0.02"]
    run_graspbo(*args, *noise, "--png", str(png), check=True)
    data = dict(np.load(out))
    assert data["robust_mean"].shape == data["robust_p10"].shape == data["quality"].shape == (5, 5)
    assert np.all(data["robust_p10"] <= data["robust_mean"] + 1e-12)
    assert int(data["robust_executions"]) == 4 and float(data["robust_noise_position_m"]) == 0.002
    # The kinematic palm-contact column (distance 0) loses most under the noise.
    loss = data["quality"] - data["robust_mean"]
    assert loss[0].max() == pytest.approx(loss.max())
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    run_graspbo(*args, *noise, check=True)  # the same seed: the same maps
    again = np.load(out)
    assert np.array_equal(again["robust_mean"], data["robust_mean"])
    done = run_graspbo(*args, "--robust", "4")
    assert done.returncode == 2 and "--robust needs pose noise" in done.stderr
