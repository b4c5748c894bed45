"""A run on a user's mesh: the optimiser serves it by hash, workers on other sessions fetch,
check and cache it; bad files, bad hashes and silent optimisers are one-line errors."""

from __future__ import annotations

import hashlib
import json
import subprocess
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import trimesh
from graspbo_common import keys
from graspbo_common.mesh_object import load_mesh_file
from graspbo_common.protocol import (
    ObjectiveSpec,
    TrialError,
    TrialResult,
)
from graspbo_common.zenoh_config import session_config
from launching import one_reply, trial_request, wait_for_worker
from support import GRASPBO

from graspbo.launch import free_port, stop_processes


def _grasp(session: Any, worker_id: str, objective: ObjectiveSpec) -> TrialResult | TrialError:
    """One grasp the worker is asked for (long enough a wait for its fetch to time out)."""
    payload = trial_request(objective, {"distance_m": 0.01, "offset_m": 0.0})
    return one_reply(session, worker_id, payload, timeout=30.0)


def _standing_torus(path: Path) -> Path:
    """A ring stood on its edge, hole towards the hand: not one of the built-in objects."""
    ring = trimesh.creation.torus(major_radius=0.03, minor_radius=0.011)
    ring.apply_transform(trimesh.transformations.rotation_matrix(1.5707963, [1.0, 0.0, 0.0]))
    ring.export(path)
    return path


@pytest.fixture
def router() -> Iterator[tuple[Any, str]]:
    import zenoh

    endpoint = f"tcp/127.0.0.1:{free_port()}"
    session = zenoh.open(session_config("router", listen=[endpoint]))
    try:
        yield session, endpoint
    finally:
        session.close()


@pytest.fixture
def workers(tmp_path: Path) -> Iterator[list[subprocess.Popen[bytes]]]:
    started: list[subprocess.Popen[bytes]] = []
    yield started
    stop_processes([("worker", proc) for proc in started], grace_s=10.0)


def _start_worker(
    workers: list[subprocess.Popen[bytes]], endpoint: str, worker_id: str, cache: Path, log: Path
) -> None:
    workers.append(
        subprocess.Popen(
            [GRASPBO, "worker", "--connect", endpoint, "--id", worker_id,
             "--asset-cache", str(cache), "--asset-timeout", "2"],
            stdout=log.open("wb"),
            stderr=subprocess.STDOUT,
        )
    )  # fmt: skip


def test_workers_started_before_the_run_fetch_the_mesh_by_hash(
    tmp_path: Path, router: tuple[Any, str], workers: list[subprocess.Popen[bytes]]
) -> None:
    session, endpoint = router
    mesh = _standing_torus(tmp_path / "ring.stl")
    caches = [tmp_path / "cache-a", tmp_path / "cache-b"]
    for name, cache in zip(("wa", "wb"), caches, strict=True):
        _start_worker(workers, endpoint, name, cache, tmp_path / f"{name}.log")
    for name in ("wa", "wb"):
        wait_for_worker(session, name)
    assert not any(c.exists() and any(c.iterdir()) for c in caches)  # empty before the run
    done = subprocess.run(
        [GRASPBO, "optimizer", "--connect", endpoint, "--object-file", str(mesh),
         "--max-trials", "10", "--out", str(tmp_path / "runs"), "--json", "--quiet",
         "--no-record"],
        capture_output=True, text=True, timeout=300, check=False,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    summary = json.loads(done.stdout)
    assert summary["counts"]["complete"] == 10, summary
    run_dir = next((tmp_path / "runs").iterdir())
    asset = (run_dir / "object.obj").read_bytes()
    sha = hashlib.sha256(asset).hexdigest()
    assert sha == load_mesh_file(mesh).mesh.sha256
    records = [json.loads(line) for line in (run_dir / "trials.jsonl").read_text().splitlines()]
    assert records[0]["settings"]["objective"]["object_sha256"] == sha
    assert records[0]["settings"]["objective"]["object"] == "ring"
    served_by = {r["worker"] for r in records if r.get("event") == "completed"}
    assert served_by == {"wa", "wb"}, served_by
    for cache in caches:  # each fetched it once, checked and kept it
        assert (cache / f"{sha}.obj").read_bytes() == asset


def _worker_with_cache(
    tmp_path: Path, router: tuple[Any, str], workers: list[subprocess.Popen[bytes]]
) -> Any:
    session, endpoint = router
    _start_worker(workers, endpoint, "w-mesh", tmp_path / "cache", tmp_path / "w.log")
    wait_for_worker(session, "w-mesh")
    return session


def test_a_hash_nobody_serves_is_an_error_reply_saying_so(
    tmp_path: Path, router: tuple[Any, str], workers: list[subprocess.Popen[bytes]]
) -> None:
    session = _worker_with_cache(tmp_path, router, workers)
    spec = ObjectiveSpec("grasp", object="ghost", object_sha256="ab" * 32)
    reply = _grasp(session, "w-mesh", spec)
    assert isinstance(reply, TrialError) and reply.kind == "bad_request"
    # C3 of issue 30: with nothing serving the key the query ends at once; this said "no
    # answer within 2 s" (the worker's --asset-timeout) without having waited.
    assert "cannot fetch mesh abababababab" in reply.error
    assert f"no reply: nothing answers on {keys.asset('ab' * 32)}" in reply.error, reply.error
    assert "\n" not in reply.error
    # ... and the worker goes on serving.
    good = _grasp(session, "w-mesh", ObjectiveSpec("grasp", object="sphere"))
    assert isinstance(good, TrialResult)


def test_bytes_that_do_not_match_the_hash_are_refused_and_not_cached(
    tmp_path: Path, router: tuple[Any, str], workers: list[subprocess.Popen[bytes]]
) -> None:
    session = _worker_with_cache(tmp_path, router, workers)
    good = load_mesh_file(_standing_torus(tmp_path / "ring.stl"))
    wrong = good.asset.replace(b"v ", b"v  ", 1)  # another file claiming the same name
    queryable = session.declare_queryable(
        keys.asset(good.mesh.sha256), lambda q: q.reply(q.key_expr, wrong)
    )
    try:
        spec = ObjectiveSpec("grasp", object="ring", object_sha256=good.mesh.sha256)
        reply = _grasp(session, "w-mesh", spec)
    finally:
        queryable.undeclare()
    assert isinstance(reply, TrialError) and reply.kind == "bad_request"
    assert "not the object the request names" in reply.error
    assert not (tmp_path / "cache" / f"{good.mesh.sha256}.obj").exists()
    bad_name = ObjectiveSpec("grasp", object="x", object_sha256="../../etc/passwd")
    reply = _grasp(session, "w-mesh", bad_name)
    assert isinstance(reply, TrialError) and "is not a SHA-256" in reply.error


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda p: trimesh.creation.icosphere(radius=30.0).export(p), "wrong units?"),
        (lambda p: p.write_bytes(b""), "is empty"),
        (lambda p: p.write_bytes(b"solid x\n facet nonsense\n"), "mesh file"),
    ],
)
def test_a_bad_mesh_file_is_one_line_before_anything_starts(
    tmp_path: Path, make: Any, message: str
) -> None:
    path = tmp_path / "object.stl"
    make(path)
    done = subprocess.run(
        [GRASPBO, "run", "--object-file", str(path), "--out", str(tmp_path / "runs")],
        capture_output=True, text=True, timeout=120, check=False,
    )  # fmt: skip
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], done.stderr
    assert "Traceback" not in done.stderr
    assert not (tmp_path / "runs").exists() or not any((tmp_path / "runs").iterdir())


def test_a_resume_without_the_runs_mesh_is_refused_and_keeps_its_trials(tmp_path: Path) -> None:
    mesh = _standing_torus(tmp_path / "ring.stl")
    first = subprocess.run(
        [GRASPBO, "run", "--object-file", str(mesh), "--max-trials", "4", "--out",
         str(tmp_path / "runs"), "--quiet", "--no-record"],
        capture_output=True, text=True, timeout=300, check=False,
    )  # fmt: skip
    assert first.returncode == 0, first.stderr
    run_dir = next((tmp_path / "runs").iterdir())
    journal = (run_dir / "trials.jsonl").read_bytes()
    (run_dir / "object.obj").write_bytes(b"v 0 0 0\n")  # damaged since
    again = subprocess.run(
        [GRASPBO, "run", "--resume", str(run_dir), "--max-trials", "8", "--quiet"],
        capture_output=True, text=True, timeout=300, check=False,
    )  # fmt: skip
    assert again.returncode == 2, again.stderr
    assert "is not the one its journal names" in again.stderr
    assert "Traceback" not in again.stderr
    assert (run_dir / "trials.jsonl").read_bytes() == journal  # its four trials, untouched
    events = [json.loads(line).get("event") for line in journal.splitlines()]
    assert events.count("completed") == 4
    refused = subprocess.run(
        [GRASPBO, "run", "--resume", str(run_dir), "--object-file", str(mesh)],
        capture_output=True, text=True, timeout=120, check=False,
    )  # fmt: skip
    assert refused.returncode == 2 and "--object-file names a new run" in refused.stderr
