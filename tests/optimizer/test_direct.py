from collections.abc import Callable

import numpy as np
import pytest
from graspbo_common.synthetic import SYNTHETIC
from graspbo_optimizer.direct import direct_minimize, scipy_direct_minimize

Minimiser = Callable[..., object]


def batch_negated(name: str):
    objective = SYNTHETIC[name]

    def f(U: np.ndarray) -> np.ndarray:
        return np.array([-objective.function(objective.space.from_unit(u)) for u in U])

    return objective, f


@pytest.mark.parametrize("minimise", [direct_minimize, scipy_direct_minimize])
@pytest.mark.parametrize(
    ("name", "budget", "tolerance"),
    [("branin", 1000, 1e-3), ("six_hump_camel", 1000, 1e-3), ("hartmann3", 1500, 1e-3)],
)
def test_direct_reaches_known_optimum(minimise, name: str, budget: int, tolerance: float) -> None:
    objective, f = batch_negated(name)
    result = minimise(f, objective.space.dim, maxfun=budget)
    # scipy finishes its last iteration past maxfun; ours never exceeds it.
    assert result.nfev <= 1.05 * budget
    assert -result.fun == pytest.approx(objective.optimum, abs=tolerance)


def test_batched_direct_finds_the_same_optimum_as_scipy() -> None:
    _, f = batch_negated("hartmann6")
    ours = direct_minimize(f, 6, maxfun=3000)
    theirs = scipy_direct_minimize(f, 6, maxfun=3000)
    assert ours.fun == pytest.approx(theirs.fun, abs=1e-6)


def test_direct_evaluates_each_iteration_as_one_batch() -> None:
    calls: list[int] = []

    def f(U: np.ndarray) -> np.ndarray:
        calls.append(len(U))
        return np.sum((U - 0.3) ** 2, axis=1)

    result = direct_minimize(f, 3, maxfun=400)
    assert len(calls) == result.nit + 1
    assert max(calls) > 6  # several rectangles divided at once
    assert np.allclose(result.x, 0.3, atol=0.02)


def test_direct_survives_nan_values() -> None:
    def f(U: np.ndarray) -> np.ndarray:
        out = np.sum((U - 0.7) ** 2, axis=1)
        out[U[:, 0] < 0.2] = np.nan
        return out

    result = direct_minimize(f, 2, maxfun=300)
    assert np.isfinite(result.fun)
    assert np.allclose(result.x, 0.7, atol=0.03)
