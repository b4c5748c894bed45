"""No link sinks into the free object: the deepest hand-object overlap at rest, measured on
the exact mesh, over a 21 x 21 map of every built-in object's 2-D grasp space (dynamic
closing, real PyBullet). A closing that fails (does not come to rest) has no rest to measure
and is counted, not measured."""

from __future__ import annotations

import numpy as np
import pytest
from graspbo_common.objects import OBJECT_NAMES, grasp_space
from graspbo_worker.simulator import EvaluationError, GraspSimulator

GRID = 21
MAX_OVERLAP_M = 1e-3


@pytest.mark.parametrize("name", OBJECT_NAMES)
def test_no_link_sinks_more_than_a_millimetre_into_the_object_at_rest(name: str) -> None:
    space = grasp_space(name, 2, hand="barrett")
    deepest, where, measured = 0.0, None, 0
    with GraspSimulator() as sim:
        for u in np.linspace(0.0, 1.0, GRID):
            for v in np.linspace(0.0, 1.0, GRID):
                params = space.from_unit(np.array([u, v]))
                try:
                    outcome = sim.evaluate(name, params, physics="dynamic")
                except EvaluationError:
                    continue
                measured += 1
                if outcome.penetration_m > deepest:
                    deepest, where = outcome.penetration_m, params
    assert measured >= 0.8 * GRID * GRID
    assert deepest <= MAX_OVERLAP_M, (name, deepest, where)
