"""How many threads the BLAS under NumPy and SciPy may use while the optimiser computes.

``threadpoolctl.threadpool_limits`` finds the loaded BLAS libraries anew on every call, which
costs 0.3-1 ms in a process that has Zenoh and friends loaded: more than a random-strategy
``ask()`` itself. The libraries are found once here and only their thread counts are set per
call (~10 µs). A BLAS library loaded after the first call is not limited.
"""

from __future__ import annotations

from contextlib import AbstractContextManager
from functools import cache
from typing import Any

from threadpoolctl import ThreadpoolController

__all__ = ["blas_threads"]


@cache
def _controller() -> ThreadpoolController:
    return ThreadpoolController()


def blas_threads(limit: int | None) -> AbstractContextManager[Any]:
    """A context in which the BLAS libraries use at most ``limit`` threads (None: as many
    as they like)."""
    return _controller().limit(limits=limit, user_api="blas")
