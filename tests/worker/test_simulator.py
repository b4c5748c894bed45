"""Grasp trials in PyBullet: closure, quality ranking, noise, errors, and staying power."""

from __future__ import annotations

import json
import shutil
import statistics
import time
from pathlib import Path

import numpy as np
import pytest
from graspbo_common.errors import GraspboError
from graspbo_common.objects import UnknownObjectError, grasp_space
from graspbo_common.space import ParameterError
from graspbo_worker.assets_build import default_assets_dir
from graspbo_worker.quality import TOUCH_BOUND
from graspbo_worker.simulator import EvaluationError, GraspSimulator, PoseNoise
from graspbo_worker.world import AssetError
from kinematic import KinematicSimulator


@pytest.fixture(scope="module")
def sim() -> GraspSimulator:
    simulator = KinematicSimulator()
    yield simulator
    simulator.close()


def test_centred_sphere_fingertip_grasp_is_force_closure(sim: GraspSimulator) -> None:
    # Sphere centre 0.09 m in front of the palm: the three distal links close on its far side.
    outcome = sim.evaluate("sphere", {"distance_m": 0.06, "offset_m": 0.0})
    assert outcome.force_closure
    assert outcome.quality > 0
    assert not outcome.collision and outcome.backoff_m == 0.0
    assert {c.link for c in outcome.contacts} == {"f1_distal", "f2_distal", "f3_distal"}
    assert outcome.finger_stops == {"f1": "object", "f2": "object", "f3": "object"}
    # Contacts lie on the sphere (object frame, origin at its centre) with inward normals.
    for contact in outcome.contacts:
        p, n = np.array(contact.point_m), np.array(contact.normal)
        assert np.linalg.norm(p) == pytest.approx(0.03, abs=2e-4)
        assert n @ (-p / np.linalg.norm(p)) > 0.99


def test_out_of_reach_gives_no_contacts_and_a_slope(sim: GraspSimulator) -> None:
    space = grasp_space("sphere", 1)
    far = sim.evaluate("sphere", {"distance_m": space["distance_m"].high})
    farther_in = sim.evaluate("sphere", {"distance_m": space["distance_m"].high - 0.01})
    near = sim.evaluate("sphere", {"distance_m": 0.06})
    assert far.n_contacts == 0 and farther_in.n_contacts == 0 and not far.collision
    assert far.quality < -TOUCH_BOUND < near.quality
    assert far.gap_m > farther_in.gap_m > 0
    assert far.quality < farther_in.quality  # worse with the gap: a slope, not a plateau
    # Every finger closed to its limit (or to the hand, which it meets only at the limit).
    for f in ("f1", "f2", "f3"):
        assert far.joint_angles_rad[f"{f}_proximal"] > np.radians(135)
        assert far.finger_stops[f] in ("limit", "hand")


def test_rigid_coupling_holds_in_every_outcome(sim: GraspSimulator) -> None:
    rng = np.random.default_rng(5)
    for name in ("mug", "cuboid", "star_prism"):
        space = grasp_space(name, 2)
        for u in rng.random((30, 2)):
            joints = sim.evaluate(name, space.from_unit(u)).joint_angles_rad
            for f in ("f1", "f2", "f3"):
                q = joints[f"{f}_proximal"]
                assert joints[f"{f}_distal"] == pytest.approx(q / 3 + 0.8727, abs=1e-4)


def test_breakaway_closes_the_distal_past_the_coupling(sim: GraspSimulator) -> None:
    params = {"distance_m": 0.0, "offset_m": 0.0}
    rigid = sim.evaluate("cuboid", params)
    broken = sim.evaluate("cuboid", params, closure="breakaway")
    assert broken.closure == "breakaway" and rigid.closure == "rigid"
    # The proximal links touch the cuboid's sides and stop; their distal links keep closing.
    stopped = [f for f in ("f1", "f2", "f3") if "f" + f[1] + "_proximal" in
               {c.link for c in rigid.contacts}]  # fmt: skip
    assert stopped
    for f in stopped:
        q = broken.joint_angles_rad[f"{f}_proximal"]
        assert q == pytest.approx(rigid.joint_angles_rad[f"{f}_proximal"], abs=1e-6)
        assert broken.joint_angles_rad[f"{f}_distal"] > q / 3 + 0.8727 + 0.05


def test_sphere_is_symmetric_in_plus_and_minus_offset(sim: GraspSimulator) -> None:
    mirror = np.array([1.0, 1.0, -1.0])
    swap = {"f1": "f2", "f2": "f1", "f3": "f3", "pa": "pa"}
    for distance, offset in ((0.0, 0.01), (0.05, 0.02), (0.06, 0.005), (0.03, 0.05)):
        up = sim.evaluate("sphere", {"distance_m": distance, "offset_m": offset})
        down = sim.evaluate("sphere", {"distance_m": distance, "offset_m": -offset})
        # The closure is exactly mirror-symmetric: F1 and F2 swap, z flips.
        assert up.n_contacts == down.n_contacts
        mirrored = sorted(
            (swap[c.link[:2]] + c.link[2:], *np.round(np.array(c.point_m) * mirror, 5))
            for c in up.contacts
        )
        assert mirrored == sorted(
            (c.link, *np.round(np.array(c.point_m), 5)) for c in down.contacts
        )
        # The cone edges mirror with the contacts (horizontal first tangent), so the quality
        # agrees as closely as PyBullet's contacts do.
        assert up.quality == pytest.approx(down.quality, rel=0.0, abs=2e-6)
        assert up.force_closure == down.force_closure


def test_cuboid_and_rotated_cuboid_differ(sim: GraspSimulator) -> None:
    params = {"distance_m": 0.01, "offset_m": 0.0}
    straight = sim.evaluate("cuboid", params)
    rotated = sim.evaluate("rotated_cuboid", params)
    assert abs(straight.quality - rotated.quality) > 1e-3


def test_start_pose_in_collision_is_backed_off_along_the_approach(sim: GraspSimulator) -> None:
    # Shifted sideways, the flat open fingers (one link radius proud of the palm beyond its
    # edge) start inside the cylinder.
    params = {"distance_m": 0.0, "offset_m": 0.0, "lateral_m": 0.04}
    outcome = sim.evaluate("cylinder", params, closure="rigid", procedure="place")
    assert outcome.collision
    assert 0.005 < outcome.backoff_m < 0.02
    commanded = np.array(outcome.commanded_pose["position"])
    executed = np.array(outcome.executed_pose["position"])
    # Moved straight back along -approach (+x is the approach at zero azimuth).
    assert executed - commanded == pytest.approx([-outcome.backoff_m, 0, 0], abs=1e-9)
    # A real grasp is then made from the freed pose, and the hand never ends inside it.
    assert outcome.n_contacts > 0
    assert all(c.gap_m > -1e-4 for c in outcome.contacts)
    assert sim.evaluate("cylinder", params).backoff_m == outcome.backoff_m


def test_a_start_pose_that_cannot_be_freed_is_a_failed_evaluation(
    sim: GraspSimulator, monkeypatch: pytest.MonkeyPatch
) -> None:
    from graspbo_worker import simulator

    monkeypatch.setattr(simulator, "_DISTANCE_LIMIT_M", 0.002)
    params = {"distance_m": 0.0, "offset_m": 0.0, "lateral_m": 0.04}
    with pytest.raises(EvaluationError, match="cannot be completed: the start pose overlaps"):
        sim.evaluate("cylinder", params)
    monkeypatch.undo()
    assert sim.evaluate("cylinder", params).n_contacts > 0  # the simulator keeps serving


def test_unknown_closure_or_procedure_is_a_one_line_error(sim: GraspSimulator) -> None:
    with pytest.raises(GraspboError, match="unknown closure 'soft': expected one of rigid, "):
        sim.evaluate("mug", {"distance_m": 0.01}, closure="soft")
    with pytest.raises(GraspboError, match="unknown procedure 'fly': expected one of place, "):
        sim.evaluate("mug", {"distance_m": 0.01}, procedure="fly")


def test_same_seed_gives_the_same_noisy_value_and_keeps_the_noise_free_one(
    sim: GraspSimulator,
) -> None:
    params = {"distance_m": 0.012, "offset_m": 0.005}
    noise = PoseNoise(position_sigma_m=0.002, rotation_sigma_rad=0.02, output_sigma=0.01)
    a = sim.evaluate("mug", params, noise=noise, seed=11)
    b = sim.evaluate("mug", params, noise=noise, seed=11)
    c = sim.evaluate("mug", params, noise=noise, seed=12)
    clean = sim.evaluate("mug", params)
    assert a.quality == b.quality
    assert a.quality != c.quality
    assert a.quality_noise_free == pytest.approx(clean.quality, abs=1e-12)
    assert clean.quality_noise_free is None
    assert a.executed_pose != a.commanded_pose
    assert a.commanded_pose == clean.commanded_pose


def test_outcome_is_plain_json(sim: GraspSimulator) -> None:
    outcome = sim.evaluate("star_prism", {"distance_m": 0.005, "offset_m": 0.0})
    data = json.loads(json.dumps(outcome.to_dict()))
    assert data["quality"] == outcome.quality
    assert len(data["contacts"]) == outcome.n_contacts
    assert set(data["link_poses"]) == set(data["link_geometry"])
    assert data["link_geometry"]["f1_knuckle"]["shape"] == "box"
    assert data["procedure"] == "place" and data["closure"] == "rigid"
    assert data["link_geometry"]["f1_proximal"]["shape"] == "capsule"
    assert len(data["executed_pose"]["quaternion_xyzw"]) == 4


def test_one_simulator_serves_many_objects_without_reloading(sim: GraspSimulator) -> None:
    first = sim.evaluate("cylinder", {"distance_m": 0.01, "offset_m": 0.0})
    sim.evaluate("mug", {"distance_m": 0.01, "offset_m": 0.0})
    again = sim.evaluate("cylinder", {"distance_m": 0.01, "offset_m": 0.0})
    assert again.quality == first.quality


def test_unknown_object_and_out_of_bounds_parameters_are_clear_errors(
    sim: GraspSimulator,
) -> None:
    with pytest.raises(UnknownObjectError, match="unknown object 'cup': expected one of sphere"):
        sim.evaluate("cup", {"distance_m": 0.01})
    with pytest.raises(ParameterError, match=r"'distance_m'=0.5 m is outside its bounds"):
        sim.evaluate("mug", {"distance_m": 0.5})
    with pytest.raises(ParameterError, match="unknown grasp parameter 'twist'"):
        sim.evaluate("mug", {"distance_m": 0.01, "twist": 1.0})


def test_broken_mesh_file_names_the_file_and_what_is_expected(tmp_path: Path) -> None:
    assets = tmp_path / "assets"
    shutil.copytree(default_assets_dir(), assets)
    broken = assets / "objects" / "mug.obj"
    broken.write_text("v 0 0 0\nthis is not a mesh\n")
    with GraspSimulator(assets) as simulator:
        with pytest.raises(AssetError, match=r"mug\.obj, line 2: .* expected a triangle mesh"):
            simulator.evaluate("mug", {"distance_m": 0.01})
        # The other objects still work.
        assert simulator.evaluate("sphere", {"distance_m": 0.06}).force_closure
    broken.write_text((default_assets_dir() / "objects" / "mug.obj").read_text() + "v 1 2 3\n")
    with (
        GraspSimulator(assets) as simulator,
        pytest.raises(AssetError, match="does not match the manifest"),
    ):
        simulator.evaluate("mug", {"distance_m": 0.01})
    assert issubclass(AssetError, GraspboError)


def test_dead_physics_server_is_an_evaluation_error_and_the_next_call_works() -> None:
    import pybullet as pb

    with GraspSimulator() as simulator:
        before = simulator.evaluate("cuboid", {"distance_m": 0.01})
        world = simulator._world
        assert world is not None
        # The server dies between two calls, then in the middle of one.
        pb.disconnect(world.client)
        assert simulator.evaluate("cuboid", {"distance_m": 0.01}).quality == before.quality
        real = pb.getClosestPoints
        calls = {"n": 0}

        def dying(*args, **kwargs):
            calls["n"] += 1
            if calls["n"] == 3:
                pb.disconnect(kwargs["physicsClientId"])
            return real(*args, **kwargs)

        pb.getClosestPoints = dying
        try:
            with pytest.raises(EvaluationError, match="PyBullet failed while evaluating cuboid"):
                simulator.evaluate("cuboid", {"distance_m": 0.01})
        finally:
            pb.getClosestPoints = real
        assert simulator.evaluate("cuboid", {"distance_m": 0.01}).quality == before.quality


def _rss_bytes() -> int:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) * 1024
    raise RuntimeError("no VmRSS")


@pytest.mark.parametrize(("physics", "n"), [("kinematic", 1000), ("dynamic", 300)])
def test_many_evaluations_neither_leak_nor_slow_down(
    sim: GraspSimulator, physics: str, n: int
) -> None:
    # The dynamic closing makes a fresh world (hand, object, its convex parts) every time.
    rng = np.random.default_rng(0)
    names = ["sphere", "cuboid", "star_prism", "mug"]
    spaces = {o: grasp_space(o, 2) for o in names}
    for o in names:  # warm up: load every object once
        sim.evaluate(o, spaces[o].from_unit([0.1, 0.5]), physics=physics)
    rss_start = _rss_bytes()
    times, failed = [], 0
    for k in range(n):
        name = names[k % len(names)]
        params = spaces[name].from_unit(rng.random(2))
        start = time.perf_counter()
        try:
            sim.evaluate(name, params, physics=physics)
        except EvaluationError:  # a dynamic closing that did not come to rest
            failed += 1
        times.append(time.perf_counter() - start)
    growth = _rss_bytes() - rss_start
    assert growth < 20 * 2**20, f"RSS grew by {growth / 2**20:.1f} MiB over {n} evaluations"
    assert failed <= n // 20
    tenth = n // 10
    first, last = statistics.median(times[:tenth]), statistics.median(times[-tenth:])
    assert last < 2.0 * first + 1e-3, f"median went from {first * 1e3:.2f} to {last * 1e3:.2f} ms"
