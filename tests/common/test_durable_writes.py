"""Every file graspbo writes whole-or-not-at-all, with the fault injected at every step of the
write (issue 30, what to build 4; the journal has its own kill-at-every-record tests): the
bytes cut short by a full disk at any length, the rename refused, the clean-up refused too.
After each, the file is the old one or absent (never a part of the new one) and the caller
says why in one line and goes on (or stops with one line, where the file is the run's)."""

from __future__ import annotations

import errno
import hashlib
import json
import logging
from pathlib import Path

import pytest
from graspbo_common import writable
from graspbo_common.writable import write_atomically

OLD, NEW = b"the old content\n", b"a new content, longer than the old one\n"


def _full_disk_after(limit: int):  # type: ignore[no-untyped-def]
    """Path.write_bytes that writes ``limit`` bytes, then fails as a full disk does."""

    def write_bytes(self: Path, data: bytes) -> int:
        with self.open("wb") as out:
            out.write(data[:limit])
        if limit < len(data):
            raise OSError(errno.ENOSPC, "No space left on device")
        return len(data)

    return write_bytes


def _leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.endswith(".partial"))


@pytest.mark.parametrize("limit", [0, 1, len(NEW) // 2, len(NEW) - 1])
@pytest.mark.parametrize("existed", [True, False], ids=["over-an-old-file", "new-file"])
def test_a_write_cut_short_at_any_length_leaves_the_old_file_or_none(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, limit: int, existed: bool
) -> None:
    path = tmp_path / "summary.json"
    if existed:
        path.write_bytes(OLD)
    monkeypatch.setattr(Path, "write_bytes", _full_disk_after(limit))
    assert write_atomically(path, NEW) == "No space left on device"
    assert (path.read_bytes() == OLD) if existed else not path.exists()
    assert _leftovers(tmp_path) == []


def test_a_refused_rename_leaves_the_old_file_and_no_partial(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = tmp_path / "object.obj"
    path.write_bytes(OLD)

    def refuse(self: Path, target: Path) -> Path:
        raise OSError(errno.EROFS, "Read-only file system")

    monkeypatch.setattr(Path, "replace", refuse)
    assert write_atomically(path, NEW) == "Read-only file system"
    assert path.read_bytes() == OLD and _leftovers(tmp_path) == []


def test_a_refused_clean_up_still_leaves_the_old_file_whole(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = tmp_path / "recording-slice.txt"
    path.write_bytes(OLD)
    monkeypatch.setattr(Path, "write_bytes", _full_disk_after(3))
    monkeypatch.setattr(Path, "unlink", lambda self, missing_ok=False: (_ for _ in ()).throw(
        OSError(errno.EIO, "Input/output error")))  # fmt: skip
    assert write_atomically(path, NEW) == "No space left on device"
    assert path.read_bytes() == OLD  # the partial is left beside it, never in its place


def _failing(monkeypatch: pytest.MonkeyPatch, module: object) -> None:
    monkeypatch.setattr(module, "write_atomically", lambda path, data: "No space left on device")


def test_the_runs_object_mesh_that_cannot_be_written_stops_the_run_with_one_line(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from graspbo_optimizer import object_asset

    _failing(monkeypatch, object_asset)
    with pytest.raises(object_asset.ObjectAssetError) as refused:
        object_asset.save_object_asset(tmp_path, NEW)
    assert str(refused.value) == (
        f"cannot write the run's object mesh {tmp_path / 'object.obj'}: No space left on device"
    )
    assert not (tmp_path / "object.obj").exists()


def test_a_mesh_the_workers_cache_cannot_keep_is_served_from_memory(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture
) -> None:
    from graspbo_worker import asset_cache

    data = (Path(__file__).parents[2] / "assets" / "objects" / "cuboid.obj").read_bytes()
    sha = hashlib.sha256(data).hexdigest()
    cache = asset_cache.MeshCache(tmp_path / "cache", fetch=lambda _sha: data)
    _failing(monkeypatch, asset_cache)
    with caplog.at_level(logging.WARNING):
        mesh = cache.mesh(sha, "cuboid")
    assert len(mesh.faces) == 12 and cache.fetched == 1
    assert "kept in memory only" in caplog.text
    assert cache.mesh(sha, "cuboid") is mesh and cache.fetched == 1  # not fetched again
    assert not list((tmp_path / "cache").glob("*.obj"))


def test_convex_parts_the_cache_cannot_keep_are_still_used(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture
) -> None:
    import trimesh
    from graspbo_worker import decomposition

    ring = trimesh.creation.torus(0.03, 0.01, major_sections=24, minor_sections=12)
    vertices, faces = ring.vertices.astype(float), ring.faces.astype("int64")
    parts = decomposition.ConvexParts(tmp_path / "assets", tmp_path / "parts")
    _failing(monkeypatch, decomposition)
    with caplog.at_level(logging.WARNING):
        got = parts.get("f" * 64, vertices, faces)
    assert len(got) >= 2 and "cannot keep convex parts" in caplog.text
    assert not list((tmp_path / "parts").glob("*"))


def test_a_process_list_that_cannot_be_written_keeps_the_last_whole_one(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture
) -> None:
    from graspbo.launch import ProcessList

    path = tmp_path / "processes.json"
    processes = ProcessList()
    processes.write_to(path)
    processes.add(role="worker", pid=101)
    monkeypatch.setattr(Path, "write_bytes", _full_disk_after(5))
    with caplog.at_level(logging.WARNING):
        processes.add(role="worker", pid=102)
    assert json.loads(path.read_text()) == [{"role": "worker", "pid": 101}]
    assert "No space left on device" in caplog.text and _leftovers(tmp_path) == []


def test_a_study_the_disk_cannot_take_keeps_the_old_file_and_says_so(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from graspbo_common.synthetic import SYNTHETIC
    from graspbo_optimizer.optimizer import Optimizer
    from graspbo_optimizer.study import StudyError, load_study

    opt = Optimizer(SYNTHETIC["branin"].space, "random", 0)
    for _ in range(3):
        trial = opt.ask()
        opt.tell(trial.trial, 1.0)
    path = opt.save(tmp_path / "study.jsonl")
    old = path.read_bytes()
    opt.tell(opt.ask().trial, 2.0)
    monkeypatch.setattr(Path, "write_bytes", _full_disk_after(40))
    with pytest.raises(StudyError, match="No space left on device"):
        opt.save(path)
    with pytest.raises(StudyError, match="No space left on device"):
        opt.to_csv(tmp_path / "trials.csv")
    monkeypatch.undo()
    assert path.read_bytes() == old and len(load_study(path).trials) == 3
    assert _leftovers(tmp_path) == [] and not (tmp_path / "trials.csv").exists()


def test_a_config_toml_the_disk_cannot_take_is_a_warning_and_the_run_goes_on(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture
) -> None:
    import argparse

    from graspbo import launch

    parser = argparse.ArgumentParser()
    parser.add_argument("--seed")
    args = argparse.Namespace(parser_of_command=parser, command_line=["--seed", "3"])
    monkeypatch.setattr(Path, "write_bytes", _full_disk_after(3))
    with caplog.at_level(logging.WARNING):
        launch._write_config(args, tmp_path)
    assert "config.toml could not be written: No space left on device" in caplog.text
    assert not (tmp_path / "config.toml").exists() and _leftovers(tmp_path) == []


def test_every_atomic_write_in_the_packages_goes_through_write_atomically() -> None:
    # The callers above are the whole list: a new one must join these tests.
    root = Path(__file__).parents[2]
    callers = sorted(
        str(p.relative_to(root))
        for folder in ("src", "services", "common")
        for p in (root / folder).rglob("*.py")
        if "write_atomically(" in p.read_text() and p.name != "writable.py"
    )
    assert callers == [
        "services/optimizer/src/graspbo_optimizer/object_asset.py",
        "services/optimizer/src/graspbo_optimizer/recording.py",
        "services/optimizer/src/graspbo_optimizer/service.py",
        "services/optimizer/src/graspbo_optimizer/study.py",
        "services/worker/src/graspbo_worker/asset_cache.py",
        "services/worker/src/graspbo_worker/decomposition.py",
        "src/graspbo/launch.py",
    ], callers
    assert writable.write_atomically is write_atomically
