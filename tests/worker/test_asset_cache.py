"""The worker's mesh cache on a disk it cannot write: the mesh still serves the trial, from
memory, with a warning, and nothing half-written is left behind."""

from __future__ import annotations

import logging
from pathlib import Path

import pytest
import trimesh
from graspbo_common.mesh_object import load_mesh_file
from graspbo_worker.asset_cache import MeshCache


def _asset(tmp_path: Path) -> tuple[str, bytes]:
    path = tmp_path / "box.stl"
    trimesh.creation.box((0.05, 0.04, 0.06)).export(path)
    loaded = load_mesh_file(path)
    return loaded.mesh.sha256, loaded.asset


def test_a_fetched_mesh_is_cached_by_its_hash(tmp_path: Path) -> None:
    sha, data = _asset(tmp_path)
    cache = MeshCache(tmp_path / "cache", fetch=lambda _: data)
    assert cache.mesh(sha, "box").sha256 == sha
    assert (tmp_path / "cache" / f"{sha}.obj").read_bytes() == data
    assert [p.name for p in (tmp_path / "cache").iterdir()] == [f"{sha}.obj"]
    # A second worker on this host reads it from there, without the network.
    assert MeshCache(tmp_path / "cache").mesh(sha, "box").sha256 == sha


@pytest.mark.parametrize("fault", ["folder", "file"])
def test_a_cache_that_cannot_be_written_costs_a_warning_not_the_trial(
    tmp_path: Path, fault: str, caplog: pytest.LogCaptureFixture
) -> None:
    sha, data = _asset(tmp_path)
    if fault == "folder":  # the folder cannot be made: a file stands in its way
        (tmp_path / "taken").write_text("")
        folder = tmp_path / "taken" / "cache"
    else:  # the folder is there, but the mesh's name in it is a folder with something in it
        folder = tmp_path / "cache"
        (folder / f"{sha}.obj").mkdir(parents=True)
        (folder / f"{sha}.obj" / "x").write_text("")
    cache = MeshCache(folder, fetch=lambda _: data)
    with caplog.at_level(logging.WARNING, logger="graspbo.worker"):
        mesh = cache.mesh(sha, "box")
    assert mesh.sha256 == sha and cache.fetched == 1
    (warning,) = [r.getMessage() for r in caplog.records]
    assert warning.startswith(f"cannot cache mesh {folder / f'{sha}.obj'} (")
    assert warning.endswith("): kept in memory only")
    assert not list(tmp_path.rglob("*.partial"))
    # Kept in memory: the next trial does not fetch it again.
    assert cache.mesh(sha, "box") is mesh and cache.fetched == 1
