"""The user meshes a worker has been asked to grasp: fetched once by hash, checked, kept.

A trial request on a user's mesh names it by the SHA-256 of its canonical asset
(:mod:`graspbo_common.mesh_object`). The worker looks for it in memory, then in its cache
folder (``<dir>/<sha256>.obj``, checked again on reading: a torn or altered file is fetched
anew), then asks the network (the run's optimiser serves it). What arrives must hash to the
name it was asked by; anything else is an error reply for that trial, and the worker goes on.
A cache it cannot write (a full disk, a read-only folder) costs a warning, not the trial.
"""

from __future__ import annotations

import contextlib
import hashlib
import logging
import os
from collections.abc import Callable
from pathlib import Path

from graspbo_common import keys
from graspbo_common.errors import GraspboError
from graspbo_common.keys import IdError
from graspbo_common.mesh_object import MeshFileError, MeshObject, mesh_from_asset
from graspbo_common.writable import write_atomically

__all__ = ["AssetError", "AssetFetchError", "MeshCache", "default_cache_dir"]

log = logging.getLogger("graspbo.worker")


class AssetError(GraspboError, ValueError):
    """A user's mesh that cannot be had or is not what its hash says."""


class AssetFetchError(AssetError):
    """Nobody answered for an asset (no optimiser serves it, or it timed out)."""


def default_cache_dir() -> Path:
    """``$GRASPBO_ASSET_CACHE``, else ``$XDG_CACHE_HOME/graspbo/assets`` (``~/.cache``)."""
    explicit = os.environ.get("GRASPBO_ASSET_CACHE")
    if explicit:
        return Path(explicit)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "graspbo" / "assets"


Fetch = Callable[[str], bytes]


class MeshCache:
    def __init__(self, directory: Path | None = None, fetch: Fetch | None = None) -> None:
        self.directory = directory if directory is not None else default_cache_dir()
        self.fetch = fetch
        self._meshes: dict[str, MeshObject] = {}
        self.fetched = 0  # how many came over the network (the rest from memory or disk)

    def mesh(self, sha256: str, name: str) -> MeshObject:
        """The mesh named by ``sha256`` (display name ``name``), or :class:`AssetError`."""
        known = self._meshes.get(sha256)
        if known is not None:
            return known
        try:
            keys.asset(sha256)  # a hash names a file here: nothing else may
        except IdError as exc:
            raise AssetError(str(exc)) from None
        data = self._read_cached(sha256)
        if data is None:
            data = self._fetched(sha256)
            self._store(sha256, data)
        try:
            mesh = mesh_from_asset(data, name, sha256, what=f"mesh {sha256[:12]}… of {name!r}")
        except MeshFileError as exc:
            raise AssetError(str(exc)) from None
        self._meshes[sha256] = mesh
        return mesh

    def _path(self, sha256: str) -> Path:
        return self.directory / f"{sha256}.obj"

    def _read_cached(self, sha256: str) -> bytes | None:
        path = self._path(sha256)
        try:
            data = path.read_bytes()
        except OSError:
            return None
        if hashlib.sha256(data).hexdigest() == sha256:
            return data
        log.warning("cached mesh %s does not match its hash: fetching it again", path)
        with contextlib.suppress(OSError):
            path.unlink()
        return None

    def _fetched(self, sha256: str) -> bytes:
        if self.fetch is None:
            raise AssetFetchError(
                f"mesh {sha256[:12]}… is not in the cache {self.directory} and this worker "
                "has no network to fetch it from"
            )
        data = self.fetch(sha256)
        self.fetched += 1
        digest = hashlib.sha256(data).hexdigest()
        if digest != sha256:
            raise AssetError(
                f"mesh {sha256[:12]}… arrived as {len(data)} bytes that hash to {digest[:12]}…: "
                "not the object the request names"
            )
        return data

    def _store(self, sha256: str, data: bytes) -> None:
        path = self._path(sha256)
        try:
            self.directory.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            failure: str | None = exc.strerror or str(exc)
        else:
            # Atomic: another worker on this host may read it now.
            failure = write_atomically(path, data)
        if failure is not None:
            log.warning("cannot cache mesh %s (%s): kept in memory only", path, failure)
