"""The simulator as the tests of OpenRAVE's grasper use it: the kinematic closing (the
paper's, the control) unless a test asks for another."""

from __future__ import annotations

from typing import Any

from graspbo_worker.simulator import GraspOutcome, GraspSimulator, RobustQuality


class KinematicSimulator(GraspSimulator):
    """:class:`GraspSimulator` whose ``physics`` defaults to ``kinematic``: what these tests
    check (where each finger stops, which links touch within the tolerance) is the welded
    object's grasper, which the dynamic default starts from and then lets settle."""

    def evaluate(self, *args: Any, physics: str = "kinematic", **kwargs: Any) -> GraspOutcome:
        return super().evaluate(*args, physics=physics, **kwargs)

    def robust_quality(
        self, *args: Any, physics: str = "kinematic", **kwargs: Any
    ) -> RobustQuality:
        return super().robust_quality(*args, physics=physics, **kwargs)
