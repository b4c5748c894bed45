"""No link sinks into the free object: the deepest hand-object overlap at rest, measured on
the exact mesh, over a 21 x 21 map of every built-in object's 2-D grasp space (dynamic
closing, real PyBullet, the map's rows on two processes as a scan spreads them). A closing
that fails (does not come to rest) has no rest to measure and is counted, not measured."""

from __future__ import annotations

import multiprocessing
from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest
from graspbo_common.objects import OBJECT_NAMES

GRID = 21
MAX_OVERLAP_M = 1e-3
_SIMULATOR: list[object] = []  # one per pool process, kept across its rows


def _row(name: str, u: float) -> tuple[float, dict[str, float] | None, int]:
    """The deepest overlap along one row of the map, where, and how many closings rested."""
    from graspbo_common.objects import grasp_space
    from graspbo_worker.simulator import EvaluationError, GraspSimulator

    if not _SIMULATOR:
        _SIMULATOR.append(GraspSimulator())
    sim = _SIMULATOR[0]
    assert isinstance(sim, GraspSimulator)
    space = grasp_space(name, 2, hand="barrett")
    deepest, where, measured = 0.0, None, 0
    for v in np.linspace(0.0, 1.0, GRID):
        params = space.from_unit(np.array([u, v]))
        try:
            outcome = sim.evaluate(name, params, physics="dynamic")
        except EvaluationError:
            continue
        measured += 1
        if outcome.penetration_m > deepest:
            deepest, where = outcome.penetration_m, params
    return deepest, where, measured


@pytest.fixture(scope="module")
def pool() -> Iterator[ProcessPoolExecutor]:
    # Spawned: PyBullet is not fork-safe. One process a core (a scan's default).
    with ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn")) as p:
        yield p


@pytest.mark.parametrize("name", OBJECT_NAMES)
def test_no_link_sinks_more_than_a_millimetre_into_the_object_at_rest(
    pool: ProcessPoolExecutor, name: str
) -> None:
    rows = list(pool.map(_row, [name] * GRID, np.linspace(0.0, 1.0, GRID)))
    deepest, where, _ = max(rows, key=lambda r: r[0])
    assert sum(r[2] for r in rows) >= 0.8 * GRID * GRID
    assert deepest <= MAX_OVERLAP_M, (name, deepest, where)
