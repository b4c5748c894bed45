"""The hand model against the BarrettHand facts, and the generated object meshes."""

from __future__ import annotations

import filecmp
import math
from pathlib import Path

import numpy as np
import pytest
import trimesh
from graspbo_common.objects import OBJECT_NAMES, OBJECTS, REACH_M, grasp_space, object_bounds
from graspbo_worker.assets_build import build_all, default_assets_dir
from graspbo_worker.hands import barrett as hand
from graspbo_worker.world import World

ASSETS = default_assets_dir()


@pytest.fixture(scope="module")
def world() -> World:
    w = World(ASSETS)
    yield w
    w.close()


def _joint(world: World, name: str) -> tuple:
    import pybullet as pb

    return pb.getJointInfo(
        world.hand().body, world.hand().joint_index[name], physicsClientId=world.client
    )


def _link_position(world: World, link: str) -> np.ndarray:
    import pybullet as pb

    index = world.hand().link_index[link]
    state = pb.getLinkState(
        world.hand().body, index, computeForwardKinematics=True, physicsClientId=world.client
    )
    return np.array(state[4])


def _set(world: World, **joints: float) -> None:
    import pybullet as pb

    pb.resetBasePositionAndOrientation(
        world.hand().body, [0, 0, 0], [0, 0, 0, 1], physicsClientId=world.client
    )
    for name, index in world.hand().joint_index.items():
        if "base" not in name:
            value = joints.get(name, 0.0)
            pb.resetJointState(world.hand().body, index, value, physicsClientId=world.client)


def _direction(world: World, link: str) -> np.ndarray:
    """Unit vector along a capsule link (its local z) in the hand frame."""
    import pybullet as pb

    state = pb.getLinkState(
        world.hand().body,
        world.hand().link_index[link],
        computeForwardKinematics=True,
        physicsClientId=world.client,
    )
    return np.array(pb.getMatrixFromQuaternion(state[5])).reshape(3, 3)[:, 2]


def _tip(world: World, finger: str) -> np.ndarray:
    return _link_position(world, f"{finger}_distal") + hand.DISTAL_LENGTH_M * _direction(
        world, f"{finger}_distal"
    )


def _open(world: World, spread: float = 0.0, proximal: float = 0.0) -> None:
    joints = {"f1_spread": spread, "f2_spread": spread}
    for f in hand.FINGERS:
        joints[f"{f}_proximal"] = proximal
        joints[f"{f}_distal"] = hand.coupled_distal(proximal)
    _set(world, **joints)


def test_joint_ranges_match_openrave(world: World) -> None:
    # src/robots/barretthand.kinbody.xml: JF1-3 0..140 deg, mimic "JF 0.33333 0.8727".
    for f in hand.FINGERS:
        prox = _joint(world, f"{f}_proximal")
        assert (prox[8], prox[9]) == pytest.approx((0.0, math.radians(140)), abs=1e-6)
        distal = _joint(world, f"{f}_distal")
        assert distal[8] == pytest.approx(0.8727, abs=1e-6)
        assert distal[9] >= hand.coupled_distal(math.radians(140))
    for f in ("f1", "f2"):
        spread = _joint(world, f"{f}_spread")
        assert (spread[8], spread[9]) == pytest.approx((0.0, math.pi), abs=1e-6)
    assert "f3_spread" not in world.hand().joint_index  # F3 does not spread


@pytest.mark.parametrize("degrees", [0.0, 70.0, 140.0])
def test_rigid_coupling_is_openrave_mimic(degrees: float) -> None:
    q = math.radians(degrees)
    assert hand.coupled_distal(q) == pytest.approx(q / 3 + 0.8727, abs=1e-4)


def test_open_hand_is_flat_and_wide(world: World) -> None:
    _open(world)
    for f in hand.FINGERS:
        # The proximal link lies in the palm plane, pointing radially outward.
        direction = _direction(world, f"{f}_proximal")
        joint = _link_position(world, f"{f}_proximal")
        assert abs(direction[2]) < 1e-6
        assert joint[2] == pytest.approx(0.0, abs=1e-6)
        radial = joint[:2] / np.linalg.norm(joint[:2])
        assert direction[:2] @ radial > 0.85  # outward (F1/F2 sit 0.025 off the y axis)
        tip = _tip(world, f)
        assert np.linalg.norm(tip[:2]) >= 0.14
    # F1 and F2 at x = -/+0.025, y = -0.05; F3 at y = +0.05 (proximal joints).
    assert _link_position(world, "f1_proximal")[:2] == pytest.approx([-0.025, -0.05], abs=1e-6)
    assert _link_position(world, "f2_proximal")[:2] == pytest.approx([0.025, -0.05], abs=1e-6)
    assert _link_position(world, "f3_proximal")[:2] == pytest.approx([0.0, 0.05], abs=1e-6)


def test_at_ninety_degrees_the_proximal_links_point_along_the_approach(world: World) -> None:
    _open(world, proximal=math.pi / 2)
    for f in hand.FINGERS:
        assert _direction(world, f"{f}_proximal") == pytest.approx([0, 0, 1], abs=1e-6)
    # At 140 deg they lean 50 deg inward, towards the palm axis.
    _open(world, proximal=math.radians(140))
    for f in hand.FINGERS:
        d = _direction(world, f"{f}_proximal")
        joint = _link_position(world, f"{f}_proximal")
        assert math.degrees(math.acos(d[2])) == pytest.approx(50.0, abs=1e-4)
        assert d[:2] @ joint[:2] < 0


def test_link_lengths_and_palm_match_the_facts(world: World) -> None:
    for q in (0.0, 1.0, 2.4):
        _open(world, proximal=q)
        length = np.linalg.norm(
            _link_position(world, "f1_distal") - _link_position(world, "f1_proximal")
        )
        assert length == pytest.approx(0.07, abs=1e-6)
    assert 0.05 <= hand.DISTAL_LENGTH_M <= 0.055
    assert pytest.approx(0.05) == hand.KNUCKLE_OFFSET_M
    assert pytest.approx((0.076, 0.046, 0.012)) == hand.PALM_SIZE_M


def test_spread_turns_f1_and_f2_symmetrically_until_they_face_each_other(world: World) -> None:
    _open(world, spread=math.pi / 2)
    f1 = _link_position(world, "f1_proximal")
    f2 = _link_position(world, "f2_proximal")
    assert f1[:2] == pytest.approx([-0.075, 0.0], abs=1e-6)
    assert f2[:2] == pytest.approx([0.075, 0.0], abs=1e-6)
    # Closing moves F1 towards +x and F2 towards -x: they face each other.
    _open(world, spread=math.pi / 2, proximal=2.0)
    assert _link_position(world, "f1_distal")[0] > f1[0]
    assert _link_position(world, "f2_distal")[0] < f2[0]


def test_python_kinematics_match_the_urdf(world: World) -> None:
    rng = np.random.default_rng(3)
    for _ in range(20):
        spread, q = rng.uniform(0, math.pi), rng.uniform(0, 2.44)
        qd = rng.uniform(*hand.DISTAL_RANGE_RAD)
        joints = {"f1_spread": spread, "f2_spread": spread}
        for f in hand.FINGERS:
            joints[f"{f}_proximal"], joints[f"{f}_distal"] = q, qd
        _set(world, **joints)
        for f in hand.FINGERS:
            (a, b), (_, tip) = hand.finger_segments(f, spread, q, qd)
            assert _link_position(world, f"{f}_proximal") == pytest.approx(a, abs=1e-6)
            assert _link_position(world, f"{f}_distal") == pytest.approx(b, abs=1e-6)
            reach = hand.DISTAL_LENGTH_M - hand.DISTAL_RADIUS_M
            end = _link_position(world, f"{f}_distal") + reach * _direction(world, f"{f}_distal")
            assert end == pytest.approx(tip, abs=1e-6)


def test_link_hull_points_contain_the_collision_shapes(world: World) -> None:
    import pybullet as pb

    rng = np.random.default_rng(4)
    for _ in range(10):
        spread, q = rng.uniform(0, math.pi), rng.uniform(0, 2.44)
        joints = {"f1_spread": spread, "f2_spread": spread}
        for f in hand.FINGERS:
            joints[f"{f}_proximal"], joints[f"{f}_distal"] = q, hand.coupled_distal(q)
        _set(world, **joints)
        for link, index in world.hand().link_index.items():
            points, radius = hand.link_hull_points(link, spread, joints)
            lo = np.min(points, axis=0) - radius
            hi = np.max(points, axis=0) + radius
            aabb = np.array(pb.getAABB(world.hand().body, index, physicsClientId=world.client))
            if radius == 0.0:  # a box: PyBullet's AABB is the tight one (plus a small margin)
                assert aabb[0] == pytest.approx(lo, abs=2e-3), link
                assert aabb[1] == pytest.approx(hi, abs=2e-3), link
            else:  # a capsule: PyBullet boxes its oriented bounding box, a looser one
                assert np.all(aabb[0] <= lo + 1e-6) and np.all(hi - 1e-6 <= aabb[1]), link


def test_reach_bound_is_the_farthest_point_of_a_closing_finger() -> None:
    reach, at_rad, coupled = 0.0, 0.0, True
    for q in np.linspace(0.0, hand.PROXIMAL_RANGE_RAD[1], 1401):
        for k, qd in enumerate(np.linspace(hand.coupled_distal(q), hand.DISTAL_RANGE_RAD[1], 8)):
            (_, b), (_c, d) = hand.finger_segments("f3", 0.0, float(q), float(qd))
            z = max(b[2] + hand.PROXIMAL_RADIUS_M, d[2] + hand.DISTAL_RADIUS_M)
            if z > reach:
                reach, at_rad, coupled = z, float(q), k == 0
    assert reach == pytest.approx(REACH_M, abs=5e-4)
    # The distal tip at JF = 58 deg with the rigid coupling: breakaway reaches no farther.
    assert math.degrees(at_rad) == pytest.approx(58.0, abs=1.0) and coupled
    space = grasp_space("sphere", 1)
    assert REACH_M < space["distance_m"].high <= REACH_M + 0.01


def test_proximal_links_never_reach_the_palm(world: World) -> None:
    # Why the palm-proximal pairs are not checked for self-collision (hand.ADJACENT_LINKS).
    import pybullet as pb

    for spread in np.linspace(0.0, math.pi, 7):
        for q in np.linspace(0.0, hand.PROXIMAL_RANGE_RAD[1], 29):
            _open(world, spread=float(spread), proximal=float(q))
            for f in hand.FINGERS:
                points = pb.getClosestPoints(
                    world.hand().body,
                    world.hand().body,
                    0.01,
                    linkIndexA=world.hand().link_index[f"{f}_proximal"],
                    linkIndexB=-1,
                    physicsClientId=world.client,
                )
                assert min((p[8] for p in points), default=1.0) > 0.003


@pytest.mark.parametrize("name", OBJECT_NAMES)
def test_each_mesh_is_watertight_centred_and_has_the_catalogue_size(name: str) -> None:
    mesh = trimesh.load(ASSETS / "objects" / f"{name}.obj", process=True, force="mesh")
    assert mesh.is_watertight
    assert mesh.is_volume
    # Origin at the centre of mass (within the 1 µm rounding).
    assert np.abs(mesh.center_mass).max() < 1e-5
    lo, hi = object_bounds(OBJECTS[name])
    # The catalogue's analytic bounds (e.g. the mug's handle centroid) within half a millimetre.
    assert mesh.bounds[0] == pytest.approx(lo, abs=5e-4)
    assert mesh.bounds[1] == pytest.approx(hi, abs=5e-4)
    # Wide enough to touch, narrow enough to sit between the flat open proximal links.
    width = hi[1] - lo[1]
    assert 0.04 < width < 0.076


@pytest.mark.parametrize("name", ["mug", "wine_glass", "star_prism"])
def test_concave_objects_are_concave(name: str) -> None:
    mesh = trimesh.load(ASSETS / "objects" / f"{name}.obj", process=True, force="mesh")
    assert mesh.volume < 0.9 * mesh.convex_hull.volume


def test_manifest_records_centre_of_mass_and_rho() -> None:
    import json

    manifest = json.loads((ASSETS / "manifest.json").read_text())
    for name in OBJECT_NAMES:
        entry = manifest["objects"][name]
        mesh = trimesh.load(ASSETS / entry["mesh"], process=False, force="mesh")
        assert entry["rho_m"] == pytest.approx(np.linalg.norm(mesh.vertices, axis=1).max())
        com = OBJECTS[name].base_com()
        assert entry["centre_of_mass_base_m"] == pytest.approx(com, abs=1e-3)


def test_regenerating_the_assets_gives_identical_files(tmp_path: Path) -> None:
    build_all(tmp_path)
    generated = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*") if p.is_file())
    assert generated, "the build wrote nothing"
    for rel in generated:
        assert filecmp.cmp(tmp_path / rel, ASSETS / rel, shallow=False), f"{rel} differs"
