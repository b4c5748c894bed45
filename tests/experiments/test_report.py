"""The report's tables read what the experiments wrote (no experiment runs here)."""

from __future__ import annotations

import json
from pathlib import Path

from graspbo.experiments.files import json_safe, write_json
from graspbo.experiments.report import render_report
from graspbo.experiments.settings import QUICK, plan_for


def test_json_has_no_infinity_and_a_censored_count_becomes_null(tmp_path: Path):
    write_json(tmp_path / "x.json", {"median": float("inf"), "runs": [1.0, float("nan")]})
    text = (tmp_path / "x.json").read_text()
    assert "Infinity" not in text and "NaN" not in text
    assert json.loads(text) == {"median": None, "runs": [1.0, None]}
    assert json_safe((1, 2)) == [1, 2]


def test_report_of_an_empty_results_folder_names_each_missing_experiment(tmp_path: Path):
    text = render_report(tmp_path, tmp_path / "results.md", QUICK)
    for name in ("truth", "scan1d", "table1", "random", "peers", "robust"):
        assert f"`graspbo experiment {name}`" in text


def test_seeds_option_replaces_every_seed_count():
    plan = plan_for(quick=False, seeds=3)
    assert plan.table1_seeds == plan.random_seeds == plan.robust_seeds == 3
    assert {n for _, n in plan.peer_seeds} == {3}
