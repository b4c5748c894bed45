"""Runs with more than two parameters: the recording's model maps on a 2-D slice through
the incumbent (real workers, real Zenoh), read back from the file; and ``--record-slice``
checked through the command line."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from graspbo_optimizer.model_maps import GRID_2D
from graspbo_optimizer.recording_labels import physical_text
from recorded_runs import QUIET, Run, start
from support import run_graspbo

rr_chunk = pytest.importorskip("rerun.chunk")

FOUR_D = "distance_m,offset_m,roll_rad,spread_rad"
MUG = ("--objective", "grasp", "--object", "mug", "--workers", "2", "--stop-ei", "0")
YELLOW = 0xFFDD00FF  # the incumbent's colour (RGBA) on a slice's maps


def rows(path: Path, entity: str, component: str) -> dict[int, Any]:
    """trial -> the value of ``component`` in ``entity``'s row at that trial."""
    out: dict[int, Any] = {}
    stream = rr_chunk.RrdReader(path).stream()
    for chunk in stream.filter(content=entity).to_chunks():
        batch = chunk.to_record_batch()
        if component not in batch.schema.names or "trial" not in batch.schema.names:
            continue
        for trial, value in zip(
            batch.column("trial").to_pylist(), batch.column(component).to_pylist(), strict=True
        ):
            assert trial not in out, f"two rows of {entity} at trial {trial}"
            out[trial] = value
    return out


def trial_of(text: str) -> int:
    """The trial a point's hover text names (``trial 7: ...``, ``trial 7, the incumbent``)."""
    found = re.match(r"trial (\d+)[:,]", text)
    assert found, text
    return int(found.group(1))


def static(path: Path, entity: str, component: str) -> Any:
    for chunk in rr_chunk.RrdReader(path).stream().filter(content=entity).to_chunks():
        batch = chunk.to_record_batch()
        if component in batch.schema.names:
            return batch.column(component).to_pylist()[0]
    raise AssertionError(f"no {component} in {entity}")


@pytest.fixture(scope="module")
def out(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("slices")


@pytest.fixture(scope="module")
def run_4d(out: Path) -> Run:
    return start(out, "four-d", *MUG, "--dims", FOUR_D, "--max-trials", "8")


@pytest.fixture(scope="module")
def run_ubo(out: Path) -> Run:
    """A UBO run (the incumbent by the unscented mean) on a pair of its own choosing."""
    return start(
        out,
        "four-d-ubo",
        *MUG,
        "--dims",
        FOUR_D,
        "--max-trials",
        "8",
        "--strategy",
        "ubo",
        "--noise-position-m",
        "0.002",
        "--record-slice",
        "spread_rad,offset_m",
    )


def test_a_4d_run_draws_slice_maps_at_every_proposal_and_at_the_end(run_4d: Run) -> None:
    proposed = set(rows(run_4d.recording, "/metrics/acquisition", "Scalars:scalars"))
    assert proposed, "no trial was proposed by EI"
    for key in ("mean", "sd", "ei"):
        maps = rows(run_4d.recording, f"/model/{key}/map", "DepthImage:buffer")
        assert set(maps) == proposed | {8}, key
        # 31 x 31 float32 cells, as a 2-D run's.
        assert all(len(blob) == 4 * GRID_2D**2 for (blob,) in maps.values())
    assert set(rows(run_4d.recording, "/model/slice", "Points2D:labels")) == proposed | {8}
    assert not rows(run_4d.recording, "/model/unscented_mean/map", "DepthImage:buffer")


def test_the_slice_passes_through_the_incumbent_and_says_where(run_4d: Run) -> None:
    held = ("roll_rad", "spread_rad")
    labels = rows(run_4d.recording, "/model/slice", "Points2D:labels")
    incumbents = rows(run_4d.recording, "/model/slice", "incumbent_trial")
    points = rows(run_4d.recording, "/model/points", "Points2D:labels")
    space = {p.name: p for p in run_4d.space.parameters}
    assert set(incumbents) == set(labels)
    for trial, (incumbent,) in incumbents.items():
        params = run_4d.params(incumbent)
        for name in held:
            (value,) = rows(run_4d.recording, "/model/slice", f"held_{name}")[trial]
            assert value == pytest.approx(params[name], rel=1e-12, abs=1e-15)
        where = ", ".join(physical_text(n, params[n], space[n].unit) for n in held)
        assert labels[trial] == [f"slice through the incumbent, trial {incumbent}:\n{where}"]
        # The incumbent then (the observed rule): the best of the trials the model had.
        drawn = [trial_of(text) for text in points[trial] if text.startswith("trial ")]
        assert incumbent in drawn
        assert run_4d.value(incumbent) == max(run_4d.value(t) for t in drawn)
    # At the end, the run's reported grasp.
    assert incumbents[8] == [run_4d.summary["incumbent"]["trial"]]


def test_every_trial_is_drawn_projected_onto_the_slice_the_incumbent_in_yellow(
    run_4d: Run,
) -> None:
    space = run_4d.space
    (incumbent,) = rows(run_4d.recording, "/model/slice", "incumbent_trial")[8]
    labels = rows(run_4d.recording, "/model/points", "Points2D:labels")[8]
    positions = rows(run_4d.recording, "/model/points", "Points2D:positions")[8]
    colours = rows(run_4d.recording, "/model/points", "Points2D:colors")[8]
    assert len(labels) == len(positions) == 8  # all eight, none in flight, no next one
    assert trial_of(labels[-1]) == incumbent  # drawn last, on top of the trials piled on it
    for text, xy, colour in zip(labels, positions, colours, strict=True):
        trial = trial_of(text)
        u = space.to_unit(run_4d.params(trial))
        # x: distance, y: offset (growing upwards), whatever roll and spread were.
        expected = [u[0] * (GRID_2D - 1) + 0.5, (1 - u[1]) * (GRID_2D - 1) + 0.5]
        np.testing.assert_allclose(xy, expected, atol=1e-4)
        on_slice = trial == incumbent
        assert (colour == YELLOW) == on_slice
        assert (", the incumbent (on the slice): " in text) == on_slice
        # The hover text names every parameter, held ones too.
        assert all(f"{n} " in text for n in ("distance", "offset", "roll", "spread"))
    key = static(run_4d.recording, "/model/mean/axes/key", "Points2D:labels")
    assert key[0].startswith("every trial, projected onto the slice")


def test_the_default_pair_is_the_first_two_parameters_in_their_units(run_4d: Run) -> None:
    labels = static(run_4d.recording, "/model/mean/axes", "Points2D:labels")
    assert labels[-2:] == ["distance (mm)", "offset (mm)"]
    assert labels[:5] == ["0", "27.5", "55", "82.5", "110"]  # the mug's distance, mm


def test_a_chosen_pair_spans_the_maps_and_the_others_are_held(run_ubo: Run) -> None:
    labels = static(run_ubo.recording, "/model/mean/axes", "Points2D:labels")
    assert labels[-2:] == ["spread (deg)", "offset (mm)"]
    assert labels[:5] == ["0", "45", "90", "135", "180"]
    (incumbent,) = rows(run_ubo.recording, "/model/slice", "incumbent_trial")[8]
    assert incumbent == run_ubo.summary["incumbent"]["trial"]
    assert run_ubo.summary["incumbent"]["rule"] == "unscented_mean"
    for name in ("distance_m", "roll_rad"):
        (value,) = rows(run_ubo.recording, "/model/slice", f"held_{name}")[8]
        assert value == pytest.approx(run_ubo.params(incumbent)[name], rel=1e-12, abs=1e-15)
    (label,) = rows(run_ubo.recording, "/model/slice", "Points2D:labels")[8]
    assert label.startswith(f"slice through the incumbent, trial {incumbent}:\ndistance ")
    assert " mm, roll " in label and label.endswith(" deg")
    # The trials along spread (x) and offset (y).
    positions = rows(run_ubo.recording, "/model/points", "Points2D:positions")[8]
    texts = rows(run_ubo.recording, "/model/points", "Points2D:labels")[8]
    for text, xy in zip(texts, positions, strict=True):
        u = run_ubo.space.to_unit(run_ubo.params(trial_of(text)))
        np.testing.assert_allclose(
            xy, [u[3] * (GRID_2D - 1) + 0.5, (1 - u[1]) * (GRID_2D - 1) + 0.5], atol=1e-4
        )


def test_a_ubo_slice_has_its_unscented_mean_and_ei_too(run_ubo: Run) -> None:
    gp = rows(run_ubo.recording, "/model/mean/map", "DepthImage:buffer")
    for key in ("unscented_mean", "unscented_ei"):
        maps = rows(run_ubo.recording, f"/model/{key}/map", "DepthImage:buffer")
        assert set(maps) == set(gp) and 8 in maps, key


def test_the_map_views_are_titled_slices(run_4d: Run) -> None:
    reader = rr_chunk.RrdReader(run_4d.recording)
    (blueprint,) = reader.blueprints()
    names: list[str] = []
    for chunk in reader.stream(store=blueprint).to_chunks():
        batch = chunk.to_record_batch()
        if "ViewBlueprint:class_identifier" in batch.schema.names:
            kinds = batch.column("ViewBlueprint:class_identifier").to_pylist()
            shown = batch.column("ViewBlueprint:display_name").to_pylist()
            names += [n[0] for k, n in zip(kinds, shown, strict=True) if k[0] == "2D"]
    assert sorted(names) == ["EI, slice", "GP mean, slice", "GP σ, slice"]


@pytest.mark.parametrize(
    ("args", "error"),
    [
        (
            ("--dims", FOUR_D, "--record-slice", "roll,offset_m"),
            "--record-slice roll,offset_m: unknown parameter 'roll': expected two of "
            "distance_m, offset_m, roll_rad, spread_rad",
        ),
        (
            ("--dims", FOUR_D, "--record-slice", "roll_rad,roll_rad"),
            "--record-slice roll_rad,roll_rad: roll_rad twice: expected two different "
            "parameters of distance_m, offset_m, roll_rad, spread_rad",
        ),
        (
            ("--dims", FOUR_D, "--record-slice", "roll_rad"),
            "--record-slice roll_rad: expected two parameter names, NAME,NAME, of "
            "distance_m, offset_m, roll_rad, spread_rad",
        ),
        (
            ("--dims", "2", "--record-slice", "distance_m,offset_m"),
            "--record-slice distance_m,offset_m: this run has 2 parameters (distance_m, "
            "offset_m), drawn whole; a slice is for runs with more than two: drop "
            "--record-slice",
        ),
        (
            ("--dims", "1", "--record-slice", "distance_m,offset_m"),
            "--record-slice distance_m,offset_m: this run has 1 parameter (distance_m), "
            "drawn whole; a slice is for runs with more than two: drop --record-slice",
        ),
        (
            ("--dims", FOUR_D, "--record-slice", "roll_rad,offset_m", "--no-record"),
            "--record-slice picks what the recording draws: drop --no-record or it",
        ),
    ],
)
@pytest.mark.parametrize("command", ["run", "optimizer"])
def test_a_bad_slice_pair_is_a_one_line_error_before_anything_starts(
    tmp_path: Path, command: str, args: tuple[str, ...], error: str
) -> None:
    # An optimizer with no router to connect to: it would hang if it got that far.
    done = run_graspbo(command, *args, "--out", str(tmp_path / "runs"), timeout=60)
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [f"graspbo {command}: error: {error}"]
    assert not (tmp_path / "runs").exists()


def test_a_resume_checks_the_pair_against_the_runs_own_parameters(run_4d: Run) -> None:
    done = run_graspbo(
        "run", "--resume", str(run_4d.run_dir), "--record-slice", "lateral_m,roll_rad"
    )
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [
        "graspbo run: error: --record-slice lateral_m,roll_rad: unknown parameter "
        "'lateral_m': expected two of distance_m, offset_m, roll_rad, spread_rad"
    ]


def test_a_resume_draws_the_pair_its_run_was_recorded_on_unless_given_another(
    out: Path,
) -> None:
    first = start(out, "kept-pair", *MUG, "--dims", FOUR_D, "--max-trials", "3",
                  "--record-slice", "roll_rad,spread_rad")  # fmt: skip
    assert (first.run_dir / "recording-slice.txt").read_text() == "roll_rad,spread_rad\n"

    def resume(trials: str, *more: str) -> list[str]:
        done = run_graspbo(
            "run", "--resume", str(first.run_dir), "--max-trials", trials, "--workers", "2",
            *more, *QUIET, timeout=120,
        )  # fmt: skip
        assert done.returncode == 0, done.stderr
        newest = max(first.run_dir.glob("recording-*.rrd"), key=lambda p: p.stat().st_mtime)
        return list(static(newest, "/model/mean/axes", "Points2D:labels")[-2:])

    assert resume("5") == ["roll (deg)", "spread (deg)"]
    assert resume("7", "--record-slice", "offset_m,distance_m") == ["offset (mm)", "distance (mm)"]
    assert (first.run_dir / "recording-slice.txt").read_text() == "offset_m,distance_m\n"
