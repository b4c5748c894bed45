import json
import textwrap
from pathlib import Path

from support import run_graspbo


def test_optimize_prints_the_json_contract() -> None:
    out = run_graspbo(
        "optimize",
        "--objective",
        "branin",
        "--trials",
        "12",
        "--seed",
        "0",
        "--strategy",
        "bo",
        "--json",
        check=True,
    )
    data = json.loads(out.stdout)
    assert data["stopped_by"] in ("ei", "budget")
    assert set(data["best"]) >= {"params", "value", "trial"}
    assert set(data["best"]["params"]) == {"x1", "x2"}
    assert 1 <= len(data["trials"]) <= 12
    first = data["trials"][0]
    assert set(first) >= {"trial", "params", "value", "ask_seconds"}
    best_value = max(t["value"] for t in data["trials"] if t["value"] is not None)
    assert data["best"]["value"] == best_value
    assert data["incumbent"] == {**data["best"], "rule": "observed"}
    assert len(data["hyperparameters"]["lengthscale"]) == 2  # ARD by default in 2-D
    isotropic = run_graspbo(
        "optimize", "--objective", "branin", "--trials", "8", "--isotropic", "--json", check=True
    )
    assert isinstance(json.loads(isotropic.stdout)["hyperparameters"]["lengthscale"], float)


def test_optimize_reports_the_posterior_mean_pick_when_asked() -> None:
    out = run_graspbo(
        "optimize",
        "--objective",
        "branin",
        "--trials",
        "12",
        "--incumbent",
        "posterior_mean",
        "--json",
        check=True,
    )
    data = json.loads(out.stdout)
    chosen = data["incumbent"]
    assert chosen["rule"] == "posterior_mean"
    assert chosen["value"] == next(
        t["value"] for t in data["trials"] if t["trial"] == chosen["trial"]
    )


def write_user_objective(tmp_path: Path) -> None:
    (tmp_path / "my_robot.py").write_text(
        textwrap.dedent(
            """
            import math
            calls = 0

            def quality(params):
                global calls
                calls += 1
                if calls % 4 == 0:
                    return float("nan")
                return -(params["a"] - 0.3) ** 2 - (params["b"] + 1.0) ** 2

            SPACE = {"parameters": [{"name": "a", "low": 0.0, "high": 1.0},
                                    {"name": "b", "low": -2.0, "high": 0.0}]}
            """
        )
    )


def test_user_objective_with_space_next_to_it_and_nan_trials(tmp_path: Path) -> None:
    write_user_objective(tmp_path)
    out = run_graspbo(
        "optimize",
        "--objective",
        "my_robot:quality",
        "--trials",
        "12",
        "--json",
        cwd=tmp_path,
        check=True,
    )
    data = json.loads(out.stdout)
    states = [t["state"] for t in data["trials"]]
    assert states.count("failed") == len(states) // 4
    assert all("finite" in t["error"] for t in data["trials"] if t["state"] == "failed")
    assert data["best"]["value"] > -0.5


def test_user_objective_with_space_from_toml(tmp_path: Path) -> None:
    write_user_objective(tmp_path)
    (tmp_path / "space.toml").write_text(
        "[parameters.a]\nlow = 0.2\nhigh = 0.4\n[parameters.b]\nlow = -1.5\nhigh = -0.5\n"
    )
    out = run_graspbo(
        "optimize",
        "--objective",
        "my_robot:quality",
        "--space",
        "space.toml",
        "--trials",
        "5",
        "--json",
        cwd=tmp_path,
        check=True,
    )
    for t in json.loads(out.stdout)["trials"]:
        assert 0.2 <= t["params"]["a"] <= 0.4


def test_bad_input_gives_one_line_errors(tmp_path: Path) -> None:
    (tmp_path / "broken.py").write_text("import does_not_exist\n")
    (tmp_path / "bad.toml").write_text("[parameters.a]\nlow = 1.0\nhigh = 0.0\n")
    cases = [
        (["--objective", "cup"], "unknown objective 'cup': expected one of branin"),
        (["--objective", "broken:f"], "objective module 'broken' does not import"),
        (["--objective", "branin", "--space", "bad.toml"], "low must be < high"),
        (["--objective", "branin", "--trials", "0"], "argument --trials: expected an integer >= 1"),
        (
            ["--objective", "branin", "--stop-rule", "robust", "--stop-patience", "0"],
            "argument --stop-patience: expected an integer >= 1, got 0",
        ),
        (
            ["--objective", "branin", "--lengthscale-prior", "0,1"],
            "--lengthscale-prior '0,1': MEDIAN and SD must be finite and > 0",
        ),
        (
            ["--objective", "branin", "--noise-prior", "1e-3"],
            "--noise-prior '1e-3': expected MEDIAN,SD",
        ),
    ]
    for args, message in cases:
        out = run_graspbo("optimize", *args, cwd=tmp_path)
        assert out.returncode == 2, out.stderr
        assert message in out.stderr
        assert len(out.stderr.strip().splitlines()) == 1, out.stderr
