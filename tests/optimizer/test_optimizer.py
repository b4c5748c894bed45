import math
import statistics

import numpy as np
import pytest
from graspbo_common.space import Parameter, ParameterError, ParameterSpace
from graspbo_common.synthetic import SYNTHETIC
from graspbo_optimizer.loop import run_sequential
from graspbo_optimizer.optimizer import BOConfig, Optimizer, OptimizerError

NO_STOP = BOConfig(stop_ei=0.0)


def simple_regret(name: str, strategy: str, seed: int, trials: int = 40) -> float:
    objective = SYNTHETIC[name]
    opt = Optimizer(objective.space, strategy, seed, NO_STOP)  # type: ignore[arg-type]
    result = run_sequential(objective, opt, trials)
    assert result.best is not None and result.best.value is not None
    assert objective.optimum is not None
    return objective.optimum - result.best.value


@pytest.mark.parametrize("name", ["branin", "hartmann3"])
def test_bo_beats_random_search_after_40_trials(name: str) -> None:
    seeds = range(10)
    bo = statistics.median(simple_regret(name, "bo", s) for s in seeds)
    random = statistics.median(simple_regret(name, "random", s) for s in seeds)
    assert bo < 0.5 * random, (bo, random)


def test_same_seed_gives_the_same_trials() -> None:
    objective = SYNTHETIC["six_hump_camel"]

    def params(seed: int) -> list[dict[str, float]]:
        opt = Optimizer(objective.space, "bo", seed, NO_STOP)
        run_sequential(objective, opt, 15)
        return [t.params for t in opt.trials]

    assert params(3) == params(3)
    assert params(3) != params(4)


def test_random_strategy_is_seeded_and_uniform_in_bounds() -> None:
    space = SYNTHETIC["branin"].space
    a = Optimizer(space, "random", 7)
    b = Optimizer(space, "random", 7)
    ta = [a.ask().params for _ in range(50)]
    assert ta == [b.ask().params for _ in range(50)]
    x1 = np.array([t["x1"] for t in ta])
    assert x1.min() >= -5 and x1.max() <= 10 and x1.std() > 2


def test_pending_trials_get_distinct_proposals() -> None:
    objective = SYNTHETIC["branin"]
    opt = Optimizer(objective.space, "bo", 0, NO_STOP)
    run_sequential(objective, opt, 10)
    batch = [opt.ask() for _ in range(4)]
    units = np.array([t.unit for t in batch])
    gaps = [np.linalg.norm(units[i] - units[j]) for i in range(4) for j in range(i)]
    assert min(gaps) > 0.02, gaps
    assert len(opt.pending) == 4


def test_failed_trials_are_recorded_and_never_reach_the_gp() -> None:
    objective = SYNTHETIC["branin"]
    opt = Optimizer(objective.space, "bo", 1, NO_STOP)
    run_sequential(objective, opt, 6)
    n_before = opt.n_complete
    bad = opt.ask()
    record = opt.tell(bad.trial, math.nan)
    assert record.state == "failed" and "finite" in (record.error or "")
    inf = opt.ask()
    assert opt.tell(inf.trial, math.inf).state == "failed"
    assert opt.n_complete == n_before
    assert opt.model().n == n_before
    # The next proposal keeps away from the failed points.
    nxt = opt.ask()
    assert min(np.linalg.norm(nxt.unit - bad.unit), np.linalg.norm(nxt.unit - inf.unit)) > 1e-3


def test_objective_that_raises_gives_a_failed_trial_and_the_run_goes_on() -> None:
    objective = SYNTHETIC["branin"]
    calls = {"n": 0}

    def flaky(params):
        calls["n"] += 1
        if calls["n"] % 3 == 0:
            raise RuntimeError("gripper jammed")
        return objective.function(params)

    from graspbo_common.objective import Objective

    opt = Optimizer(objective.space, "bo", 0, NO_STOP)
    result = run_sequential(Objective("flaky", flaky, objective.space), opt, 12)
    states = [t.state for t in result.trials]
    assert len(states) == 12 and states.count("failed") == 4
    assert all("gripper jammed" in (t.error or "") for t in result.trials if t.state == "failed")
    assert opt.n_complete == 8


def test_stop_rule_reports_budget_or_ei() -> None:
    objective = SYNTHETIC["six_hump_camel"]
    by_budget = run_sequential(objective, Optimizer(objective.space, "bo", 0, NO_STOP), 8)
    assert by_budget.stopped_by == "budget" and len(by_budget.trials) == 8
    eager = BOConfig(stop_ei=0.5, min_trials=5)
    by_ei = run_sequential(objective, Optimizer(objective.space, "bo", 0, eager), 100)
    assert by_ei.stopped_by == "ei" and 5 <= len(by_ei.trials) < 100


def test_tell_rejects_unknown_and_repeated_trials() -> None:
    opt = Optimizer(SYNTHETIC["branin"].space, "bo", 0)
    t = opt.ask()
    opt.tell(t.trial, 1.0)
    with pytest.raises(OptimizerError, match="already complete"):
        opt.tell(t.trial, 2.0)
    with pytest.raises(OptimizerError, match="never asked"):
        opt.tell(99, 2.0)


def test_add_trial_replays_earlier_results() -> None:
    objective = SYNTHETIC["branin"]
    first = Optimizer(objective.space, "bo", 0, NO_STOP)
    run_sequential(objective, first, 8)
    replay = Optimizer(objective.space, "bo", 0, NO_STOP)
    for t in first.trials:
        replay.add_trial(t.params, t.value)
    assert replay.n_complete == 8
    assert replay.best is not None and first.best is not None
    assert replay.best.value == first.best.value


def test_bad_bounds_are_rejected_with_a_clear_message() -> None:
    with pytest.raises(ParameterError, match="low must be < high"):
        ParameterSpace.of([Parameter("distance_m", 0.1, 0.1, "m")])
    with pytest.raises(OptimizerError, match="expected bo, ubo or random"):
        Optimizer(SYNTHETIC["branin"].space, "grid")  # type: ignore[arg-type]


@pytest.mark.parametrize("design", ["center", "sobol"])
def test_initial_design_options(design: str) -> None:
    space = SYNTHETIC["hartmann3"].space
    opt = Optimizer(space, "bo", 0, BOConfig(n_initial=4, initial_design=design))  # type: ignore[arg-type]
    first = [opt.ask() for _ in range(4)]
    if design == "center":
        assert np.allclose(first[0].unit, 0.5)
    units = np.array([t.unit for t in first])
    assert len({tuple(u) for u in units.round(6)}) == 4


def test_best_is_the_highest_value_and_the_first_trial_on_ties_whatever_the_tell_order() -> None:
    space = ParameterSpace([Parameter("x", 0.0, 1.0)])
    opt = Optimizer(space, "random", 0)
    trials = [opt.ask().trial for _ in range(4)]
    assert opt.best is None
    opt.tell(trials[2], 1.0)
    opt.tell_failed(trials[3], "crashed")
    assert opt.best is not None and opt.best.trial == trials[2]
    opt.tell(trials[0], 1.0)  # the same value, told later, on an earlier trial
    opt.tell(trials[1], 0.5)
    assert opt.best.trial == trials[0]
    assert opt.record(trials[3]).state == "failed"
    with pytest.raises(OptimizerError, match="unknown trial 99"):
        opt.record(99)
    assert [r.trial for r in opt.trials] == trials
