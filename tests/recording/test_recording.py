"""The Rerun recording of real runs (real workers, real Zenoh), read back from the file."""

from __future__ import annotations

import json
import os
import re
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from recorded_runs import QUIET, Run, start
from support import run_graspbo

rr_chunk = pytest.importorskip("rerun.chunk")
# A viewer's --save file has no footer; the reader then scans it whole, which is what we want.
pytestmark = pytest.mark.filterwarnings("ignore:RRD file has no footer")

RERUN = str(Path(sys.executable).with_name("rerun"))
SPHERE = ("--objective", "grasp", "--object", "sphere", "--workers", "2", "--stop-ei", "0")


@pytest.fixture(scope="module")
def out(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("recordings")


@pytest.fixture(scope="module")
def run_1d(out: Path) -> Run:
    return start(out, "one-d", *SPHERE, "--dims", "1", "--max-trials", "10", "--seed", "1")


@pytest.fixture(scope="module")
def run_2d(out: Path) -> Run:
    return start(
        out,
        "two-d",
        *SPHERE,
        "--dims",
        "2",
        "--max-trials",
        "12",
        "--record-every",
        "4",
        "--incumbent",
        "posterior_mean",
    )


def chunks(path: Path, entity: str, component: str | None = None) -> Iterator[Any]:
    stream = rr_chunk.RrdReader(path).stream()
    if component is None:
        yield from stream.filter(content=entity).to_chunks()
    else:
        yield from stream.filter(content=entity, components=component).to_chunks()


def rows(path: Path, entity: str, component: str) -> list[tuple[int | None, Any]]:
    """(trial, value) of every row of ``entity`` that has ``component``, in file order."""
    out = []
    for chunk in chunks(path, entity, component):
        batch = chunk.to_record_batch()
        trials = (
            batch.column("trial").to_pylist()
            if "trial" in batch.schema.names
            else [None] * batch.num_rows
        )
        out += list(zip(trials, batch.column(component).to_pylist(), strict=True))
    return out


def entity_paths(path: Path) -> set[str]:
    return {c.entity_path for c in rr_chunk.RrdReader(path).stream().to_chunks()}


def test_recording_passes_rerun_verify(run_1d: Run, run_2d: Run) -> None:
    for run in (run_1d, run_2d):
        done = subprocess.run(
            [RERUN, "rrd", "verify", str(run.recording)],
            capture_output=True,
            text=True,
            check=False,
        )
        assert done.returncode == 0, done.stderr


def test_a_finished_recording_is_compacted(run_2d: Run) -> None:
    done = subprocess.run(
        [RERUN, "rrd", "stats", str(run_2d.recording)], capture_output=True, text=True, check=True
    )
    text = done.stdout + done.stderr
    bound = int(re.search(r"theoretical lower bound:\s+(\d+)", text).group(1))  # type: ignore[union-attr]
    effective = int(re.search(r"effective:\s+(\d+)", text).group(1))  # type: ignore[union-attr]
    assert effective <= 2 * bound, text


def test_compaction_that_fails_leaves_the_file_as_written(tmp_path: Path) -> None:
    from graspbo_optimizer.rerun_writer import optimize_file

    path = tmp_path / "recording.rrd"
    path.write_bytes(b"not a recording")
    problem = optimize_file(path)
    assert problem is not None and "rerun rrd optimize" in problem
    assert path.read_bytes() == b"not a recording"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["recording.rrd"]


def test_recording_id_is_the_run_id(run_1d: Run) -> None:
    (store,) = rr_chunk.RrdReader(run_1d.recording).recordings()
    assert (store.application_id, store.recording_id) == ("graspbo", "one-d")


def test_one_quality_row_per_completed_trial_with_the_journals_value(run_1d: Run) -> None:
    quality = rows(run_1d.recording, "/metrics/quality", "Scalars:scalars")
    assert len(quality) == len(run_1d.completed) == 10
    assert {t: v[0] for t, v in quality} == {t: r["value"] for t, r in run_1d.completed.items()}
    best = rows(run_1d.recording, "/metrics/best_so_far", "Scalars:scalars")
    assert len(best) == 10
    assert max(v[0] for _, v in best) == run_1d.summary["best"]["value"]


def test_the_scene_the_series_the_model_and_the_events_are_recorded(run_1d: Run) -> None:
    workers = {r["worker"] for r in run_1d.completed.values()}
    expected = {
        "/world/object",
        "/world/hand/boxes",
        "/world/hand/capsules",
        "/world/hand/cylinders",
        "/world/contacts/points",
        "/world/contacts/normals",
        "/world/contacts/friction_cones",
        "/world/pose",
        "/metrics/quality",
        "/metrics/best_so_far",
        "/metrics/acquisition",
        "/metrics/hyperparameters",
        "/model/curves",
        "/model/band",
        "/model/observations",
        "/events",
        # Launched workers are named <run id>-w<k>: the recording calls them w<k>.
        *(f"/metrics/evaluation_s/{w.removeprefix('one-d-')}" for w in workers),
    }
    assert expected <= entity_paths(run_1d.recording)


def test_touching_grasps_have_their_contacts_normals_and_cones(run_1d: Run) -> None:
    n_trials = run_1d.summary["counts"]["trials"]
    points = {
        t: len(v)
        for t, v in rows(run_1d.recording, "/world/contacts/points", "Points3D:positions")
        if t < n_trials  # the best grasp is drawn again when the run stops
    }
    cones = {
        t: len(v)
        for t, v in rows(run_1d.recording, "/world/contacts/friction_cones", "LineStrips3D:strips")
        if t < n_trials
    }
    contacts = {t: r["diagnostics"]["n_contacts"] for t, r in run_1d.completed.items()}
    assert any(n > 0 for n in contacts.values()), "no trial touched the sphere"
    assert points == contacts
    # Eight edges and one ring per contact.
    assert cones == {t: 9 * n for t, n in contacts.items()}


def test_the_hand_is_drawn_for_every_completed_grasp(run_1d: Run) -> None:
    capsules = [
        len(v)
        for t, v in rows(run_1d.recording, "/world/hand/capsules", "Capsules3D:lengths")
        if t < run_1d.summary["counts"]["trials"]
    ]
    assert capsules == [6] * 10  # three fingers, two links each


@pytest.fixture(scope="module")
def run_parallel(out: Path) -> Run:
    return start(
        out, "jaws", "--object", "cuboid", "--hand", "parallel", "--workers", "2",
        "--stop-ei", "0", "--max-trials", "6", "--seed", "3",
    )  # fmt: skip


def test_a_parallel_gripper_run_draws_its_own_hand(run_parallel: Run) -> None:
    from graspbo_optimizer.grasp_scene import hand_primitives
    from graspbo_optimizer.recording import assets_dir

    header = run_parallel.journal[0]
    assert header["settings"]["objective"]["hand"] == "parallel"
    urdf = hand_primitives((assets_dir() / "hand" / "parallel_jaw.urdf").read_text())
    assert {p.link for p in urdf} == {
        "palm",
        "left_finger",
        "left_pad",
        "right_finger",
        "right_pad",
    }
    expected = sorted(tuple(round(s / 2, 6) for s in p.size_m) for p in urdf)
    n_trials = run_parallel.summary["counts"]["trials"]
    drawn = [
        (t, v)
        for t, v in rows(run_parallel.recording, "/world/hand/boxes", "Boxes3D:half_sizes")
        if t < n_trials
    ]
    assert len(drawn) == len(run_parallel.completed) == 6
    for _, half_sizes in drawn:  # the palm, two fingers and two pads, every trial
        assert sorted(tuple(round(x, 6) for x in h) for h in half_sizes) == expected
    capsules = rows(run_parallel.recording, "/world/hand/capsules", "Capsules3D:lengths")
    assert all(len(v) == 0 for _, v in capsules)  # no Barrett links


def test_the_default_blueprint_is_stored(run_1d: Run, run_2d: Run) -> None:
    for run, n_2d in ((run_1d, 1), (run_2d, 3)):
        reader = rr_chunk.RrdReader(run.recording)
        (blueprint,) = reader.blueprints()
        kinds: list[str] = []
        for chunk in reader.stream(store=blueprint).to_chunks():
            batch = chunk.to_record_batch()
            if "ViewBlueprint:class_identifier" in batch.schema.names:
                kinds += batch.column("ViewBlueprint:class_identifier").to_pylist()
        kinds = [k[0] if isinstance(k, list) else k for k in kinds]
        assert kinds.count("3D") == 1
        assert kinds.count("TextLog") == 1
        assert kinds.count("TimeSeries") >= 3
        assert kinds.count("2D") == n_2d


def test_events_log_workers_and_the_stop_reason(run_1d: Run) -> None:
    texts = [v for _, v in rows(run_1d.recording, "/events", "TextLog:text")]
    texts = [t[0] if isinstance(t, list) else t for t in texts]
    for worker in run_1d.summary["workers_seen"]:
        assert f"worker {worker.removeprefix('one-d-')} ({worker}) joined" in texts
    assert any(t.startswith("run stopped by budget after 10 trials") for t in texts)
    # Each completion at INFO, quality and force closure first, the short worker name last.
    levels = [v for _, v in rows(run_1d.recording, "/events", "TextLog:level")]
    level_of = dict(zip(texts, [v[0] if isinstance(v, list) else v for v in levels], strict=True))
    for trial, record in run_1d.completed.items():
        (line,) = [t for t in texts if t.startswith(f"trial {trial}: quality ")]
        assert level_of[line] == "INFO"
        assert "force closure" in line.split(",")[1]
        assert line.endswith(" s)") and f"({record['worker'].removeprefix('one-d-')}, " in line
        assert "one-d-" not in line


@pytest.fixture(scope="module")
def run_ubo(out: Path) -> Run:
    args = ("--strategy", "ubo", "--noise-position-m", "0.002", "--max-trials", "10")
    return start(out, "ubo", *SPHERE, "--dims", "2", *args)


def test_the_reported_grasp_is_drawn_and_named_at_the_end(
    run_1d: Run, run_2d: Run, run_ubo: Run
) -> None:
    for run, which, rule in (
        (run_1d, "best", "observed"),
        (run_2d, "reported", "posterior_mean"),
        (run_ubo, "reported", "unscented_mean"),
    ):
        chosen = run.summary["incumbent"]
        assert chosen["rule"] == rule
        assert chosen["value"] == run.completed[chosen["trial"]]["value"]
        assert run.journal[-1]["incumbent"] == chosen
        texts = [v for _, v in rows(run.recording, "/events", "TextLog:text")]
        texts = [t[0] if isinstance(t, list) else t for t in texts]
        assert f"the scene shows the {which} grasp, trial {chosen['trial']}" in texts
    # A UBO run ends with the model maps too, as a BO run does.
    times = [t for t, _ in rows(run_ubo.recording, "/model/mean/map", "DepthImage:buffer")]
    assert times and max(times) == 10


def test_a_ubo_run_draws_its_unscented_mean_and_ei_beside_the_gp_maps(
    run_2d: Run, run_ubo: Run
) -> None:
    gp_times = [t for t, _ in rows(run_ubo.recording, "/model/mean/map", "DepthImage:buffer")]
    for key in ("unscented_mean", "unscented_ei"):
        maps = rows(run_ubo.recording, f"/model/{key}/map", "DepthImage:buffer")
        assert [t for t, _ in maps] == gp_times, key
        assert not rows(run_2d.recording, f"/model/{key}/map", "DepthImage:buffer"), key


def test_1d_model_has_mean_band_and_ei_along_the_parameter(run_1d: Run) -> None:
    curves = rows(run_1d.recording, "/model/curves", "LineStrips2D:strips")
    band = rows(run_1d.recording, "/model/band", "LineStrips2D:strips")
    observed = rows(run_1d.recording, "/model/observations", "Points2D:positions")
    assert len(curves) == len(band) == len(observed) >= 5
    final = [v for t, v in observed if t == 10]
    assert len(final) == 1 and len(final[0]) == 10  # the final model sees every trial
    # Mean and EI along 201 grid points; while proposing, a third strip marks the next trial.
    assert all(len(s[0]) == len(s[1]) == 201 for _, s in curves)
    assert all(len(s) == (2 if t == 10 else 3) for t, s in curves)
    assert all(len(strips) == 201 for _, strips in band)


def test_2d_heat_maps_every_k_trials_and_at_the_end(run_2d: Run) -> None:
    for key in ("mean", "sd", "ei"):
        times = sorted(
            t for t, _ in rows(run_2d.recording, f"/model/{key}/map", "DepthImage:buffer")
        )
        assert 8 in times and times[-1] == 12 and set(times) <= {0, 4, 8, 12}, times
    points = dict(rows(run_2d.recording, "/model/points", "Points2D:positions"))
    assert len(points[12]) == 12  # every trial observed, none pending, no next one


def test_a_2d_run_draws_its_maps_whole_without_a_slice(run_2d: Run) -> None:
    paths = entity_paths(run_2d.recording)
    assert "/model/mean/map" in paths and "/model/slice" not in paths
    ((key,),) = [v for _, v in rows(run_2d.recording, "/model/mean/axes/key", "Points2D:labels")]
    assert key == "white: observed, grey: running, red: next"
    colours = dict(rows(run_2d.recording, "/model/points", "Points2D:colors"))
    assert set(colours[12]) == {0xFFFFFFFF}  # white, no incumbent marked


def test_resume_writes_a_second_file_of_the_same_recording(out: Path) -> None:
    first = start(out, "resumed", *SPHERE, "--dims", "1", "--max-trials", "4")
    done = run_graspbo(
        "run", "--resume", str(first.run_dir), "--max-trials", "7", "--workers", "2", *QUIET
    )
    assert done.returncode == 0, done.stderr
    second = first.run_dir / "recording-2.rrd"
    (store,) = rr_chunk.RrdReader(second).recordings()
    assert store.recording_id == "resumed"
    before = rows(first.recording, "/metrics/quality", "Scalars:scalars")
    after = rows(second, "/metrics/quality", "Scalars:scalars")
    assert sorted(t for t, _ in before) == [0, 1, 2, 3]
    assert sorted(t for t, _ in after) == [4, 5, 6]


def test_no_record_writes_no_recording(out: Path) -> None:
    run = start(out, "silent", *SPHERE, "--dims", "1", "--max-trials", "2", "--no-record")
    assert run.summary["counts"]["complete"] == 2
    assert not list(run.run_dir.glob("*.rrd"))
    roles = [p["role"] for p in json.loads((run.run_dir / "processes.json").read_text())]
    assert "recording-writer" not in roles


def test_the_writer_is_listed_with_the_processes_and_gone_at_the_end(run_1d: Run) -> None:
    processes = json.loads((run_1d.run_dir / "processes.json").read_text())
    writers = [p for p in processes if p["role"] == "recording-writer"]
    assert len(writers) == 1
    assert [p["role"] for p in processes].count("worker") == 2
    with pytest.raises(ProcessLookupError):
        os.kill(writers[0]["pid"], 0)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_rerun_connect_streams_live_while_writing_the_file(out: Path, tmp_path: Path) -> None:
    import rerun_cli

    port = free_port()
    live = tmp_path / "live.rrd"
    # The viewer's binary itself (the `rerun` script would leave it running when stopped).
    viewer = subprocess.Popen(
        [
            str(Path(rerun_cli.__file__).with_name("rerun")),
            "--bind",
            "127.0.0.1",
            "--port",
            str(port),
            "--save",
            str(live),
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline:
            try:
                socket.create_connection(("127.0.0.1", port), timeout=0.5).close()
                break
            except OSError:
                time.sleep(0.1)
        url = f"rerun+http://127.0.0.1:{port}/proxy"
        run = start(
            out, "live", *SPHERE, "--dims", "1", "--max-trials", "4", "--rerun-connect", url
        )
    finally:
        viewer.send_signal(signal.SIGINT)  # the viewer finishes its file on Ctrl-C
        try:
            viewer.wait(timeout=10)
        except subprocess.TimeoutExpired:
            viewer.kill()
            viewer.wait()
    for path in (run.recording, live):
        (store,) = rr_chunk.RrdReader(path).recordings()
        assert store.recording_id == "live"
        assert sorted(t for t, _ in rows(path, "/metrics/quality", "Scalars:scalars")) == [
            0,
            1,
            2,
            3,
        ]


def test_rerun_connect_without_a_viewer_is_a_one_line_error(out: Path) -> None:
    port = free_port()
    url = f"rerun+http://127.0.0.1:{port}/proxy"
    done = run_graspbo("run", *SPHERE, "--dims", "1", "--out", str(out), "--rerun-connect", url)
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [
        f"graspbo run: error: no Rerun viewer at {url} ([Errno 111] Connection refused): "
        f"start one with `rerun --port {port}` (or `rerun --serve-web` "
        "on a machine without a display), or drop --rerun-connect"
    ]


def test_a_three_parameter_function_gets_slice_maps_and_no_scene(out: Path) -> None:
    run = start(
        out,
        "three-d",
        "--objective",
        "hartmann3",
        "--workers",
        "2",
        "--stop-ei",
        "0",
        "--max-trials",
        "8",
    )
    paths = entity_paths(run.recording)
    assert len(rows(run.recording, "/metrics/quality", "Scalars:scalars")) == 8
    assert "/metrics/acquisition" in paths
    # The model on the slice through the incumbent (tests/recording/test_recording_slices.py);
    # a function is no grasp: no scene.
    assert {"/model/mean/map", "/model/ei/map", "/model/slice"} <= paths
    assert not any(p.startswith("/world") for p in paths)


def test_a_run_on_a_users_mesh_draws_that_mesh(out: Path) -> None:
    import numpy as np
    import trimesh

    path = out / "capsule.stl"
    capsule = trimesh.creation.capsule(height=0.05, radius=0.02, count=[24, 12])
    capsule.apply_scale([1.0, 0.8, 1.0])  # an oval section: none of the built-in objects
    capsule.export(path)
    run = start(out, "mesh", "--object-file", str(path), "--max-trials", "4", "--stop-ei", "0")
    asset = (run.run_dir / "object.obj").read_text()
    vertices = [line for line in asset.splitlines() if line.startswith("v ")]
    (positions,) = [v for _, v in rows(run.recording, "/world/object", "Mesh3D:vertex_positions")]
    assert len(positions) == len(vertices)
    expected = np.array([[float(x) for x in v.split()[1:]] for v in vertices])
    np.testing.assert_allclose(np.array(positions), expected, atol=1e-6)
