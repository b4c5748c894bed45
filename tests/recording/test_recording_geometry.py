"""What the recording draws: hand primitives, friction cones, and the GP maps, pinned to the
worker's and the optimiser's own numbers."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from graspbo_common.space import Parameter, ParameterSpace
from graspbo_common.synthetic import SYNTHETIC
from graspbo_optimizer import grasp_scene
from graspbo_optimizer.model_maps import model_map, unit_grid
from graspbo_optimizer.optimizer import BOConfig, Optimizer
from graspbo_optimizer.recording import assets_dir, recording_path


def test_cone_edges_make_the_angle_atan_mu_with_the_normal() -> None:
    n = np.array([[0.0, 0.6, 0.8]])
    edges = grasp_scene.friction_cone_edges(n, 0.5)[0]
    cos = edges @ n[0] / np.linalg.norm(edges, axis=1)
    np.testing.assert_allclose(np.arccos(cos), math.atan(0.5), atol=1e-12)
    assert edges.shape == (grasp_scene.CONE_EDGES, 3)


def test_rpy_quaternion_is_urdfs_fixed_axis_rotation() -> None:
    roll, pitch, yaw = 0.3, -0.7, 2.1
    c, s = math.cos, math.sin
    Rx = np.array([[1, 0, 0], [0, c(roll), -s(roll)], [0, s(roll), c(roll)]])
    Ry = np.array([[c(pitch), 0, s(pitch)], [0, 1, 0], [-s(pitch), 0, c(pitch)]])
    Rz = np.array([[c(yaw), -s(yaw), 0], [s(yaw), c(yaw), 0], [0, 0, 1]])
    q = np.array(grasp_scene.rpy_to_quaternion(roll, pitch, yaw))
    np.testing.assert_allclose(grasp_scene.quaternion_to_matrix(q), Rz @ Ry @ Rx, atol=1e-12)


def test_quaternion_product_composes_rotations() -> None:
    a = np.array(grasp_scene.rpy_to_quaternion(0.2, 0.4, -1.0))
    b = np.array(grasp_scene.rpy_to_quaternion(-0.9, 0.1, 0.5))
    np.testing.assert_allclose(
        grasp_scene.quaternion_to_matrix(grasp_scene.quaternion_multiply(a, b)),
        grasp_scene.quaternion_to_matrix(a) @ grasp_scene.quaternion_to_matrix(b),
        atol=1e-12,
    )


def test_hand_urdf_gives_a_palm_box_a_wrist_and_six_finger_capsules() -> None:
    prims = grasp_scene.hand_primitives((assets_dir() / "hand" / "barrett_like.urdf").read_text())
    shapes = {p.link: p.shape for p in prims if p.shape == "capsule"}
    assert sorted(shapes) == sorted(f"f{i}_{k}" for i in (1, 2, 3) for k in ("proximal", "distal"))
    assert ("palm", "box") in {(p.link, p.shape) for p in prims}
    assert ("palm", "cylinder") in {(p.link, p.shape) for p in prims}


def test_drawn_capsules_touch_the_simulators_contacts() -> None:
    simulator = pytest.importorskip("graspbo_worker.simulator")
    prims = grasp_scene.hand_primitives((assets_dir() / "hand" / "barrett_like.urdf").read_text())
    with simulator.GraspSimulator() as sim:
        outcome = sim.evaluate("mug", {"distance_m": 0.0, "offset_m": 0.01})
    poses = {n: [*p["position"], *p["quaternion_xyzw"]] for n, p in outcome.link_poses.items()}
    capsules = grasp_scene.place_primitives(prims, poses, "capsule")
    touching = [c for c in outcome.contacts if c.link in capsules.links]
    assert len(touching) >= 3
    for contact in touching:
        i = capsules.links.index(contact.link)
        a = capsules.starts[i]
        axis = grasp_scene.quaternion_to_matrix(capsules.quaternions[i])[:, 2]
        p = np.array(contact.point_m)
        t = np.clip((p - a) @ axis, 0.0, capsules.sizes[i, 1])
        # A contact lies on the link's surface (within the simulator's touch distance).
        assert abs(np.linalg.norm(p - (a + t * axis)) - capsules.sizes[i, 0]) < 2e-3


def test_obj_parser_reads_the_object_meshes_with_outward_normals() -> None:
    text = (assets_dir() / "objects" / "sphere.obj").read_text()
    vertices, faces = grasp_scene.parse_obj(text)
    assert faces.max() < len(vertices)
    normals = grasp_scene.vertex_normals(vertices, faces)
    radial = vertices / np.linalg.norm(vertices, axis=1, keepdims=True)
    assert np.min(np.einsum("ij,ij->i", normals, radial)) > 0.99


def _proposal_beside_a_pending_trial(opt: Optimizer, n: int) -> tuple[Any, ...]:
    """``n`` Branin trials told, one more in flight, and the proposal made beside it; with
    the data the recorder would draw: (pending, proposed, proposal, X, y, y_mean, y_sd)."""
    objective = SYNTHETIC["branin"]
    for _ in range(n):
        trial = opt.ask()
        opt.tell(trial.trial, objective.function(trial.params))
    pending = opt.ask()  # in flight: the next proposal treats it as a believer
    proposed = opt.ask()
    proposal = opt.trials[proposed.trial].proposal
    assert proposal is not None and proposal.source == "ei"
    done = [r for r in opt.trials if r.state == "complete"]
    X = np.array([r.unit for r in done])
    y = np.array([r.value for r in done])
    _, y_mean, y_sd = opt.standardised()
    return pending, proposed, proposal, X, y, y_mean, y_sd


def test_model_map_ei_is_what_the_optimizer_maximised() -> None:
    objective = SYNTHETIC["branin"]
    opt = Optimizer(objective.space, "bo", 0, BOConfig(stop_ei=0.0))
    pending, proposed, proposal, X, y, y_mean, y_sd = _proposal_beside_a_pending_trial(opt, 6)
    grid = np.vstack([proposed.unit, unit_grid(2, 21)])
    maps = model_map(X, y, y_mean, y_sd, opt.hyperparameters, proposal.xi, grid, pending.unit[None])
    assert maps.ei[0] == pytest.approx(y_sd * proposal.max_ei, rel=1e-6)
    # DIRECT found (close to) the best point of the grid too.
    assert maps.ei[0] >= 0.9 * maps.ei.max()
    assert np.all(maps.sd >= 0)


def test_ubo_model_map_shows_the_unscented_ei_it_maximised_and_the_mean_it_reports_by() -> None:
    objective = SYNTHETIC["branin"]
    config = BOConfig(stop_ei=0.0, input_noise=(0.4, 0.3))
    opt = Optimizer(objective.space, "ubo", 0, config)
    pending, proposed, proposal, X, y, y_mean, y_sd = _proposal_beside_a_pending_trial(opt, 7)
    done = [r for r in opt.trials if r.state == "complete"]
    grid = np.vstack([proposed.unit, X])
    sigma = opt.sigma_points
    assert sigma is not None
    maps = model_map(
        X, y, y_mean, y_sd, opt.hyperparameters, proposal.xi, grid, pending.unit[None], sigma
    )
    assert maps.unscented_ei is not None and maps.unscented_mean is not None
    assert maps.unscented_ei[0] == pytest.approx(y_sd * proposal.max_ei, rel=1e-6)
    # The reported grasp is the sample with the best unscented mean on the map.
    reported = opt.incumbent()
    assert reported is not None
    best = int(np.argmax(maps.unscented_mean[1:]))
    assert done[best].trial == reported.trial
    # Without sigma points a map has no unscented layers.
    plain = model_map(X, y, y_mean, y_sd, opt.hyperparameters, proposal.xi, grid)
    assert plain.unscented_mean is None and plain.unscented_ei is None


def test_model_map_is_in_quality_units() -> None:
    space = ParameterSpace.of([Parameter("x", 0.0, 2.0)])
    opt = Optimizer(space, "bo", 1, BOConfig(stop_ei=0.0, fit_hyperparameters=False))
    for x in (0.2, 1.0, 1.7):
        trial = opt.add_trial({"x": x}, value=100.0 + 10.0 * x)
        assert trial.state == "complete"
    done = opt.trials
    X = np.array([r.unit for r in done])
    y = np.array([r.value for r in done])
    _, y_mean, y_sd = opt.standardised()
    maps = model_map(X, y, y_mean, y_sd, opt.hyperparameters, 0.0, X)
    # At the observations the mean is the data and the sd is about the noise.
    np.testing.assert_allclose(maps.mean, y, rtol=1e-3)
    assert np.all(maps.sd < 0.05 * y_sd)


def test_resumed_runs_get_the_next_free_recording_file(tmp_path: Path) -> None:
    assert recording_path(tmp_path).name == "recording.rrd"
    (tmp_path / "recording.rrd").touch()
    assert recording_path(tmp_path).name == "recording-2.rrd"
    (tmp_path / "recording-2.rrd").touch()
    assert recording_path(tmp_path).name == "recording-3.rrd"
