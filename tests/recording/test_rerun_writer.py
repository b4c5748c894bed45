"""The Rerun writer on synthetic entries, read back from its file: the 2-D maps carry their
colour bar, the values of its range, ticks in mm, hover text in the parameters' terms, and
say when the model is degenerate; a finished file is compacted."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
import rerun.chunk as rr_chunk
from graspbo_common.protocol import GraspData, TrialResult
from graspbo_common.space import Parameter, ParameterSpace
from graspbo_optimizer.recording import assets_dir
from graspbo_optimizer.recording_messages import RunInfo
from graspbo_optimizer.rerun_writer import RerunWriter

SPACE = ParameterSpace.of(
    [Parameter("distance_m", 0.0, 0.1, "m"), Parameter("offset_m", -0.05, 0.05, "m")]
)
N = 5


def _run() -> RunInfo:
    return RunInfo("synthetic", "sphere", None, stop_ei=1e-4, ard=True, grid_2d=N, unscented=False)


IDENTITY = [0.0, 0.0, 0.0, 1.0]
GRASP = GraspData(
    contact_points=[[0.04, 0.0, 0.0], [-0.04, 0.0, 0.0]],
    contact_normals=[[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0]],
    contact_links=["f1_distal", "f3_distal"],
    link_poses={"palm": [0.0, -0.1, 0.0, *IDENTITY], "f1_distal": [0.04, 0.0, 0.0, *IDENTITY]},
    commanded_pose=[0.0, -0.1, 0.0, *IDENTITY],
    executed_pose=[0.001, -0.1, 0.0, *IDENTITY],
    mu=0.5,
)


def _drawing(degenerate: str | None) -> dict[str, Any]:
    grid = np.linspace(0.0, 1.0, N * N)
    return {
        "n": N,
        "mean": grid - 0.5,
        "sd": 0.1 + grid,
        "ei": np.r_[1e-310, grid[1:] * 1e-3],
        "X": np.array([[0.0, 0.5], [1.0, 1.0]]),
        "y": np.array([0.12, -1.5]),
        "trials": (0, 3),
        "degenerate": degenerate,
        "P": np.array([[0.5, 0.5]]),
        "chosen": np.array([0.25, 0.0]),
    }


def _values(path: Path, entity: str, component: str) -> list[Any]:
    out: list[Any] = []
    for chunk in rr_chunk.RrdReader(path).stream().filter(content=entity).to_chunks():
        batch = chunk.to_record_batch()
        if component in batch.schema.names:
            out += batch.column(component).to_pylist()
    return out


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("writer") / "recording.rrd"
    writer = RerunWriter(path, _run(), SPACE, None, assets_dir())
    result = TrialResult("synthetic", 0, 1, "synthetic-w1", 0.12, 0.01, diagnostics={})
    writer.at(0, 1.0)
    writer.completed(0, result, 0.12, "w1")
    writer.grasp(GRASP, force_closure=True)
    writer.at(4, 2.0)
    writer.model(_drawing(None))
    writer.at(5, 3.0)
    writer.model(_drawing("length scale 10 on its upper bound"))
    assert writer.close()
    return path


def test_every_map_has_a_colour_bar_and_its_range(recording: Path) -> None:
    for key in ("mean", "sd", "ei"):
        (bar,) = _values(recording, f"/model/{key}/legend/bar", "LineStrips2D:strips")
        assert len(bar) == 32
        labels = _values(recording, f"/model/{key}/legend/values", "Points2D:labels")
        assert len(labels) == 2 and len(labels[0]) == 3
    # The mean runs -0.5 .. 0.5; EI's 1e-310 floor reads as 0.
    assert _values(recording, "/model/mean/legend/values", "Points2D:labels")[0] == [
        "0.5",
        "0",
        "-0.5",
    ]
    assert _values(recording, "/model/ei/legend/values", "Points2D:labels")[0][-1] == "0"


def test_ticks_are_in_millimetres_with_axis_titles(recording: Path) -> None:
    (labels,) = _values(recording, "/model/mean/axes", "Points2D:labels")
    assert labels[:5] == ["0", "25", "50", "75", "100"]
    assert labels[5:10] == ["-50", "-25", "0", "25", "50"]
    assert labels[-2:] == ["distance (mm)", "offset (mm)"]


def test_hover_text_names_trial_parameters_and_quality(recording: Path) -> None:
    labels = _values(recording, "/model/points", "Points2D:labels")[0]
    assert labels == [
        "trial 0: distance 0 mm, offset 0 mm, quality 0.12",
        "trial 3: distance 100 mm, offset 50 mm, quality -1.5",
        "in flight: distance 50 mm, offset 0 mm",
        "next trial: distance 25 mm, offset -50 mm",
    ]


def test_a_degenerate_model_is_said_in_the_map_views(recording: Path) -> None:
    notices = _values(recording, "/model/points/notice", "Points2D:labels")
    assert notices == [["degenerate model: length scale 10 on its upper bound"]]


def test_a_completion_is_one_info_line_with_the_short_worker_name(recording: Path) -> None:
    texts = _values(recording, "/events", "TextLog:text")
    assert [t[0] if isinstance(t, list) else t for t in texts] == [
        "trial 0: quality 0.12 (w1, 0.010 s)"
    ]
    assert _values(recording, "/metrics/evaluation_s/w1", "Scalars:scalars")


def test_a_grasp_draws_the_hand_and_contact_glyphs_into_the_object(recording: Path) -> None:
    assert len(_values(recording, "/world/hand/boxes", "Boxes3D:centers")[0]) == 1  # the palm
    assert len(_values(recording, "/world/hand/capsules", "Capsules3D:lengths")[0]) == 1
    assert len(_values(recording, "/world/hand/cylinders", "Cylinders3D:lengths")[0]) == 1
    (origins,) = _values(recording, "/world/contacts/normals", "Arrows3D:origins")
    (vectors,) = _values(recording, "/world/contacts/normals", "Arrows3D:vectors")
    # From each contact along its inward normal, a length that scales with the object.
    np.testing.assert_allclose(np.array(origins), np.array(GRASP.contact_points), atol=1e-6)
    assert all(np.dot(v, n) > 0 for v, n in zip(vectors, GRASP.contact_normals, strict=True))
    (strips,) = _values(recording, "/world/contacts/friction_cones", "LineStrips3D:strips")
    assert len(strips) == 2 * 8 + 2  # 8 edges a contact, and each cone's rim
    (labels,) = _values(recording, "/world/pose", "Arrows3D:labels")
    assert labels == [f"{w} {a}" for w in ("commanded", "executed") for a in "xyz"]
