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
    run: Callable[[T], R],
    tasks: Iterable[T],
    processes: int,
    ordered: bool = False,
    what: str | None = None,
) -> list[R]:
    """``run`` on every task, in this process (``processes`` <= 1) or on a spawned pool; the
    results in the order they finish, or with ``ordered`` in the tasks' order. ``what``
    names the stage on a progress line (runs done, rate, ETA)."""
    from graspbo_common.progress import ProgressMeter

    tasks = list(tasks)
    meter = ProgressMeter(len(tasks), what or "", unit="runs", quiet=what is None)
    out: list[R] = []
    if processes <= 1:
        if _SIMULATOR is None:
            _init()
        results: Iterable[R] = (run(t) for t in tasks)
        for r in results:
            out.append(r)
            meter.update(len(out))
        meter.close()
        return out
    with mp.get_context("spawn").Pool(processes, initializer=_init) as pool:
        results = (
            pool.imap(run, tasks, chunksize=1)
            if ordered
            else pool.imap_unordered(run, tasks, chunksize=1)
        )
        for r in results:
            out.append(r)
            meter.update(len(out))
    meter.close()
    return out
