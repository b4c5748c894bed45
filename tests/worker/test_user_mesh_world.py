"""A user's mesh in the simulator: its collision body, its cheap bound, its grasps."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import trimesh
from graspbo_common.mesh_object import load_mesh_file
from graspbo_common.objects import grasp_space
from graspbo_worker import closure
from graspbo_worker.simulator import GraspSimulator
from graspbo_worker.world import MAX_HULL_VERTICES, _bounding_polytope
from scipy.spatial import ConvexHull


@pytest.fixture(scope="module")
def simulator() -> GraspSimulator:
    with GraspSimulator() as sim:
        yield sim


def _mesh(tmp_path: Path, mesh: trimesh.Trimesh, name: str):  # type: ignore[no-untyped-def]
    path = tmp_path / f"{name}.stl"
    mesh.export(path)
    return load_mesh_file(path).mesh


def test_the_bounding_polytope_holds_the_mesh_and_hugs_it() -> None:
    ellipsoid = trimesh.creation.icosphere(subdivisions=5, radius=0.03)
    ellipsoid.apply_scale([1.0, 0.7, 1.4])
    v = np.asarray(ellipsoid.vertices)
    corners = _bounding_polytope(v[ConvexHull(v).vertices])
    planes = ConvexHull(corners).equations  # a x + b <= 0 inside
    assert (v @ planes[:, :3].T + planes[:, 3]).max() <= 1e-12  # every vertex inside
    assert len(corners) < MAX_HULL_VERTICES < len(ConvexHull(v).vertices)
    # No corner is farther than ~2 mm from the surface it bounds (a 0.04 m ellipsoid).
    assert np.linalg.norm(corners / [0.03, 0.021, 0.042], axis=1).max() < 1.06


def test_a_dense_mesh_gets_a_cheap_bound_and_a_built_in_object_does_not(
    tmp_path: Path, simulator: GraspSimulator
) -> None:
    dense = _mesh(tmp_path, trimesh.creation.icosphere(subdivisions=5, radius=0.03), "ball")
    model = simulator._ensure_world().object(dense)
    assert model.convex and model.bound_body is not None and model.obstacle == model.hull_body
    mug = simulator._ensure_world().object("mug")
    assert mug.bound_body is None and mug.bound == mug.hull_body and mug.obstacle == mug.body
    # A fine mesh's probes look less far and grow their radius slower; the catalogue's not.
    assert model.radii.max_m < mug.radii.max_m == closure.QUERY_RADIUS_M
    assert model.radii.min_m < mug.radii.min_m == closure.MIN_QUERY_RADIUS_M
    assert model.radii.growth < mug.radii.growth == closure.RADIUS_GROWTH


def test_a_mesh_ball_grasps_like_the_built_in_sphere(tmp_path: Path, simulator: GraspSimulator):
    # The same 30 mm sphere, once as the catalogue's exact primitive (one contact point per
    # touching link) and once as a user's 20 480-triangle mesh (a patch of points per link):
    # the closings agree on force closure nearly everywhere on a grid over the 2-D space.
    ball = _mesh(tmp_path, trimesh.creation.icosphere(subdivisions=5, radius=0.03), "ball")
    agree = [
        simulator.evaluate("sphere", p).force_closure == simulator.evaluate(ball, p).force_closure
        for d in np.linspace(0.0, 0.1, 6)
        for o in np.linspace(-0.03, 0.03, 5)
        for p in [{"distance_m": float(d), "offset_m": float(o)}]
    ]
    assert np.mean(agree) >= 0.85
    assert simulator.evaluate(ball, {"distance_m": 0.0, "offset_m": 0.0}).object_name == "ball"


def test_a_standing_ring_is_held_against_the_palm_and_missed_beyond_reach(
    tmp_path: Path, simulator: GraspSimulator
) -> None:
    ring = trimesh.creation.torus(major_radius=0.03, minor_radius=0.011)
    ring.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1.0, 0.0, 0.0]))
    torus = _mesh(tmp_path, ring, "ring")
    held = simulator.evaluate(torus, {"distance_m": 0.0, "offset_m": 0.0})
    assert held.force_closure and held.quality > 0.1 and "palm" in {c.link for c in held.contacts}
    far = grasp_space(torus, 2)["distance_m"].high
    missed = simulator.evaluate(torus, {"distance_m": far, "offset_m": 0.0})
    assert missed.n_contacts == 0 and missed.quality < 0.0
