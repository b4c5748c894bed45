"""OpenRAVE's grasper on the PyBullet hand: procedures, self-collision, contacts."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from graspbo_common.objects import OBJECT_NAMES, grasp_space
from graspbo_worker.contacts import MAX_CONTACTS, MERGE_RADIUS_M, select_contacts
from graspbo_worker.hands import barrett as hand
from graspbo_worker.quality import grasp_quality
from graspbo_worker.simulator import GraspOutcome, GraspSimulator
from kinematic import KinematicSimulator


@pytest.fixture(scope="module")
def sim() -> GraspSimulator:
    simulator = KinematicSimulator()
    yield simulator
    simulator.close()


def _deepest_self_overlap(sim: GraspSimulator) -> float:
    """Deepest overlap (m, > 0) of any two hand links that are not joined, as left now."""
    import pybullet as pb

    world = sim._world
    assert world is not None
    body, deepest = world.hand().body, 0.0
    for (a, ia), (b, ib) in itertools.combinations(world.hand().link_index.items(), 2):
        if frozenset({a, b}) in hand.ADJACENT_LINKS:
            continue
        for p in pb.getClosestPoints(
            body, body, 0.0, linkIndexA=ia, linkIndexB=ib, physicsClientId=world.client
        ):
            deepest = max(deepest, -p[8])
    return deepest


def _object_overlap(sim: GraspSimulator, name: str) -> float:
    import pybullet as pb

    world = sim._world
    assert world is not None
    points = pb.getClosestPoints(
        world.hand().body, world.object(name).body, 0.0, physicsClientId=world.client
    )
    return max((-p[8] for p in points), default=0.0)


@pytest.mark.parametrize("name", OBJECT_NAMES)
def test_place_never_ends_inside_the_hand_or_the_object_on_a_whole_map(
    sim: GraspSimulator, name: str
) -> None:
    space = grasp_space(name, 2)
    axes = [np.linspace(p.low, p.high, 31) for p in space.parameters]
    collisions = 0
    for d, o in itertools.product(*axes):
        outcome = sim.evaluate(name, {"distance_m": float(d), "offset_m": float(o)})
        collisions += outcome.collision
        assert _deepest_self_overlap(sim) < 1e-3, (d, o)
        assert _object_overlap(sim, name) < 1e-3, (d, o)
        assert outcome.n_contacts <= MAX_CONTACTS
    assert collisions <= 0.01 * 31 * 31


@pytest.mark.parametrize("name", ["sphere", "mug", "star_prism", "rotated_cuboid"])
def test_approach_never_starts_in_collision(sim: GraspSimulator, name: str) -> None:
    space = grasp_space(name, 2)
    for u in itertools.product(np.linspace(0, 1, 9), repeat=2):
        outcome = sim.evaluate(name, space.from_unit(np.array(u)), procedure="approach")
        assert not outcome.collision
        assert _deepest_self_overlap(sim) < 1e-3
        assert _object_overlap(sim, name) < 1e-3


def test_spread_hands_close_without_self_penetration(sim: GraspSimulator) -> None:
    # Spread brings F1 and F2 round towards F3 and across each other's paths.
    space = grasp_space("cylinder", ["distance_m", "offset_m", "spread_rad"])
    rng = np.random.default_rng(7)
    stops = set()
    for u in rng.random((150, 3)):
        outcome = sim.evaluate("cylinder", space.from_unit(u))
        stops |= set(outcome.finger_stops.values())
        assert _deepest_self_overlap(sim) < 1e-3
    assert "hand" in stops  # some finger did stop on another


def test_approach_touches_then_stands_off(sim: GraspSimulator) -> None:
    touching = sim.evaluate("sphere", {"distance_m": 0.0, "offset_m": 0.0}, procedure="approach")
    # The palm meets the sphere first and stays on it: palm contact.
    assert "palm" in {c.link for c in touching.contacts}
    standoff = sim.evaluate("sphere", {"distance_m": 0.06, "offset_m": 0.0}, procedure="approach")
    touched_x = touching.executed_pose["position"][0]
    assert standoff.executed_pose["position"][0] == pytest.approx(touched_x - 0.06, abs=1e-4)
    # With an arm (place) the same command puts the palm at the same place here.
    placed = sim.evaluate("sphere", {"distance_m": 0.06, "offset_m": 0.0})
    assert placed.quality == pytest.approx(standoff.quality, abs=1e-3)


def test_approach_that_passes_beside_the_object_touches_nothing(sim: GraspSimulator) -> None:
    space = grasp_space("sphere", 2)
    outcome = sim.evaluate(
        "sphere", {"distance_m": 0.0, "offset_m": space["offset_m"].high}, procedure="approach"
    )
    assert outcome.n_contacts == 0
    assert outcome.gap_m > 0
    assert outcome.quality < -1.4


def _links(outcome: GraspOutcome) -> set[str]:
    return {c.link.split("_")[-1] for c in outcome.contacts}


def _quality_without(sim: GraspSimulator, name: str, outcome: GraspOutcome, kind: str) -> float:
    world = sim._world
    assert world is not None
    keep = [c for c in outcome.contacts if c.link.split("_")[-1] != kind]
    points = np.array([c.point_m for c in keep]).reshape(-1, 3)
    normals = np.array([c.normal for c in keep]).reshape(-1, 3)
    return grasp_quality(points, normals, world.object(name).rho_m, mu=sim.mu).quality


def test_palm_knuckle_and_finger_contacts_all_reach_the_quality(sim: GraspSimulator) -> None:
    # The cuboid's 55 mm face flat against the palm, wider than the palm's 46 mm: the knuckles
    # beside the palm touch it too, and the proximal links close on its sides.
    outcome = sim.evaluate("cuboid", {"distance_m": 0.0, "offset_m": 0.0})
    assert {"palm", "knuckle", "proximal"} <= _links(outcome)
    # The quality is that of every reported contact ("" drops nothing).
    assert _quality_without(sim, "cuboid", outcome, "") == pytest.approx(outcome.quality, abs=1e-12)
    # Each kind of contact can decide it. The palm: a sphere against the palm with three
    # fingertips on its far side is force closure only with the palm.
    sphere = sim.evaluate("sphere", {"distance_m": 0.0, "offset_m": 0.0})
    assert sphere.force_closure and _quality_without(sim, "sphere", sphere, "palm") < 0
    # The fingers: without the proximal links nothing holds the cuboid sideways.
    assert _quality_without(sim, "cuboid", outcome, "proximal") < outcome.quality - 0.05
    # The knuckles: the cuboid's lower end against palm and knuckles.
    low = sim.evaluate("cuboid", {"distance_m": 0.0, "offset_m": -0.067})
    assert "knuckle" in _links(low)
    assert _quality_without(sim, "cuboid", low, "knuckle") < low.quality - 1e-3


def test_knuckle_contact_is_reported_when_the_knuckle_touches(sim: GraspSimulator) -> None:
    import pybullet as pb

    outcome = sim.evaluate("cuboid", {"distance_m": 0.0, "offset_m": 0.0})
    world = sim._world
    assert world is not None
    for f in hand.FINGERS:
        touching = pb.getClosestPoints(
            world.hand().body,
            world.object("cuboid").body,
            1e-4,
            linkIndexA=world.hand().link_index[f"{f}_knuckle"],
            physicsClientId=world.client,
        )
        reported = any(c.link == f"{f}_knuckle" for c in outcome.contacts)
        assert bool(touching) == reported
        assert reported
    # 5 mm back, nothing touches the knuckles.
    clear = sim.evaluate("cuboid", {"distance_m": 0.005, "offset_m": 0.0})
    assert "knuckle" not in _links(clear)


def test_select_contacts_merges_duplicates_and_keeps_the_extent() -> None:
    rng = np.random.default_rng(0)
    base = rng.uniform(-0.03, 0.03, (40, 3))
    # Each point seen twice, from two triangles, 0.1 mm apart.
    points = np.vstack([base, base + 1e-4])
    gaps = np.concatenate([np.full(40, 2e-4), np.full(40, 1e-4)])
    kept = select_contacts(points, gaps)
    assert len(kept) == MAX_CONTACTS
    chosen = points[kept]
    pairwise = np.linalg.norm(chosen[:, None] - chosen[None], axis=2)
    assert pairwise[np.triu_indices(len(kept), 1)].min() >= MERGE_RADIUS_M
    assert gaps[kept[0]] == gaps.min()  # the nearest first
    # Farthest-point sampling keeps the set's span close to the whole cloud's.
    span = np.ptp(base, axis=0)
    assert np.all(np.ptp(chosen, axis=0) > 0.8 * span)
    # Few points: all kept, duplicates merged.
    assert len(select_contacts(points[[0, 40, 1]], gaps[[0, 40, 1]])) == 2


def test_touch_tolerance_is_selectable_and_checked(sim: GraspSimulator) -> None:
    from graspbo_common.errors import GraspboError
    from graspbo_common.grasping import MIN_TOUCH_M
    from graspbo_worker import closure

    # A closing finger's own contact must count at any allowed tolerance.
    assert closure.TARGET_GAP_M + closure.GAP_TOLERANCE_M < MIN_TOUCH_M
    # 1 mm in front of the palm: not touching at the default 0.3 mm, touching at 2 mm.
    params = {"distance_m": 0.001, "offset_m": 0.0}
    assert "palm" not in _links(sim.evaluate("cuboid", params))
    assert "palm" in _links(sim.evaluate("cuboid", params, touch_m=0.002))
    for bad in (1e-5, 0.05, float("nan")):
        with pytest.raises(GraspboError, match=r"touch tolerance .* expected 0\.00015 to 0\.005 m"):
            sim.evaluate("cuboid", params, touch_m=bad)
