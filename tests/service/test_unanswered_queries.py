"""Why a query brought nothing, as it happened: nothing serves its key (Zenoh ends the query
at once), the server never answered (the query's timeout), or it refused. Asked of a worker
fetching a user's mesh, and of a run reporting its chosen grasp's robustness."""

from __future__ import annotations

import time
from collections.abc import Iterator
from types import SimpleNamespace
from typing import Any

import pytest
from graspbo_common import keys
from graspbo_common.protocol import ObjectiveSpec
from graspbo_common.zenoh_config import session_config
from graspbo_optimizer.robustness import report_robustness
from graspbo_worker.asset_cache import AssetFetchError
from graspbo_worker.service import fetch_asset

from graspbo.launch import free_port

SHA = "ab" * 32


@pytest.fixture(scope="module")
def sessions() -> Iterator[tuple[Any, Any]]:
    """A router, and a client session on it as a worker has."""
    import zenoh

    endpoint = f"tcp/127.0.0.1:{free_port()}"
    router = zenoh.open(session_config("router", listen=[endpoint]))
    client = zenoh.open(session_config("client", [endpoint]))
    try:
        yield router, client
    finally:
        client.close()
        router.close()


def _failure(client: Any, timeout_s: float) -> tuple[str, float]:
    started = time.monotonic()
    with pytest.raises(AssetFetchError) as error:
        fetch_asset(client, timeout_s, SHA)
    return str(error.value), time.monotonic() - started


def test_a_key_nothing_serves_says_so_not_that_it_waited(sessions: tuple[Any, Any]) -> None:
    # C3 of issue 30: the query ends at once when no queryable matches, and the message said
    # "no answer within 5 s".
    _, client = sessions
    message, waited_s = _failure(client, 5.0)
    assert waited_s < 5.0
    assert f"(no reply: nothing answers on {keys.asset(SHA)})" in message, message
    assert "within" not in message and "\n" not in message


def test_a_server_that_never_answers_is_a_timeout_not_a_refusal(sessions: tuple[Any, Any]) -> None:
    # Zenoh ends a query at its timeout with an error reply "Timeout": it was reported as
    # "refused: Timeout".
    router, client = sessions
    held: list[Any] = []
    queryable = router.declare_queryable(keys.asset(SHA), held.append)
    try:
        time.sleep(0.5)  # until the client's router knows of it
        message, waited_s = _failure(client, 1.0)
    finally:
        queryable.undeclare()
        held.clear()
    assert waited_s >= 1.0
    assert "(no answer within 1 s)" in message and "refused" not in message, message


def test_a_server_that_refuses_is_quoted(sessions: tuple[Any, Any]) -> None:
    router, client = sessions
    queryable = router.declare_queryable(keys.asset(SHA), lambda q: q.reply_err(b"run is over"))
    try:
        time.sleep(0.5)
        message, waited_s = _failure(client, 5.0)
    finally:
        queryable.undeclare()
    assert "(refused: run is over)" in message and waited_s < 5.0, message


def _report(client: Any, worker: str, timeout_s: float) -> tuple[str, float]:
    settings = SimpleNamespace(
        objective=ObjectiveSpec("grasp", object="mug"), run_id="r", seed=0,
        report_executions=8, trial_timeout_s=timeout_s,
    )  # fmt: skip
    started = time.monotonic()
    report = report_robustness(client, [worker], settings, {"distance_m": 0.01}, 7)
    return str(report["error"]), time.monotonic() - started


def test_a_report_from_a_worker_that_is_gone_says_nothing_answers(
    sessions: tuple[Any, Any],
) -> None:
    # The report's own "no answer from w within 60 s" came at once for a worker that left.
    _, client = sessions
    error, waited_s = _report(client, "w-gone", 5.0)
    assert waited_s < 5.0
    assert error == f"w-gone: no reply: nothing answers on {keys.worker_trial('w-gone')}", error


def test_a_report_from_a_worker_that_never_answers_is_a_timeout(
    sessions: tuple[Any, Any],
) -> None:
    # Zenoh's "Timeout" error reply was told as "w-mute answered with an error".
    router, client = sessions
    held: list[Any] = []
    queryable = router.declare_queryable(keys.worker_trial("w-mute"), held.append)
    try:
        time.sleep(0.5)
        error, waited_s = _report(client, "w-mute", 0.5)
    finally:
        queryable.undeclare()
        held.clear()
    # The query waits a second past the trial timeout: the worker's own reply may be late.
    assert waited_s >= 1.5
    assert error == "w-mute: no answer within 1.5 s", error
