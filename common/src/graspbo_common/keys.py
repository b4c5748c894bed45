"""Zenoh key expressions: the public API of the graspbo services, all in one place.

=====================================================  =========================================
key expression                                         what lives there
=====================================================  =========================================
``graspbo/v1/worker/<worker_id>/alive``                 liveliness token of a worker (lease ~1 s)
``graspbo/v1/worker/<worker_id>/trial``                 queryable of that worker: a ``get`` with a
                                                        :class:`~graspbo_common.protocol.TrialRequest`
                                                        payload is answered by one ``TrialResult``
                                                        or ``TrialError``
``graspbo/v1/worker/<worker_id>/serves``                queryable of that worker: answered by one
                                                        :class:`~graspbo_common.protocol.WorkerInfo`
                                                        (the objectives it evaluates)
``graspbo/v1/run/<run_id>/event``                       the optimiser publishes every trial state
                                                        change of a run (``TrialEvent``)
``graspbo/v1/optimizer/<run_id>/alive``                 liveliness token of a run's optimiser
``graspbo/v1/asset/<sha256>``                           queryable of the optimiser that runs on a
                                                        user's mesh: a ``get`` is answered with its
                                                        bytes (content-addressed: the key is the
                                                        SHA-256 of the reply)
=====================================================  =========================================

Zenoh's ``get`` to a key with several queryables is not a load balancer, so every worker has a
key of its own and the optimiser schedules trials itself.
"""

from __future__ import annotations

import re

from graspbo_common.errors import GraspboError

__all__ = [
    "PREFIX",
    "WORKER_ALIVE_ANY",
    "IdError",
    "asset",
    "optimizer_alive",
    "run_event",
    "valid_id",
    "worker_alive",
    "worker_id_from_key",
    "worker_serves",
    "worker_trial",
]

PREFIX = "graspbo/v1"
WORKER_ALIVE_ANY = f"{PREFIX}/worker/*/alive"
_SHA256 = re.compile(r"^[0-9a-f]{64}$")
_ID = re.compile(r"^[A-Za-z0-9_.-]{1,64}$")
_WORKER_KEY = re.compile(rf"^{PREFIX}/worker/([A-Za-z0-9_.-]{{1,64}})/alive$")


class IdError(GraspboError, ValueError):
    """A worker or run id that cannot name a key (or, for a run, a directory)."""


def valid_id(value: str, what: str = "id") -> str:
    """A worker or run id: 1-64 characters of letters, digits, '_', '.', '-', not only dots
    (a run id names a directory too: '.' and '..' would not be one of its own)."""
    if not _ID.match(value) or not value.strip("."):
        raise IdError(
            f"{what} {value!r} is not valid: use 1-64 letters, digits, '_', '.' or '-' "
            "(not only dots)"
        )
    return value


def worker_alive(worker_id: str) -> str:
    return f"{PREFIX}/worker/{valid_id(worker_id)}/alive"


def worker_trial(worker_id: str) -> str:
    return f"{PREFIX}/worker/{valid_id(worker_id)}/trial"


def worker_serves(worker_id: str) -> str:
    return f"{PREFIX}/worker/{valid_id(worker_id)}/serves"


def run_event(run_id: str) -> str:
    return f"{PREFIX}/run/{valid_id(run_id)}/event"


def optimizer_alive(run_id: str) -> str:
    return f"{PREFIX}/optimizer/{valid_id(run_id)}/alive"


def worker_id_from_key(key: str) -> str | None:
    """The worker id in a liveliness key, or None for any other key."""
    match = _WORKER_KEY.match(key)
    return match.group(1) if match else None


def asset(sha256: str) -> str:
    """The key of a content-addressed asset (a user's mesh): its lower-case hex SHA-256."""
    if not _SHA256.match(sha256):
        raise IdError(f"asset hash {sha256!r} is not a SHA-256: expected 64 lower-case hex digits")
    return f"{PREFIX}/asset/{sha256}"
