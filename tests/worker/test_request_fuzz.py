"""The worker's side of the protocol, fuzzed (issue 30's rerun of its probe over the protocol's
fields): a trial request with any field set to a hostile value either fails to decode (a
malformed request), or the real evaluator (real PyBullet for grasps) answers it or refuses it
with a one-line error it means to give, never another exception (which the worker would log
as a traceback and report as a failed evaluation)."""

from __future__ import annotations

import json
from collections.abc import Iterator
from typing import Any

import pytest
from graspbo_common.errors import GraspboError
from graspbo_common.protocol import ProtocolError, decode_request
from graspbo_worker.evaluator import TrialEvaluator
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

GRASP = {
    "type": "trial_request", "run_id": "r", "trial": 0, "attempt": 0, "noise_seed": 1,
    "objective": {"name": "grasp", "object": "sphere", "noise": {
        "position_m": 0.002, "rotation_rad": 0.02, "output": 0.01}},
    "params": {"distance_m": 0.02, "offset_m": 0.0}, "version": 2,
}  # fmt: skip
BRANIN = {
    "type": "trial_request", "run_id": "r", "trial": 3, "attempt": 1,
    "objective": {"name": "branin"}, "params": {"x1": 1.0, "x2": 2.0}, "version": 2,
}  # fmt: skip
HOSTILE: list[Any] = [
    None, True, -1, 0, 2**63, -(2**63) - 1, 10**30, 1e300, -1e300, 1e-320, -0.0, "", "x" * 5000,
    "../../../etc/passwd", "/dev/zero", "\u0000", [], {}, [1e300], {"a": None},
]  # fmt: skip
# JSON has no NaN or infinity; a number too large for a float decodes as one.
OVERFLOW = "1e999"


@pytest.fixture(scope="module")
def evaluator() -> Iterator[TrialEvaluator]:
    yield TrialEvaluator()


def _paths(value: Any, prefix: tuple[Any, ...] = ()) -> Iterator[tuple[Any, ...]]:
    """Every field (and nested field) of a request, as a path of keys."""
    if isinstance(value, dict):
        for key, inner in value.items():
            yield (*prefix, key)
            yield from _paths(inner, (*prefix, key))


def _with(base: dict[str, Any], path: tuple[Any, ...], value: Any) -> dict[str, Any]:
    out = json.loads(json.dumps(base))
    node = out
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    return out


def _answer(evaluator: TrialEvaluator, payload: bytes) -> None:
    from graspbo_common.protocol import PROTOCOL_VERSION

    payload = payload.replace(b'"version": 2', f'"version": {PROTOCOL_VERSION}'.encode())
    try:
        request = decode_request(payload)
    except ProtocolError as exc:
        assert "\n" not in str(exc)
        return
    try:
        evaluator.evaluate(request)
    except GraspboError as exc:
        assert "\n" not in str(exc), str(exc)


FIELDS = [(name, path) for name, base in (("grasp", GRASP), ("branin", BRANIN))
          for path in _paths(base)]  # fmt: skip


@pytest.mark.parametrize(("base", "path"), FIELDS, ids=[f"{b}:{'.'.join(p)}" for b, p in FIELDS])
def test_every_field_set_to_every_hostile_value_is_answered_or_refused(
    evaluator: TrialEvaluator, base: str, path: tuple[str, ...]
) -> None:
    request = GRASP if base == "grasp" else BRANIN
    for value in HOSTILE:
        _answer(evaluator, json.dumps(_with(request, path, value)).encode())
    overflowing = json.dumps(_with(request, path, 12345.5)).replace("12345.5", OVERFLOW)
    _answer(evaluator, overflowing.encode())


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    st.sampled_from(FIELDS),
    st.recursive(
        st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False) | st.text(),
        lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(), inner, max_size=3),
        max_leaves=6,
    ),
)
def test_any_value_in_any_field_is_answered_or_refused(
    evaluator: TrialEvaluator, field: tuple[str, tuple[str, ...]], value: Any
) -> None:
    base, path = field
    request = GRASP if base == "grasp" else BRANIN
    _answer(evaluator, json.dumps(_with(request, path, value)).encode())
