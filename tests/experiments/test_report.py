"""The report's tables read what the experiments wrote (no experiment runs here)."""

from __future__ import annotations

import json
import re
from dataclasses import replace
from pathlib import Path

import pytest

from graspbo.experiments import markdown
from graspbo.experiments.files import json_safe, write_json
from graspbo.experiments.markdown import fill, fragments, table
from graspbo.experiments.report import render_report
from graspbo.experiments.settings import FULL, QUICK, plan_for

REPO = Path(__file__).resolve().parents[2]
# A placeholder of string.Template: `$name` or `${name}`.
PLACEHOLDER = re.compile(r"\$(\w|\{)")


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


@pytest.mark.parametrize("plan", [QUICK, FULL], ids=["quick", "full"])
def test_report_of_an_empty_results_folder_fills_every_placeholder(tmp_path: Path, plan):
    text = render_report(tmp_path, tmp_path / "results.md", plan)
    assert PLACEHOLDER.search(text) is None
    assert text.endswith(".\n") and "\n\n\n" not in text


def test_report_of_the_committed_results_fills_every_placeholder_and_is_the_committed_doc():
    doc = REPO / "docs" / "results.md"
    text = render_report(REPO / "results", doc, FULL)
    assert PLACEHOLDER.search(text) is None
    assert "Not run yet" not in text
    assert text == doc.read_text()


def test_the_kinematic_controls_report_is_whole_and_is_the_committed_one():
    out = REPO / "results" / "kinematic"
    doc = out / "results.md"
    text = render_report(out, doc, replace(FULL, physics="kinematic"))
    assert PLACEHOLDER.search(text) is None
    assert "Not run yet" not in text and "Grasper: the paper's kinematic one" in text
    assert text == doc.read_text()


def test_a_missing_value_raises_and_so_does_a_value_without_a_place():
    assert "$experiment" in fragments()["not_run"]
    with pytest.raises(KeyError, match="experiment"):
        fill("not_run", {})
    with pytest.raises(ValueError, match="stray"):
        fill("not_run", {"experiment": "truth", "stray": ""})


def test_an_empty_value_alone_on_its_line_leaves_no_line_and_no_paragraph(monkeypatch):
    template = "a $x\n\n$block\n\nb\n${line}\nc"
    monkeypatch.setattr(markdown, "fragments", lambda: {"t": template})
    assert fill("t", {"x": "", "block": "", "line": ""}) == "a \n\nb\nc"
    assert fill("t", {"x": "1", "block": "B", "line": "L"}) == "a 1\n\nB\n\nb\nL\nc"


def test_table_has_a_rule_under_its_header_and_refuses_a_short_row():
    assert table(["a", "b"], [["1", "2"]]) == "| a | b |\n| --- | --- |\n| 1 | 2 |"
    with pytest.raises(ValueError):
        table(["a", "b"], [["1"]])
