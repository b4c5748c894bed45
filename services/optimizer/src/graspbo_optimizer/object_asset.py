"""The run's own object mesh: kept in the run folder and served to workers by its hash.

A run on a user's mesh (``--object-file``) names it in every trial request by the SHA-256 of
its canonical asset (:mod:`graspbo_common.mesh_object`). The optimiser keeps those bytes as
``<run_dir>/object.obj`` (so ``--resume`` serves the same object without the user's file)
and answers every ``get`` on :func:`graspbo_common.keys.asset` with them: a worker on any
host fetches the object once, checks the hash and caches it.
"""

from __future__ import annotations

import contextlib
import hashlib
import logging
from collections.abc import Iterator
from pathlib import Path

import zenoh
from graspbo_common import keys
from graspbo_common.errors import GraspboError
from graspbo_common.mesh_object import MAX_ASSET_BYTES
from graspbo_common.writable import write_atomically

__all__ = ["OBJECT_ASSET", "ObjectAssetError", "load_object_asset", "save_object_asset", "serve"]

log = logging.getLogger("graspbo.optimizer")

OBJECT_ASSET = "object.obj"


class ObjectAssetError(GraspboError, RuntimeError):
    """The run's object mesh cannot be kept or found (one line: where and why)."""


def save_object_asset(run_dir: Path, data: bytes) -> None:
    """Write the asset whole or not at all (a full disk must not leave half a mesh)."""
    path = Path(run_dir) / OBJECT_ASSET
    failure = write_atomically(path, data)
    if failure is not None:
        raise ObjectAssetError(f"cannot write the run's object mesh {path}: {failure}")


def load_object_asset(run_dir: Path, sha256: str) -> bytes:
    """The run's asset, checked against the hash its trial requests name."""
    path = Path(run_dir) / OBJECT_ASSET
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise ObjectAssetError(
            f"the run's object mesh {path} cannot be read ({exc.strerror or exc}): the run "
            "names a user's mesh and its workers fetch it from here"
        ) from None
    digest = hashlib.sha256(data).hexdigest()
    if digest != sha256 or len(data) > MAX_ASSET_BYTES:
        raise ObjectAssetError(
            f"the run's object mesh {path} is not the one its journal names (sha256 "
            f"{digest[:12]}…, expected {sha256[:12]}…)"
        )
    return data


@contextlib.contextmanager
def serve(session: zenoh.Session, sha256: str, data: bytes) -> Iterator[None]:
    """Answer every query on the asset's key with its bytes while the block runs."""

    def answer(query: zenoh.Query) -> None:
        try:
            query.reply(query.key_expr, data)
        except Exception as exc:  # a caller gone in between: nothing to answer
            log.warning("could not send the object mesh to a worker: %s", exc)

    with session.declare_queryable(keys.asset(sha256), answer):
        yield
