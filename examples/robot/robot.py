"""A template robot worker: what a real robot puts behind graspbo's trial protocol.

Copy this file to the robot's computer and replace the body of :func:`execute_grasp` with
the robot's own code (move the arm, close the hand, lift, read the quality). The stand-in
here takes ``ROBOT_SECONDS`` per grasp (default 1), measures a smooth quality with noise,
sometimes fails (the gripper jams: the trial fails and the optimiser learns where that
happens), and reports a grasp whose wrist would hit the table as infeasible.

Two ways to serve it (``examples/robot/README.md``):

* ``graspbo-worker --allow robot:grasp_quality`` — a function of the parameters in
  ``space.toml``; the optimiser runs with ``--objective robot:grasp_quality --space
  space.toml`` and never imports this module;
* ``graspbo-worker --evaluator robot:RobotEvaluator`` — the robot answers the simulator's
  own ``grasp`` requests (``--object``, ``--dims``), in place of PyBullet.
"""

from __future__ import annotations

import math
import os
import random
import time
from collections.abc import Mapping
from typing import Any

from graspbo_worker.evaluator import Evaluation, TrialEvaluator

SECONDS = float(os.environ.get("ROBOT_SECONDS", "1.0"))
JAM_RATE = float(os.environ.get("ROBOT_JAM_RATE", "0.05"))
# The robot's own randomness (its noise, its jams) is seeded: the same seed, the same robot.
_rng = random.Random(int(os.environ.get("ROBOT_SEED", "0")))


class RobotError(RuntimeError):
    """The robot could not carry out the grasp (a failed trial, not a bad one)."""


def execute_grasp(approach_m: float, offset_m: float) -> tuple[float, bool]:
    """Carry out one grasp; its quality and whether it was allowed (the stand-in robot)."""
    time.sleep(SECONDS)
    if _rng.random() < JAM_RATE:
        raise RobotError("the gripper jammed")
    wrist_hits_table = approach_m < 0.01 and abs(offset_m) > 0.02
    quality = math.exp(-(((approach_m - 0.03) / 0.02) ** 2) - ((offset_m - 0.005) / 0.015) ** 2)
    return quality + _rng.gauss(0.0, 0.02), not wrist_hits_table


def grasp_quality(params: Mapping[str, float]) -> dict[str, Any]:
    """The objective ``--allow robot:grasp_quality`` serves: the parameters of space.toml
    in, ``{"value": quality, "feasible": allowed}`` out (a plain number is fine too)."""
    quality, allowed = execute_grasp(params["approach_m"], params["offset_m"])
    return {"value": quality, "feasible": allowed}


class RobotEvaluator(TrialEvaluator):
    """``--evaluator robot:RobotEvaluator``: the robot answers ``grasp`` requests (the
    simulator's parameters: ``distance_m`` along the approach, ``offset_m``)."""

    def serves(self) -> tuple[str, ...]:
        return ("grasp",)

    def evaluate_grasp(
        self, spec: Any, params: dict[str, float], noise_seed: int | None
    ) -> Evaluation:
        started = time.perf_counter()
        quality, allowed = execute_grasp(params["distance_m"], params.get("offset_m", 0.0))
        return Evaluation(value=quality, seconds=time.perf_counter() - started, feasible=allowed)
