"""Failures the model learns from: the GP classifier of feasibility and EI x P(feasible)."""

import logging
import math

import numpy as np
import pytest
from graspbo_common.space import Parameter, ParameterSpace
from graspbo_common.synthetic import SYNTHETIC
from graspbo_optimizer.feasibility import FeasibilityClassifier
from graspbo_optimizer.loop import run_sequential
from graspbo_optimizer.optimizer import BOConfig, Optimizer, OptimizerError
from graspbo_optimizer.service import RunSettings

LINE = ParameterSpace.of([Parameter("x", 0.0, 1.0)])


def flaky(x: float) -> float:
    """Issue 25's objective: a robot that collides beyond x = 0.7."""
    if x > 0.7:
        return math.nan
    return -((x - 0.65) ** 2) + 0.1 * math.sin(13 * x)


def failed_trials(model: str, seed: int, trials: int = 12) -> tuple[int, int]:
    """(failed trials, of them after the 5-point initial design)."""
    opt = Optimizer(LINE, "bo", seed, BOConfig(failure_model=model))  # type: ignore[arg-type]
    states = []
    for _ in range(trials):
        trial = opt.ask()
        states.append(opt.tell(trial.trial, flaky(trial.params["x"])).state)
    return states.count("failed"), states[5:].count("failed")


def test_the_classifier_says_feasible_where_trials_completed_and_not_where_they_failed() -> None:
    rng = np.random.default_rng(0)
    X = rng.uniform(size=(80, 2))
    ok = np.linalg.norm(X - 0.5, axis=1) > 0.3  # a hole in the middle fails
    p = FeasibilityClassifier(X, ok).probability(np.array([[0.5, 0.5], [0.05, 0.05], [0.95, 0.5]]))
    assert p[0] < 0.1 and p[1] > 0.8 and p[2] > 0.8, p


def test_the_classifier_falls_across_a_one_dimensional_boundary() -> None:
    X = np.array([[0.1], [0.3], [0.5], [0.6], [0.8], [0.9]])
    ok = X[:, 0] < 0.7
    p = FeasibilityClassifier(X, ok).probability(np.linspace(0, 1, 21)[:, None])
    assert p[:12].min() > 0.5 > p[-4:].max(), p
    # Falling from the last complete trial (0.6) to the first failed one (0.8).
    assert np.all(np.diff(p[12:17]) < 0), p


def test_the_classifier_needs_both_kinds() -> None:
    X = np.array([[0.1], [0.5]])
    with pytest.raises(ValueError, match="both kinds"):
        FeasibilityClassifier(X, np.array([True, True]))
    with pytest.raises(ValueError, match="both kinds"):
        FeasibilityClassifier(X, np.array([False, False]))


@pytest.mark.parametrize("seed", range(5))
def test_a_flaky_objective_stops_wasting_trials_where_it_fails(seed: int) -> None:
    total, after_design = failed_trials("pessimistic", seed)
    assert after_design <= 1, (total, after_design)


def test_without_the_model_the_same_objective_wastes_the_trials() -> None:
    # The control: failing points avoided, their neighbourhood not (the state before).
    wasted = [failed_trials("none", s)[1] for s in range(5)]
    assert sorted(wasted)[2] >= 5, wasted


@pytest.mark.parametrize("model", ["constrained", "pessimistic"])
def test_without_failures_the_failure_model_changes_nothing(model: str) -> None:
    objective = SYNTHETIC["branin"]

    def trials(failure_model: str) -> list[dict[str, float]]:
        config = BOConfig(stop_ei=0.0, failure_model=failure_model)  # type: ignore[arg-type]
        opt = Optimizer(objective.space, "bo", 3, config)
        run_sequential(objective, opt, 15)
        return [t.params for t in opt.trials]

    assert trials(model) == trials("none")


def test_a_proposal_after_failures_says_how_likely_it_is_to_succeed() -> None:
    opt = Optimizer(LINE, "bo", 0)
    for _ in range(8):
        trial = opt.ask()
        opt.tell(trial.trial, flaky(trial.params["x"]))
    record = opt.record(opt.ask().trial)
    assert record.proposal is not None and record.proposal.p_feasible is not None
    assert 0.0 < record.to_dict()["p_feasible"] <= 1.0


def test_when_every_trial_failed_the_run_falls_back_and_says_so(
    caplog: pytest.LogCaptureFixture,
) -> None:
    opt = Optimizer(LINE, "bo", 0)
    caplog.set_level(logging.INFO, logger="graspbo_optimizer.optimizer")
    for _ in range(7):
        trial = opt.ask()
        opt.tell_failed(trial.trial, "the robot is off")
    assert opt.feasibility() is None
    assert "every trial so far failed" in caplog.text
    opt.ask()  # still proposes (uniformly, as before)


def test_an_unknown_failure_model_is_one_line_naming_the_choices() -> None:
    with pytest.raises(OptimizerError, match="pessimistic, constrained, none"):
        BOConfig(failure_model="bayes")  # type: ignore[arg-type]


def test_a_journal_from_before_the_failure_model_resumes_without_it() -> None:
    from graspbo_common.protocol import ObjectiveSpec

    header = RunSettings(run_id="r", objective=ObjectiveSpec(name="branin"), space=LINE).to_json()
    assert header["bo_config"]["failure_model"] == "pessimistic"
    del header["bo_config"]["failure_model"]
    assert RunSettings.from_json(header).bo_config.failure_model == "none"


def constrained(x: float) -> dict[str, object]:
    """A user's constraint: the value is measured everywhere, but x > 0.7 is not allowed."""
    return {"value": -((x - 0.75) ** 2), "feasible": x <= 0.7}


def test_an_infeasible_trial_teaches_the_gp_its_value_and_is_never_the_best() -> None:
    from graspbo_common.objective import Objective

    objective = Objective("constrained", lambda p: constrained(p["x"]), LINE)
    opt = Optimizer(LINE, "bo", 0, BOConfig(stop_ei=0.0))
    result = run_sequential(objective, opt, 14)
    infeasible = [t for t in result.trials if not t.feasible]
    assert infeasible and all(t.state == "complete" for t in infeasible)
    assert opt.n_complete == 14  # every value is in the GP
    assert result.best is not None and result.best.params["x"] <= 0.7
    assert result.best.value == max(t.value for t in result.trials if t.feasible)
    assert opt.incumbent("posterior_mean") in [t for t in result.trials if t.feasible]
    assert all(t.to_dict()["feasible"] is False for t in infeasible)
    # The best feasible point is at the constraint: approached from the feasible side, with
    # next to no trial spent beyond it.
    assert result.best.params["x"] > 0.6
    assert sum(not t.feasible for t in result.trials[5:]) <= 1


@pytest.mark.parametrize(
    ("raw", "error"),
    [
        ({"value": 1.0, "feasible": "yes"}, "expected true or false"),
        ({"value": 1.0, "ok": True}, "expected 'value'"),
        ({"feasible": True}, "expected 'value'"),
        ({"value": math.nan}, "finite"),
    ],
)
def test_a_malformed_outcome_is_a_failed_trial_saying_why(raw: object, error: str) -> None:
    from graspbo_common.objective import Objective

    opt = Optimizer(LINE, "bo", 0)
    result = run_sequential(Objective("bad", lambda p: raw, LINE), opt, 1)
    assert result.trials[0].state == "failed"
    assert error in (result.trials[0].error or "")


def test_outcomes_read_numbers_and_mappings() -> None:
    from graspbo_common.objective_types import Outcome, objective_outcome

    assert objective_outcome(0.5) == Outcome(0.5, True)
    assert objective_outcome({"value": 2}) == Outcome(2.0, True)
    assert objective_outcome({"value": 2, "feasible": np.bool_(False)}) == Outcome(2.0, False)
