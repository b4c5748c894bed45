"""The dynamic closing (physics=dynamic): a free object, torque-limited fingers, PyBullet's
dynamics; the lift-and-shake test; what a trial scores. Real PyBullet throughout."""

from __future__ import annotations

import json
import math
import subprocess
from collections.abc import Iterator

import pytest
from graspbo_worker import dynamics
from graspbo_worker.hands.barrett import DISTAL_BEND_RAD, DISTAL_COUPLING, FINGERS
from graspbo_worker.score import NOT_HELD_SHIFT, scored
from graspbo_worker.simulator import EvaluationError, GraspSimulator
from support import GRASPBO

# The gear is a constraint the solver meets to within this while the fingers close and push.
COUPLING_SLACK_RAD = 0.03


@pytest.fixture(scope="module")
def sim() -> Iterator[GraspSimulator]:
    with GraspSimulator() as s:
        yield s


def _links(outcome: object) -> set[str]:
    return {c.link for c in outcome.contacts}  # type: ignore[attr-defined]


def test_a_free_sphere_closed_from_10_mm_ends_against_the_palm(sim: GraspSimulator) -> None:
    dynamic = sim.evaluate("sphere", {"distance_m": 0.01}, physics="dynamic")
    assert "palm" in _links(dynamic)
    assert dynamic.object_displacement_m > 0.005
    assert dynamic.force_closure
    assert all(c.normal_force_n is not None for c in dynamic.contacts)
    assert sum(c.normal_force_n or 0.0 for c in dynamic.contacts) > 1.0


def test_the_same_grasp_kinematic_does_not_move_the_sphere(sim: GraspSimulator) -> None:
    kinematic = sim.evaluate("sphere", {"distance_m": 0.01}, physics="kinematic")
    assert kinematic.object_displacement_m == 0.0
    assert "palm" not in _links(kinematic)
    assert all(c.normal_force_n is None for c in kinematic.contacts)


def test_a_link_that_only_lies_within_the_touch_tolerance_is_no_contact(
    sim: GraspSimulator,
) -> None:
    # The sphere settles caged by the three proximal links; two distal links end 0.06 and
    # 0.15 mm off it, inside the 0.3 mm tolerance, pressing with nothing. Counted, they made
    # this 0.03 grasp a 0.27 one: the best cell of the whole map.
    outcome = sim.evaluate("sphere", {"distance_m": 0.0572, "offset_m": -0.0031}, physics="dynamic")
    assert _links(outcome) == {"f1_proximal", "f2_proximal", "f3_proximal"}
    assert outcome.quality < 0.1
    pressing = {c.link for c in outcome.contacts if (c.normal_force_n or 0.0) > 0.0}
    assert pressing == _links(outcome)


def test_a_palm_pressed_along_an_edge_has_a_contact_at_both_ends(sim: GraspSimulator) -> None:
    # The star prism settles with one of its tips, a vertical edge, along the palm. The
    # engine presses it at both ends; the mesh's closest point per triangle had one of them
    # only, and this grasp scored -0.31 (no force closure) against 0.11 with both.
    outcome = sim.evaluate(
        "star_prism", {"distance_m": 0.0286, "offset_m": 0.0087}, physics="dynamic"
    )
    heights = sorted(c.point_m[2] for c in outcome.contacts if c.link == "palm")
    assert len(heights) >= 2 and heights[-1] - heights[0] > 0.05
    assert outcome.force_closure
    assert all((c.normal_force_n or 0.0) > 0.0 for c in outcome.contacts)


def test_the_rigid_coupling_holds_at_rest(sim: GraspSimulator) -> None:
    outcome = sim.evaluate("cylinder", {"distance_m": 0.01}, physics="dynamic")
    for f in FINGERS:
        proximal = outcome.joint_angles_rad[f"{f}_proximal"]
        distal = outcome.joint_angles_rad[f"{f}_distal"]
        assert abs(distal - (DISTAL_COUPLING * proximal + DISTAL_BEND_RAD)) < COUPLING_SLACK_RAD


def test_the_rigid_coupling_holds_while_the_fingers_close(
    sim: GraspSimulator, monkeypatch: pytest.MonkeyPatch
) -> None:
    # Every step of the closing, read from the engine: the distal joint follows its gear.
    import pybullet as pb

    sim.evaluate("cylinder", {"distance_m": 0.01}, physics="dynamic")
    world = sim.free_closing().world()
    step = pb.stepSimulation
    worst: list[float] = []

    def observed(**options: int) -> None:
        step(**options)
        hand = world._hands["barrett"]
        for f in FINGERS:
            proximal, distal = (
                pb.getJointState(hand.body, hand.joint_index[f"{f}_{j}"],
                                 physicsClientId=world.client)[0]
                for j in ("proximal", "distal")
            )  # fmt: skip
            worst.append(abs(distal - (DISTAL_COUPLING * proximal + DISTAL_BEND_RAD)))

    monkeypatch.setattr(pb, "stepSimulation", observed)
    outcome = sim.evaluate("cylinder", {"distance_m": 0.01}, physics="dynamic")
    assert outcome.force_closure and len(worst) >= 3 * 20  # 3 fingers, 20 steps or more
    assert max(worst) < COUPLING_SLACK_RAD, max(worst)


def test_a_held_power_grasp_survives_the_lift_and_the_shake(sim: GraspSimulator) -> None:
    outcome = sim.evaluate("sphere", {"distance_m": 0.01}, physics="dynamic", lift_test=True)
    assert outcome.lift is not None
    assert outcome.held is True
    assert outcome.lift["survived"] == ["lift", *dynamics.SHAKE_AXES]
    assert outcome.lift["slip_m"] < 0.005


def test_a_far_grasp_that_loses_a_heavy_sphere_is_not_held(sim: GraspSimulator) -> None:
    outcome = sim.evaluate(
        "sphere", {"distance_m": 0.075}, physics="dynamic", lift_test=True, mass_kg=1.0
    )
    assert outcome.held is False
    assert outcome.lift is not None and outcome.lift["survived"] == []


def test_the_same_request_gives_the_same_outcome_in_one_process(sim: GraspSimulator) -> None:
    request = {"distance_m": 0.03, "offset_m": 0.01}
    first = sim.evaluate("mug", request, physics="dynamic").to_dict()
    sim.evaluate("mug", {"distance_m": 0.0}, physics="dynamic")  # another closing between
    second = sim.evaluate("mug", request, physics="dynamic").to_dict()
    first.pop("seconds")
    second.pop("seconds")
    assert first == second


def test_the_same_request_gives_the_same_outcome_across_processes() -> None:
    command = [
        GRASPBO, "evaluate", "--object", "mug", "--set", "distance_m=0.03",
        "--set", "offset_m=0.01", "--physics", "dynamic", "--json", "--full",
    ]  # fmt: skip
    outputs = []
    for _ in range(2):
        done = subprocess.run(command, check=False, capture_output=True, text=True, timeout=120)
        assert done.returncode == 0, done.stderr
        data = json.loads(done.stdout)
        data.pop("seconds")
        data["outcome"].pop("seconds")
        outputs.append(data)
    assert outputs[0] == outputs[1]


def test_a_closing_that_does_not_come_to_rest_is_a_failed_evaluation_and_the_next_one_runs(
    sim: GraspSimulator, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(dynamics, "MAX_CLOSING_S", 0.01)
    with pytest.raises(EvaluationError, match="did not come to rest"):
        sim.evaluate("cylinder", {"distance_m": 0.02}, physics="dynamic")
    monkeypatch.undo()
    assert sim.evaluate("cylinder", {"distance_m": 0.02}, physics="dynamic").force_closure


def test_a_closing_that_touches_nothing_ends_as_the_stepped_closing_would(
    sim: GraspSimulator, monkeypatch: pytest.MonkeyPatch
) -> None:
    # Every finger sweeps past the sphere (the kinematic closing stops none on it), so the
    # dynamics are not stepped; stepping them anyway must give the same grasp.
    from graspbo_worker.free_closing import FreeClosing

    request = {"distance_m": 0.0895, "offset_m": 0.077}
    skipped = sim.evaluate("sphere", request, physics="dynamic", lift_test=True)
    urdf = sim._ensure_world().hand_urdf("barrett")

    def stepped(self: FreeClosing, obj: object, model: object, placement: object,
                opened: object, closed: tuple[object, object], closure: str,
                mass_kg: float | None, lift_test: bool) -> object:  # fmt: skip
        return self.close(obj, "barrett", model, urdf, placement, opened, closed[0],  # type: ignore[arg-type]
                          closure, mass_kg, lift_test)  # fmt: skip

    monkeypatch.setattr(FreeClosing, "untouched", stepped)
    full = sim.evaluate("sphere", request, physics="dynamic", lift_test=True)
    assert full.object_displacement_m == skipped.object_displacement_m == 0.0
    assert skipped.quality == full.quality and skipped.n_contacts == full.n_contacts == 0
    for name, angle in skipped.joint_angles_rad.items():
        assert abs(full.joint_angles_rad[name] - angle) < 1e-3, name
    assert skipped.held is full.held is False
    assert skipped.lift is not None and skipped.lift["survived"] == []


def test_an_object_a_fingertip_flicks_away_ends_the_closing_when_it_drifts_off(
    sim: GraspSimulator,
) -> None:
    # A fingertip throws the sphere out of the hand; the hand stops while the sphere is still
    # within the fingers' reach, drifting off: the closing ends then, touching nothing.
    outcome = sim.evaluate("sphere", {"distance_m": 0.0629, "offset_m": -0.0278}, physics="dynamic")
    assert outcome.n_contacts == 0 and outcome.object_displacement_m > 0.02
    # Before the sphere is out of reach (which would also end it, had the step limit not come
    # first: a failed evaluation).
    from graspbo_common.objects import REACH_M

    assert outcome.object_displacement_m < REACH_M + dynamics.EJECTED_MARGIN_M


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--physics", "wobbly"], "unknown physics 'wobbly': expected one of dynamic, kinematic"),
        (["--physics", "dynamic", "--object-mass-kg", "-1"], "a finite number in (0, 100] kg"),
        (["--physics", "dynamic", "--object-mass-kg", "nan"], "--object-mass-kg: expected a"),
        (["--physics", "dynamic", "--score", "held"], "needs the lift-and-shake test"),
        (["--physics", "kinematic", "--lift-test"], "needs physics 'dynamic'"),
        (["--score", "best"], "unknown score 'best'"),
    ],
)
def test_bad_dynamic_options_are_one_line_errors(extra: list[str], message: str) -> None:
    done = subprocess.run(
        [GRASPBO, "evaluate", "--object", "sphere", "--set", "distance_m=0.01", *extra],
        check=False,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 2
    lines = [line for line in done.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and message in lines[0], done.stderr


def test_a_dropped_grasp_scores_below_every_held_one() -> None:
    from graspbo_worker.quality import TOUCH_BOUND

    worst_held = scored("quality_if_held", -TOUCH_BOUND, True)
    best_dropped = scored("quality_if_held", 0.3, False)
    assert best_dropped < worst_held
    assert scored("quality_if_held", -0.5, False) == pytest.approx(-0.5 - NOT_HELD_SHIFT)
    assert scored("quality_if_held", -0.2, False) > scored("quality_if_held", -0.5, False)
    assert scored("held", 0.1, True) == 1.0 and scored("held", 0.1, False) == 0.0
    assert scored("quality", 0.1, None) == 0.1
    with pytest.raises(ValueError, match="lift-and-shake"):
        scored("held", 0.1, None)
    assert math.isfinite(best_dropped)
