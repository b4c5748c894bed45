import json
import textwrap
import time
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
        (["--objective", "branin", "--trials", "0"], "--trials: expected an integer from 1"),
        (
            ["--objective", "branin", "--stop-rule", "robust", "--stop-patience", "0"],
            "argument --stop-patience: expected an integer from 1 to 1000000, got '0'",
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


HOSTILE = textwrap.dedent(
    """
    import time

    SPACE = {"parameters": [{"name": "x", "low": 0.0, "high": 1.0}]}

    def huge(params):
        return 10**400 if params["x"] < 2 else 0.0

    def text(params):
        return "1.5"

    def boolean(params):
        return True

    def moves(params):
        params["x"] = 99.0
        return -params["x"]

    def hangs(params):
        while True:
            try:
                time.sleep(3600)
            except Exception:
                pass  # an objective that swallows what it can

    def deaf(params):
        while True:
            try:
                time.sleep(3600)
            except BaseException:
                pass  # not even the timeout's own exception ends it

    calls = 0

    def exits(params):
        global calls
        calls += 1
        if calls == 1:
            raise SystemExit(3)
        if calls == 2:
            raise SystemExit  # sys.exit(): no code, nothing to print after the name
        return -abs(params["x"] - 0.3)

    def slow_first(params):
        if params["x"] == 0.5:  # the centre: the first trial of --initial-design center
            time.sleep(3600)
        return -abs(params["x"] - 0.3)
    """
)


def _optimize(tmp_path: Path, function: str, *extra: str) -> tuple[int, dict | None, str]:
    (tmp_path / "hostile.py").write_text(HOSTILE)
    out = run_graspbo(
        "optimize", "--objective", f"hostile:{function}", "--trials", "3", "--json", *extra,
        cwd=tmp_path, timeout=120,
    )  # fmt: skip
    data = json.loads(out.stdout) if out.stdout.strip() else None
    return out.returncode, data, out.stderr


def test_an_objective_of_10_to_the_400_is_a_failed_trial_not_an_overflow(tmp_path: Path) -> None:
    # T4: float(10**400) raised OverflowError in Optimizer.tell: a traceback.
    code, data, stderr = _optimize(tmp_path, "huge")
    assert code == 2 and "Traceback" not in stderr and data is not None
    assert [t["error"] for t in data["trials"]] == [
        "objective returned an integer of 1329 bits: too large for a float"
    ] * 3


def test_a_string_or_a_boolean_from_an_objective_is_not_taken_as_a_number(tmp_path: Path) -> None:
    # S8: float("1.5") and float(True) made them observations of 1.5 and 1.0.
    for function, error in [
        ("text", "objective returned str '1.5': expected a number"),
        ("boolean", "objective returned bool True: expected a number"),
    ]:
        code, data, stderr = _optimize(tmp_path, function)
        assert code == 2 and data is not None and data["best"] is None, stderr
        assert {t["error"] for t in data["trials"]} == {error}


def test_every_trial_failing_is_exit_2_with_one_line_after_the_results(tmp_path: Path) -> None:
    # S13: optimize exited 0 with nothing found (run exits 2).
    code, data, stderr = _optimize(tmp_path, "text")
    assert code == 2 and data is not None and data["n_failed"] == 3
    assert stderr.splitlines() == [
        "graspbo optimize: error: every trial failed (3 of them); the first: objective "
        "returned str '1.5': expected a number"
    ]


def test_an_objective_that_changes_its_params_does_not_move_the_recorded_point(
    tmp_path: Path,
) -> None:
    # S7: the optimiser's own dict was passed: x = 99 was recorded, outside the space.
    code, data, stderr = _optimize(tmp_path, "moves")
    assert code == 0, stderr
    assert data is not None and all(0.0 <= t["params"]["x"] <= 1.0 for t in data["trials"])
    assert all(t["value"] == -99.0 for t in data["trials"])


def test_an_objective_that_never_returns_fails_its_trial_at_the_timeout(tmp_path: Path) -> None:
    # H2: optimize waited for it for ever.
    started = time.monotonic()
    code, data, stderr = _optimize(
        tmp_path, "slow_first", "--trial-timeout", "1", "--initial-design", "center"
    )
    assert time.monotonic() - started < 60
    assert code == 0, stderr
    assert data is not None
    first, *rest = data["trials"]
    assert first["params"] == {"x": 0.5}
    assert first["error"] == "objective did not return within 1 s (--trial-timeout)"
    assert rest and all(t["value"] is not None for t in rest)


def test_an_objective_that_swallows_the_timeout_fails_every_trial_in_seconds(
    tmp_path: Path,
) -> None:
    started = time.monotonic()
    code, data, stderr = _optimize(tmp_path, "hangs", "--trial-timeout", "0.5")
    assert time.monotonic() - started < 60
    assert code == 2 and data is not None, stderr
    assert {t["error"] for t in data["trials"]} == {
        "objective did not return within 0.5 s (--trial-timeout)"
    }


def test_an_objective_deaf_to_the_timeout_ends_optimize_with_one_line(tmp_path: Path) -> None:
    # Past its deadline and the grace after it, the process ends: a hang is never the answer.
    started = time.monotonic()
    code, data, stderr = _optimize(tmp_path, "deaf", "--trial-timeout", "0.5")
    assert time.monotonic() - started < 40
    assert code == 2 and data is None
    assert stderr.splitlines() == [
        "graspbo optimize: error: the objective did not return within 10.5 s and could not be "
        "interrupted (it ignores signals); the trials before it are lost"
    ]


def test_an_objective_that_raises_system_exit_fails_its_trial_and_the_run_goes_on(
    tmp_path: Path,
) -> None:
    # C10 of issue 30: SystemExit is not an Exception: it passed the loop's handler and ended
    # optimize at once, exit 3, with nothing printed and the trials before it lost.
    code, data, stderr = _optimize(tmp_path, "exits", "--trials", "4")
    assert code == 0, stderr
    assert data is not None and data["n_trials"] == 4, stderr
    assert [t["error"] for t in data["trials"][:2]] == [
        "objective raised SystemExit: 3",
        "objective raised SystemExit",
    ]
    assert all(t["value"] is not None for t in data["trials"][2:])


def test_an_objective_of_size_1e300_is_optimised_as_the_same_objective_of_size_1(
    tmp_path: Path,
) -> None:
    # S6 of issue 30: squares of 1e300 overflowed the standardisation and the GP's fit (70
    # overflow warnings); the run went on as a random search and still exited 0. Scaling the
    # objective only scales the standardisation: BO must make the same choices.
    (tmp_path / "huge.py").write_text(
        "from graspbo_common.synthetic import SYNTHETIC\n\n"
        "def f(params):\n"
        "    return 1e300 * SYNTHETIC['branin'].function(params)\n"
    )
    (tmp_path / "space.toml").write_text(
        "[parameters.x1]\nlow = -5.0\nhigh = 10.0\n[parameters.x2]\nlow = 0.0\nhigh = 15.0\n"
    )
    runs = []
    for objective in ("huge:f", "branin"):
        out = run_graspbo(
            "optimize", "--objective", objective, "--space", "space.toml", "--trials", "20",
            "--json", cwd=tmp_path, timeout=300,
        )  # fmt: skip
        assert out.returncode == 0, out.stderr
        assert "overflow" not in out.stderr, out.stderr
        runs.append(json.loads(out.stdout))
    huge, plain = runs
    assert [t["params"] for t in huge["trials"]] == [t["params"] for t in plain["trials"]]
    assert huge["best"]["trial"] == plain["best"]["trial"]
