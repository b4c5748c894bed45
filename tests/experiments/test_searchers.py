"""The search methods of the comparisons take failed trials (NaN: a dynamic closing that did
not come to rest) and still make every trial they were asked for."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import pytest
from graspbo_common.objects import grasp_space

from graspbo.experiments.searchers import search


def _failing_every_third() -> tuple[list[float], object]:
    calls: list[float] = []

    def f(params: Mapping[str, float]) -> float:
        value = -((params["distance_m"] - 0.03) ** 2) - (params["offset_m"] ** 2)
        calls.append(np.nan if len(calls) % 3 == 2 else value)
        return calls[-1]

    return calls, f


@pytest.mark.parametrize("method", ["bo", "random", "skopt_gp", "optuna_tpe"])
def test_a_method_makes_every_trial_when_some_fail(method: str) -> None:
    if method == "skopt_gp":
        pytest.importorskip("skopt")
    if method == "optuna_tpe":
        pytest.importorskip("optuna")
    calls, f = _failing_every_third()
    search(method, f, grasp_space("mug", 2), 14, seed=0)  # type: ignore[arg-type]
    assert len(calls) == 14 and int(np.isnan(calls).sum()) == 4
