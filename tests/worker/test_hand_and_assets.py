"""The hand model against the BarrettHand facts, and the generated object meshes."""

from __future__ import annotations

import filecmp
import math
from pathlib import Path

import numpy as np
import pytest
import trimesh
from graspbo_common.objects import OBJECT_NAMES, OBJECTS, REACH_M, object_bounds
from graspbo_worker import hand
from graspbo_worker.assets_build import build_all, default_assets_dir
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
        world.hand.body, world.hand.joint_index[name], physicsClientId=world.client
    )


def _link_position(world: World, link: str) -> np.ndarray:
    import pybullet as pb

    index = world.hand.link_index[link]
    state = pb.getLinkState(
        world.hand.body, index, computeForwardKinematics=True, physicsClientId=world.client
    )
    return np.array(state[4])


def _set(world: World, **joints: float) -> None:
    import pybullet as pb

    pb.resetBasePositionAndOrientation(
        world.hand.body, [0, 0, 0], [0, 0, 0, 1], physicsClientId=world.client
    )
    for name, index in world.hand.joint_index.items():
        if "base" not in name:
            value = joints.get(name, 0.0)
            pb.resetJointState(world.hand.body, index, value, physicsClientId=world.client)


def test_joint_ranges_match_the_barretthand_facts(world: World) -> None:
    for f in hand.FINGERS:
        prox = _joint(world, f"{f}_proximal")
        assert (prox[8], prox[9]) == pytest.approx((0.0, math.radians(140)), abs=1e-6)
        distal = _joint(world, f"{f}_distal")
        assert (distal[8], distal[9]) == pytest.approx((0.0, math.radians(48)), abs=1e-6)
    for f in ("f1", "f2"):
        spread = _joint(world, f"{f}_spread")
        assert (spread[8], spread[9]) == pytest.approx((0.0, math.pi), abs=1e-6)
    assert "f3_spread" not in world.hand.joint_index  # F3 does not spread
    assert pytest.approx(1 / 3, abs=1e-3) == hand.DISTAL_COUPLING
    assert pytest.approx(0.8727, abs=1e-4) == hand.DISTAL_BEND_RAD


def test_finger_bases_and_link_lengths_match_the_barretthand_facts(world: World) -> None:
    _set(world)
    # Proximal joints: F1/F2 at x = -/+0.025, y = -0.05; F3 at y = +0.05.
    f1 = _link_position(world, "f1_proximal")
    f2 = _link_position(world, "f2_proximal")
    f3 = _link_position(world, "f3_proximal")
    assert f1[:2] == pytest.approx([-0.025, -0.05], abs=1e-6)
    assert f2[:2] == pytest.approx([0.025, -0.05], abs=1e-6)
    assert f3[:2] == pytest.approx([0.0, 0.05], abs=1e-6)
    # Proximal link 0.07 long (joint to joint), at every closing angle.
    for q in (0.0, 1.0, 2.4):
        _set(world, f1_proximal=q)
        length = np.linalg.norm(
            _link_position(world, "f1_distal") - _link_position(world, "f1_proximal")
        )
        assert length == pytest.approx(0.07, abs=1e-6)
    assert 0.05 <= hand.DISTAL_LENGTH_M <= 0.055
    assert pytest.approx(0.05) == hand.KNUCKLE_OFFSET_M


def test_spread_turns_f1_and_f2_symmetrically_until_they_face_each_other(world: World) -> None:
    _set(world, f1_spread=math.pi / 2, f2_spread=math.pi / 2)
    f1 = _link_position(world, "f1_proximal")
    f2 = _link_position(world, "f2_proximal")
    assert f1[:2] == pytest.approx([-0.075, 0.0], abs=1e-6)
    assert f2[:2] == pytest.approx([0.075, 0.0], abs=1e-6)
    # Closing moves F1 towards +x and F2 towards -x: they face each other.
    _set(world, f1_spread=math.pi / 2, f2_spread=math.pi / 2, f1_proximal=1.0, f2_proximal=1.0)
    assert _link_position(world, "f1_distal")[0] > f1[0]
    assert _link_position(world, "f2_distal")[0] < f2[0]


def test_closing_moves_each_finger_towards_the_palm_centre(world: World) -> None:
    _set(world)
    open_tips = {f: _link_position(world, f"{f}_distal") for f in hand.FINGERS}
    _set(world, f1_proximal=1.0, f2_proximal=1.0, f3_proximal=1.0)
    for f in hand.FINGERS:
        closed = _link_position(world, f"{f}_distal")
        assert abs(closed[1]) < abs(open_tips[f][1])


def test_open_hand_reach_is_below_the_distance_bound() -> None:
    # Fingertip of an open finger: proximal straight out, distal bent by the fixed bend.
    tip_z = (
        hand.KNUCKLE_HEIGHT_M
        + hand.PROXIMAL_LENGTH_M
        + (hand.DISTAL_LENGTH_M - hand.DISTAL_RADIUS_M) * math.cos(hand.DISTAL_BEND_RAD)
        + hand.DISTAL_RADIUS_M
    )
    assert tip_z < REACH_M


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
    # Wide enough to touch, narrow enough to sit between the open proximal links (0.076 m).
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
