"""In-process experiment runs on all cores: one grasp simulator per process.

PyBullet is not fork-safe, so runs go to processes started with ``spawn``, each building
its own :class:`GraspSimulator` with one BLAS thread (one process per core already).
"""

from __future__ import annotations

import multiprocessing as mp
from collections.abc import Callable, Iterable
from typing import Any, TypeVar

__all__ = ["map_runs", "simulator"]

T = TypeVar("T")
R = TypeVar("R")
_SIMULATOR: Any = None


def _init() -> None:
    global _SIMULATOR
    from graspbo_worker.simulator import GraspSimulator
    from threadpoolctl import threadpool_limits

    threadpool_limits(limits=1)
    _SIMULATOR = GraspSimulator()


def simulator() -> Any:
    """This process's simulator (made by :func:`map_runs`)."""
    if _SIMULATOR is None:
        raise RuntimeError("no simulator in this process: run through map_runs()")
    return _SIMULATOR


def map_runs(
    run: Callable[[T], R], tasks: Iterable[T], processes: int, ordered: bool = False
) -> list[R]:
    """``run`` on every task, in this process (``processes`` <= 1) or on a spawned pool; the
    results in the order they finish, or with ``ordered`` in the tasks' order."""
    tasks = list(tasks)
    if processes <= 1:
        if _SIMULATOR is None:
            _init()
        return [run(t) for t in tasks]
    with mp.get_context("spawn").Pool(processes, initializer=_init) as pool:
        if ordered:
            return pool.map(run, tasks, chunksize=1)
        return list(pool.imap_unordered(run, tasks, chunksize=1))
