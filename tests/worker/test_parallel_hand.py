"""The parallel-jaw gripper: its kinematics against the Franka Hand's numbers and its URDF,
and its closing on objects whose outcome physics predicts."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from graspbo_common.errors import GraspboError
from graspbo_common.hands import HANDS, UnknownHandError
from graspbo_common.objects import grasp_space
from graspbo_common.space import ParameterError
from graspbo_worker import closure
from graspbo_worker.assets_build import default_assets_dir
from graspbo_worker.hands import parallel
from graspbo_worker.quality import TOUCH_BOUND
from graspbo_worker.simulator import GraspSimulator
from graspbo_worker.world import World
from kinematic import KinematicSimulator

SPEC = HANDS["parallel"]


@pytest.fixture(scope="module")
def world() -> World:
    w = World(default_assets_dir())
    yield w
    w.close()


@pytest.fixture(scope="module")
def sim() -> GraspSimulator:
    simulator = KinematicSimulator()
    yield simulator
    simulator.close()


def _open_to(world: World, q_left: float, q_right: float) -> None:
    import pybullet as pb

    body = world.hand("parallel")
    pb.resetBasePositionAndOrientation(
        body.body, [0, 0, 0], [0, 0, 0, 1], physicsClientId=world.client
    )
    for name, q in (("left_finger", q_left), ("right_finger", q_right)):
        pb.resetJointState(body.body, body.joint_index[name], q, physicsClientId=world.client)


def _aabb(world: World, link: str) -> np.ndarray:
    import pybullet as pb

    body = world.hand("parallel")
    return np.array(pb.getAABB(body.body, body.link_index[link], physicsClientId=world.client))


def test_joints_are_the_franka_hands_travel(world: World) -> None:
    import pybullet as pb

    body = world.hand("parallel")
    for side, axis in (("left", (0, 1, 0)), ("right", (0, -1, 0))):
        info = pb.getJointInfo(
            body.body, body.joint_index[f"{side}_finger"], physicsClientId=world.client
        )
        assert info[2] == pb.JOINT_PRISMATIC
        assert (info[8], info[9]) == pytest.approx((0.0, 0.04))  # 0-40 mm per finger
        assert info[13] == pytest.approx(axis)
    # The joints sit 58.4 mm above the flange, the palm surface 66 mm: 7.6 mm behind it.
    assert pytest.approx(0.0584 - 0.066) == parallel.JOINT_Z_M


@pytest.mark.parametrize("q", [0.0, 0.01, 0.025, 0.04])
def test_pads_inner_faces_sit_at_the_opening(world: World, q: float) -> None:
    _open_to(world, q, q)
    joints = {"left_finger": q, "right_finger": q}
    for side, sign in (("left", 1.0), ("right", -1.0)):
        corners = np.array(parallel.link_corners(f"{side}_pad", joints))
        inner = corners[:, 1].min() if sign > 0 else corners[:, 1].max()
        assert inner == pytest.approx(sign * q, abs=1e-12)
        # The URDF puts the pad where the Python model says (PyBullet pads a box's AABB a bit).
        for link in (f"{side}_pad", f"{side}_finger"):
            model = np.array(parallel.link_corners(link, joints))
            box = _aabb(world, link)
            assert box[0] == pytest.approx(model.min(axis=0), abs=2e-3), link
            assert box[1] == pytest.approx(model.max(axis=0), abs=2e-3), link
            # The centre exactly (the padding is symmetric).
            assert box.mean(axis=0) == pytest.approx(model.mean(axis=0), abs=1e-6), link
    # Open: the pads are 80 mm apart (Franka's maximum width); closed they meet.
    left = np.array(parallel.link_corners("left_pad", joints))[:, 1].min()
    right = np.array(parallel.link_corners("right_pad", joints))[:, 1].max()
    assert left - right == pytest.approx(2 * q, abs=1e-12)


def test_pads_are_the_franka_fingertips() -> None:
    # franka_hand.xacro: the rubber tip, 17.5 x 15.2 x 18.5 mm centred 45.25 mm above the
    # finger joint (103.65 mm above the flange); Franka's TCP, 103.4 mm, is within 0.3 mm of
    # the pad's middle.
    assert pytest.approx((0.0175, 0.0152, 0.0185)) == parallel.PAD_SIZE_M
    corners = np.array(parallel.link_corners("left_pad", {"left_finger": 0.0}))
    middle = (corners[:, 2].min() + corners[:, 2].max()) / 2
    assert middle + parallel.FLANGE_TO_PALM_M == pytest.approx(0.0584 + 0.04525, abs=1e-12)
    assert middle + parallel.FLANGE_TO_PALM_M == pytest.approx(0.1034, abs=3e-4)


def test_reach_and_half_width_are_the_hand_specs() -> None:
    # The farthest point of a jaw in front of the palm surface, and the largest extent
    # across the closing plane (x), over the whole travel.
    reach = half_width = 0.0
    for q in np.linspace(0.0, parallel.OPEN_M, 9):
        joints = {"left_finger": float(q), "right_finger": float(q)}
        for link in parallel.LINK_GEOMETRY:
            corners = np.array(parallel.link_corners(link, joints))
            reach = max(reach, corners[:, 2].max())
            half_width = max(half_width, np.abs(corners[:, 0]).max())
    assert reach == pytest.approx(SPEC.reach_m, abs=1e-9)
    assert half_width == pytest.approx(SPEC.half_width_m, abs=1e-9)
    # Nothing stands in front of the palm surface but the jaws; the palm is the foremost face
    # between them.
    palm = np.array(parallel.link_corners("palm", {}))
    assert palm[:, 2].max() == pytest.approx(0.0)
    space = grasp_space("sphere", 2, hand="parallel")
    assert space["distance_m"].high == pytest.approx(SPEC.reach_m + 0.005)
    assert space["offset_m"].high == pytest.approx(0.03 + SPEC.half_width_m + 0.01)
    assert "spread_rad" not in SPEC.parameters


def test_cuboid_between_the_pads_is_held_by_both_in_force_closure(sim: GraspSimulator) -> None:
    # Two flat pads pressed on the cuboid's opposite 55 mm-apart faces: each pad's patch
    # (several points across the pad) with friction 0.5 resists every force and torque, so
    # the grasp is force closure with a positive epsilon.
    outcome = sim.evaluate("cuboid", {"distance_m": 0.01, "offset_m": 0.0}, hand="parallel")
    assert outcome.finger_stops == {"left": "object", "right": "object"}
    assert {c.link for c in outcome.contacts} == {"left_pad", "right_pad"}
    opening = 0.055 / 2 + closure.TARGET_GAP_M
    for side in ("left", "right"):
        assert outcome.joint_angles_rad[f"{side}_finger"] == pytest.approx(
            opening, abs=closure.GAP_TOLERANCE_M
        )
    assert outcome.force_closure and outcome.epsilon > 0 and outcome.quality == outcome.epsilon
    # Contacts on the cuboid's y faces, normals pointing in (object frame).
    for c in outcome.contacts:
        assert abs(c.point_m[1]) == pytest.approx(0.0275, abs=1e-6)
        assert c.normal[1] == pytest.approx(-math.copysign(1.0, c.point_m[1]), abs=1e-6)


def test_a_face_contact_reports_the_pads_whole_flat_face(sim: GraspSimulator) -> None:
    # Pad on the cuboid's face: the contact patch is the pad's flat face (PyBullet rounds the
    # box's edges by 1 mm), 16.5 mm deep along the approach (object x) and 15.5 mm across
    # (object z), at the stop gap, whatever the face's two triangles are.
    for offset in (0.0, 0.013, -0.021):
        outcome = sim.evaluate("cuboid", {"distance_m": 0.01, "offset_m": offset}, hand="parallel")
        for side in ("left_pad", "right_pad"):
            points = np.array([c.point_m for c in outcome.contacts if c.link == side])
            assert np.ptp(points[:, 0]) == pytest.approx(0.0165, abs=1e-4), offset
            assert np.ptp(points[:, 2]) == pytest.approx(0.0155, abs=1e-4), offset
            middle = (points[:, 2].max() + points[:, 2].min()) / 2
            assert middle == pytest.approx(offset, abs=1e-4)  # centred on the pad
        assert all(
            c.gap_m == pytest.approx(closure.TARGET_GAP_M, abs=closure.GAP_TOLERANCE_M)
            for c in outcome.contacts
        )


def test_a_line_contact_on_the_cylinder_spans_the_pad(sim: GraspSimulator) -> None:
    # A flat pad on the cylinder's side touches it along a vertical line, as wide as the pad's
    # flat face (15.5 mm): two such lines hold the cylinder in force closure.
    outcome = sim.evaluate("cylinder", {"distance_m": 0.01, "offset_m": 0.004}, hand="parallel")
    for side in ("left_pad", "right_pad"):
        points = np.array([c.point_m for c in outcome.contacts if c.link == side])
        assert np.abs(points[:, 1]) == pytest.approx(0.028, abs=2e-4)
        assert np.ptp(points[:, 2]) == pytest.approx(0.0155, abs=1e-4)
    assert outcome.force_closure


@pytest.mark.parametrize("offset", [0.0, 0.006, 0.0085, 0.012, 0.02])
def test_a_sphere_on_a_pad_stays_one_point_contact(sim: GraspSimulator, offset: float) -> None:
    # A curved surface touches a flat pad at one point, wherever on the face or its rounded
    # rim: one contact per pad, never a sample nearer than the pad's own stop gap.
    outcome = sim.evaluate("sphere", {"distance_m": 0.015, "offset_m": offset}, hand="parallel")
    assert sorted(c.link for c in outcome.contacts) == ["left_pad", "right_pad"]
    assert min(c.gap_m for c in outcome.contacts) >= closure.TARGET_GAP_M - closure.GAP_TOLERANCE_M
    assert not outcome.force_closure


def test_each_jaw_stops_at_its_own_contact(sim: GraspSimulator) -> None:
    # The cuboid 8 mm off the closing plane's centre: one jaw touches after 20.5 mm of
    # travel, the other goes on 16 mm further; both hold it (a compliant closure).
    outcome = sim.evaluate(
        "cuboid", {"distance_m": 0.01, "offset_m": 0.0, "lateral_m": 0.008}, hand="parallel"
    )
    q = sorted(outcome.joint_angles_rad.values())
    assert q[1] - q[0] == pytest.approx(0.016, abs=3 * closure.GAP_TOLERANCE_M)
    assert outcome.finger_stops == {"left": "object", "right": "object"}
    assert outcome.force_closure


def test_sphere_between_two_pads_is_not_force_closure_but_touches_it(sim: GraspSimulator) -> None:
    # The sphere's centre at the pads' middle (38 mm in front of the palm): two antipodal
    # point contacts, one per pad. They resist every wrench but the torque about the line
    # joining them, so the origin lies on the (flat) wrench hull: quality 0, not force closure.
    outcome = sim.evaluate("sphere", {"distance_m": 0.008, "offset_m": 0.0}, hand="parallel")
    assert outcome.finger_stops == {"left": "object", "right": "object"}
    assert sorted(c.link for c in outcome.contacts) == ["left_pad", "right_pad"]
    assert not outcome.force_closure
    assert outcome.quality == pytest.approx(0.0, abs=1e-9)
    # With the palm on it as well (distance 0), three contacts: force closure.
    palm = sim.evaluate("sphere", {"distance_m": 0.0, "offset_m": 0.0}, hand="parallel")
    assert {c.link for c in palm.contacts} == {"palm", "left_pad", "right_pad"}
    assert palm.force_closure and palm.quality > 0


def test_jaws_close_to_their_limit_when_the_object_is_out_of_reach(sim: GraspSimulator) -> None:
    # 50 mm from the palm the cuboid's face is 3.1 mm beyond the pads' tips (reach 46.9 mm):
    # nothing touches, both jaws close to the end of their travel, and the gap is measured
    # face to face.
    outcome = sim.evaluate("cuboid", {"distance_m": 0.05, "offset_m": 0.0}, hand="parallel")
    assert outcome.n_contacts == 0
    assert outcome.finger_stops == {"left": "limit", "right": "limit"}
    assert outcome.joint_angles_rad == {"left_finger": 0.0, "right_finger": 0.0}
    assert outcome.gap_m == pytest.approx(0.05 - SPEC.reach_m, abs=1e-6)
    assert outcome.quality < -TOUCH_BOUND
    nearer = sim.evaluate("cuboid", {"distance_m": 0.049, "offset_m": 0.0}, hand="parallel")
    assert outcome.quality < nearer.quality < -TOUCH_BOUND  # a slope, not a plateau
    # On the sphere the nearest hand points are the two pads' meeting tip edges, which
    # PyBullet rounds with its 1 mm box margin: 15 µm farther than the sharp edge.
    sphere = sim.evaluate("sphere", {"distance_m": 0.05, "offset_m": 0.0}, hand="parallel")
    assert sphere.gap_m == pytest.approx(0.05 - SPEC.reach_m, abs=3e-5)


def test_object_wider_than_the_opening_is_not_enclosed(sim: GraspSimulator) -> None:
    # Rolled a quarter turn the jaws close vertically, across the cuboid's 110 mm: wider than
    # the 80 mm opening. The open pads would start inside it, so the start pose is backed
    # off until their tips clear its front face (36.9 mm back from 10 mm in front of the
    # palm), and the jaws, touching that face from the start, cannot close around it.
    outcome = sim.evaluate(
        "cuboid", {"distance_m": 0.01, "offset_m": 0.0, "roll_rad": math.pi / 2}, hand="parallel"
    )
    assert outcome.collision
    assert outcome.backoff_m == pytest.approx(SPEC.reach_m - 0.01, abs=2e-4)
    assert outcome.joint_angles_rad == {"left_finger": 0.04, "right_finger": 0.04}
    assert not outcome.force_closure and outcome.quality < 0


def test_sphere_map_is_symmetric_in_offset(sim: GraspSimulator) -> None:
    space = grasp_space("sphere", 2, hand="parallel")
    for d, o in itertools.product(np.linspace(0, space["distance_m"].high, 5), (0.004, 0.017)):
        up = sim.evaluate("sphere", {"distance_m": d, "offset_m": o}, hand="parallel")
        down = sim.evaluate("sphere", {"distance_m": d, "offset_m": -o}, hand="parallel")
        assert up.quality == pytest.approx(down.quality, abs=1e-6), (d, o)
        assert up.n_contacts == down.n_contacts


def test_place_never_ends_inside_the_object_on_a_map(sim: GraspSimulator) -> None:
    import pybullet as pb

    world = sim._world
    assert world is not None
    for name in ("sphere", "cylinder", "cuboid", "mug", "star_prism"):
        space = grasp_space(name, 2, hand="parallel")
        axes = [np.linspace(p.low, p.high, 15) for p in space.parameters]
        for d, o in itertools.product(*axes):
            sim.evaluate(name, {"distance_m": float(d), "offset_m": float(o)}, hand="parallel")
            points = pb.getClosestPoints(
                world.hand("parallel").body,
                world.object(name).body,
                0.0,
                physicsClientId=world.client,
            )
            assert max((-p[8] for p in points), default=0.0) < 1e-3, (name, d, o)


def test_parameters_and_closures_the_gripper_lacks_are_one_line_errors(
    sim: GraspSimulator,
) -> None:
    with pytest.raises(ParameterError, match="'spread_rad' does not apply to the parallel hand"):
        sim.evaluate("mug", {"distance_m": 0.01, "spread_rad": 0.5}, hand="parallel")
    with pytest.raises(GraspboError, match="closure 'breakaway' does not apply to the parallel"):
        sim.evaluate("mug", {"distance_m": 0.01}, closure="breakaway", hand="parallel")
    with pytest.raises(UnknownHandError, match="unknown hand 'robotiq': expected one of barrett"):
        sim.evaluate("mug", {"distance_m": 0.01}, hand="robotiq")


def test_both_hands_serve_trials_from_one_simulator(sim: GraspSimulator) -> None:
    params = {"distance_m": 0.01, "offset_m": 0.0}
    barrett = sim.evaluate("cylinder", params)
    jaws = sim.evaluate("cylinder", params, hand="parallel")
    assert barrett.hand == "barrett" and jaws.hand == "parallel"
    assert set(jaws.link_geometry) == set(parallel.LINK_GEOMETRY) == set(jaws.link_poses)
    assert sim.evaluate("cylinder", params).quality == barrett.quality
    assert sim.evaluate("cylinder", params, hand="parallel").quality == jaws.quality


def test_manifest_lists_every_hands_urdf_and_each_loads_with_its_links(world: World) -> None:
    import json

    from graspbo_worker.hands import MODELS

    manifest = json.loads((default_assets_dir() / "manifest.json").read_text())
    assert manifest["hands"] == {name: f"hand/{m.urdf_name}" for name, m in MODELS.items()}
    assert manifest["hand"] == manifest["hands"]["barrett"]  # kept where it was
    for name, model in MODELS.items():
        assert set(model.links) <= set(world.hand(name).link_index), name
