"""The library's surface: one import place, minimising, integer and log-scale parameters, and
a study saved, loaded and exported."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from graspbo_common.protocol import ObjectiveSpec, encode
from graspbo_common.space import Parameter, ParameterError, ParameterSpace
from graspbo_common.synthetic import SYNTHETIC
from graspbo_optimizer.loop import run_sequential
from graspbo_optimizer.optimizer import BOConfig, Optimizer, OptimizerError
from graspbo_optimizer.study import StudyError, load_study

import graspbo


def test_every_name_of_the_package_imports_from_it() -> None:
    for name in graspbo.__all__:
        assert getattr(graspbo, name) is not None, name
    from graspbo import Optimizer as FromPackage

    assert FromPackage is Optimizer
    with pytest.raises(AttributeError):
        graspbo.Nothing  # noqa: B018


def test_minimising_a_cost_gives_the_trials_of_maximising_its_negative() -> None:
    objective = SYNTHETIC["branin"]

    def params(direction: str, sign: float) -> list[dict[str, float]]:
        opt = Optimizer(objective.space, "bo", 2, BOConfig(stop_ei=0.0), direction=direction)  # type: ignore[arg-type]
        for _ in range(12):
            trial = opt.ask()
            opt.tell(trial.trial, sign * objective.function(trial.params))
        return [t.params for t in opt.trials]

    assert params("minimize", -1.0) == params("maximize", 1.0)
    opt = Optimizer(objective.space, "random", 0, direction="minimize")
    values = []
    for _ in range(10):
        trial = opt.ask()
        values.append(opt.tell(trial.trial, float(len(values))).value)
    assert opt.best is not None and opt.best.value == 0.0  # the lowest
    with pytest.raises(OptimizerError, match="expected maximize or minimize"):
        Optimizer(objective.space, direction="down")  # type: ignore[arg-type]


def test_integer_and_log_parameters_map_onto_their_axes() -> None:
    n = Parameter("n", 1, 4, kind="int")
    lr = Parameter("lr", 0.01, 1.0, log=True)
    space = ParameterSpace.of([n, lr])
    assert space.from_unit([0.0, 0.5]) == {"n": 1, "lr": pytest.approx(0.1)}
    # Each integer owns a quarter of its axis.
    assert [space.from_unit([u, 0.0])["n"] for u in (0.1, 0.3, 0.6, 0.99, 1.0)] == [1, 2, 3, 4, 4]
    assert space.to_unit({"n": 2, "lr": 1.0}) == pytest.approx([0.375, 1.0])
    assert space.validate({"n": 3.0, "lr": 0.5}) == {"n": 3, "lr": 0.5}
    assert isinstance(space.validate({"n": 3.0, "lr": 0.5})["n"], int)
    with pytest.raises(ParameterError, match=r"'n'=2\.5 is not an integer"):
        space.validate({"n": 2.5, "lr": 0.5})


def test_an_objective_gets_integers_and_the_model_sees_them_at_their_cells() -> None:
    space = ParameterSpace.of([Parameter("n", 0, 9, kind="int"), Parameter("x", 0.0, 1.0)])
    seen: list[object] = []

    def f(p: dict[str, float]) -> float:
        seen.append(p["n"])
        return -((p["n"] - 6) ** 2) - (p["x"] - 0.5) ** 2

    from graspbo_common.objective import Objective

    opt = Optimizer(space, "bo", 0, BOConfig(stop_ei=0.0))
    result = run_sequential(Objective("f", f, space), opt, 20)
    assert all(type(v) is int for v in seen)
    assert result.best is not None and result.best.params["n"] == 6
    for t in opt.trials:
        assert t.unit[0] == pytest.approx((t.params["n"] + 0.5) / 10)


@pytest.mark.parametrize(
    ("entry", "said"),
    [
        ('low = 0.5\nhigh = 3\ntype = "int"', "an int parameter needs integer bounds"),
        ("low = 0.0\nhigh = 1.0\nlog = true", "a log-scale parameter needs low > 0"),
        ('low = 0\nhigh = 1\ntype = "integer"', "unknown type 'integer'"),
        ("low = 0\nhigh = 1\nhgih = 2", "unknown key 'hgih'"),
    ],
)
def test_a_bad_parameter_in_a_space_file_names_the_file_and_the_key(
    tmp_path: Path, entry: str, said: str
) -> None:
    path = tmp_path / "space.toml"
    path.write_text(f'[[parameters]]\nname = "n"\n{entry}\n')
    with pytest.raises(ParameterError) as error:
        ParameterSpace.from_toml(path)
    message = str(error.value)
    assert message.startswith(f"space file {path}: parameter 'n': ") and said in message
    assert "\n" not in message


def test_a_space_of_floats_goes_on_the_wire_as_before_and_an_integer_says_so() -> None:
    floats = ObjectiveSpec("m:f", space=ObjectiveSpec.inline(SYNTHETIC["branin"].space))
    assert b'"type"' not in encode(floats) and b'"log"' not in encode(floats)
    mixed = ParameterSpace.of([Parameter("n", 1, 3, kind="int"), Parameter("s", 0.1, 1, log=True)])
    spec = ObjectiveSpec("m:f", space=ObjectiveSpec.inline(mixed))
    wire = json.loads(encode(spec))
    assert wire["space"][0]["type"] == "int" and wire["space"][1]["log"] is True
    assert spec.parameter_space() == mixed


def test_a_saved_study_loads_with_the_same_model_and_its_pending_trials(tmp_path: Path) -> None:
    objective = SYNTHETIC["six_hump_camel"]
    opt = Optimizer(objective.space, "bo", 4, BOConfig(stop_ei=0.0), direction="minimize")
    for _ in range(9):
        trial = opt.ask()
        opt.tell(trial.trial, objective.function(trial.params))
    failed = opt.ask()
    opt.tell_failed(failed.trial, "the robot stopped")
    pending = opt.ask()
    path = opt.save(tmp_path / "study.jsonl")
    again = load_study(path)
    assert again.direction == "minimize" and again.seed == 4
    assert [t.state for t in again.trials] == [t.state for t in opt.trials]
    assert again.record(pending.trial).state == "pending"
    again.tell(pending.trial, 1.0)
    opt.tell(pending.trial, 1.0)
    assert again.ask().params == opt.ask().params
    assert again.best is not None and opt.best is not None
    assert again.best.trial == opt.best.trial


def test_a_study_file_that_is_not_one_or_cannot_be_written_is_one_line(tmp_path: Path) -> None:
    bad = tmp_path / "bad.jsonl"
    bad.write_text('{"format": "graspbo-study"\n')
    with pytest.raises(StudyError, match="is not a graspbo study"):
        load_study(bad)
    bad.write_text('{"trial": 1}\n')
    with pytest.raises(StudyError, match="no graspbo-study header"):
        load_study(bad)
    with pytest.raises(StudyError, match="cannot read the study"):
        load_study(tmp_path / "missing.jsonl")
    with pytest.raises(StudyError, match="is not a regular file"):
        load_study("/dev/zero")  # refused before a byte is read
    opt = Optimizer(SYNTHETIC["branin"].space, "random", 0)
    with pytest.raises(StudyError, match="cannot write the study"):
        opt.save(tmp_path / "no-such-folder" / "study.jsonl")


def test_trials_export_as_csv_without_pandas(tmp_path: Path) -> None:
    opt = Optimizer(SYNTHETIC["branin"].space, "random", 0)
    for k in range(3):
        trial = opt.ask()
        if k == 1:
            opt.tell(trial.trial, math.nan)
        else:
            opt.tell(trial.trial, float(k))
    text = opt.to_csv(tmp_path / "trials.csv")
    rows = text.splitlines()
    assert rows[0] == "trial,state,value,feasible,error,p_feasible,x1,x2"
    assert rows[2].startswith("1,failed,,,objective returned nan")
    assert (tmp_path / "trials.csv").read_text() == text
    try:
        import pandas  # noqa: F401
    except ImportError:
        with pytest.raises(StudyError, match="needs pandas"):
            opt.trials_dataframe()
    else:
        frame = opt.trials_dataframe()
        assert list(frame["state"]) == ["complete", "failed", "complete"]
