"""One real worker process answering real Zenoh queries: good requests and bad ones."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from graspbo_common import keys
from graspbo_common.protocol import (
    PROTOCOL_VERSION,
    ObjectiveSpec,
    ParameterSpec,
    PoseNoiseSpec,
    TrialError,
    TrialResult,
)
from graspbo_common.zenoh_config import session_config
from launching import (
    SLOW_OBJECTIVE,
    ask_worker,
    one_reply,
    pid_alive,
    trial_request,
    wait_for_worker,
)
from support import GRASPBO

from graspbo.launch import free_port


@pytest.fixture(scope="module")
def worker() -> Iterator[tuple[Any, subprocess.Popen[bytes]]]:
    """A real worker process and the router session it serves on."""
    import zenoh

    endpoint = f"tcp/127.0.0.1:{free_port()}"
    router = zenoh.open(session_config("router", listen=[endpoint]))
    proc = subprocess.Popen(
        [GRASPBO, "worker", "--connect", endpoint, "--id", "w-test"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        wait_for_worker(router, "w-test")
        yield router, proc
    finally:
        proc.terminate()
        proc.wait(timeout=10)
        router.close()


@pytest.fixture(scope="module")
def worker_session(worker: tuple[Any, subprocess.Popen[bytes]]) -> Any:
    return worker[0]


def ask(session: Any, payload: bytes) -> list[tuple[bool, bytes]]:
    return ask_worker(session, "w-test", payload)


def one(session: Any, payload: bytes) -> TrialResult | TrialError:
    return one_reply(session, "w-test", payload)


def test_worker_evaluates_a_grasp_and_sends_what_a_viewer_needs(worker_session) -> None:
    reply = one(
        worker_session,
        trial_request(
            ObjectiveSpec("grasp", object="sphere"), {"distance_m": 0.01, "offset_m": 0.0}
        ),
    )
    assert isinstance(reply, TrialResult), reply
    assert reply.worker_id == "w-test" and reply.trial == 0
    assert reply.grasp is not None and reply.grasp.link_poses
    assert reply.diagnostics["n_contacts"] == len(reply.grasp.contact_points)
    assert "backoff_m" in reply.diagnostics and "finger_stops" in reply.diagnostics
    # The request chooses how the hand grasps: OpenRAVE's free-flying approach, breakaway.
    spec = ObjectiveSpec("grasp", object="sphere", procedure="approach", closure="breakaway")
    approach = one(worker_session, trial_request(spec, {"distance_m": 0.0, "offset_m": 0.0}))
    assert isinstance(approach, TrialResult), approach
    assert "palm" in approach.grasp.contact_links
    # And which hand: the same worker closes the parallel gripper on the next request.
    jaws = ObjectiveSpec("grasp", object="cuboid", hand="parallel")
    reply = one(worker_session, trial_request(jaws, {"distance_m": 0.01, "offset_m": 0.0}))
    assert isinstance(reply, TrialResult), reply
    assert reply.diagnostics["finger_stops"] == {"left": "object", "right": "object"}
    assert set(reply.grasp.contact_links) == {"left_pad", "right_pad"}
    assert set(reply.grasp.joint_angles) == {"left_finger", "right_finger"}


def test_worker_evaluates_a_synthetic_objective(worker_session) -> None:
    reply = one(
        worker_session, trial_request(ObjectiveSpec("branin"), {"x1": 3.14159, "x2": 2.275})
    )
    assert isinstance(reply, TrialResult)
    assert reply.value == pytest.approx(-0.397887, abs=1e-4)


@pytest.mark.parametrize(
    ("objective", "params", "message"),
    [
        (ObjectiveSpec("os:system"), {"a": 1.0}, "not served by this worker"),
        (
            ObjectiveSpec("grasp", object="cup"),
            {"distance_m": 0.01},
            "unknown object 'cup': expected one of",
        ),
        (ObjectiveSpec("grasp", object="mug"), {"distance_m": 5.0}, "outside its bounds"),
        (
            ObjectiveSpec("grasp", object="mug", closure="soft"),
            {"distance_m": 0.01},
            "unknown closure 'soft': expected one of rigid, breakaway",
        ),
        (
            ObjectiveSpec("grasp", object="mug", procedure="fly"),
            {"distance_m": 0.01},
            "unknown procedure 'fly': expected one of place, approach",
        ),
        (ObjectiveSpec("branin"), {"x1": 1.0}, "missing x2"),
        (
            ObjectiveSpec("grasp", object="mug", hand="robotiq"),
            {"distance_m": 0.01},
            "unknown hand 'robotiq': expected one of barrett, parallel",
        ),
        (
            ObjectiveSpec("grasp", object="mug", hand="parallel"),
            {"distance_m": 0.01, "spread_rad": 1.0},
            "grasp parameter 'spread_rad' does not apply to the parallel hand",
        ),
        (
            ObjectiveSpec("grasp", object="mug", hand="parallel", closure="breakaway"),
            {"distance_m": 0.01},
            "closure 'breakaway' does not apply to the parallel hand: expected rigid",
        ),
    ],
)
def test_worker_rejects_bad_requests_with_a_clear_error(
    worker_session, objective: ObjectiveSpec, params: dict[str, float], message: str
) -> None:
    reply = one(worker_session, trial_request(objective, params))
    assert isinstance(reply, TrialError) and reply.kind == "bad_request"
    assert message in reply.error


def test_malformed_payload_gets_an_error_reply_and_the_worker_keeps_serving(
    worker_session,
) -> None:
    replies = ask(worker_session, b"\x00not json")
    assert len(replies) == 1 and not replies[0][0]
    assert b"malformed trial request" in replies[0][1]
    t = time.perf_counter()
    reply = one(worker_session, trial_request(ObjectiveSpec("branin"), {"x1": 0.0, "x2": 0.0}))
    assert isinstance(reply, TrialResult) and time.perf_counter() - t < 5


def test_a_grasp_that_comes_out_nan_is_a_failed_evaluation_not_a_malformed_reply(
    worker_session,
) -> None:
    # H3: pose noise of 1e300 m (refused by the command line now, not by the protocol) gave
    # NaN link poses, sent as JSON null: the optimiser called the reply malformed and
    # benched a healthy worker for 30 s.
    noise = PoseNoiseSpec(position_sigma_m=1e300)
    request = trial_request(
        ObjectiveSpec("grasp", object="sphere", noise=noise), {"distance_m": 0.01, "offset_m": 0.0}
    )
    reply = one(worker_session, request)
    assert isinstance(reply, TrialError) and reply.kind == "non_finite", reply
    assert reply.error.startswith("the evaluation produced a non-finite "), reply.error
    assert "=nan" in reply.error or "=inf" in reply.error or "=-inf" in reply.error
    good = one(worker_session, trial_request(ObjectiveSpec("branin"), {"x1": 0.0, "x2": 0.0}))
    assert isinstance(good, TrialResult)


def test_a_worker_whose_parent_dies_mid_trial_does_not_outlive_it(tmp_path) -> None:
    # SIGTERM (the parent-death signal) stops a worker only between two trials; one busy with
    # a long trial when `graspbo run` dies must end all the same, not finish the trial first.
    import zenoh

    (tmp_path / "slow.py").write_text(SLOW_OBJECTIVE)
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    router = zenoh.open(session_config("router", listen=[endpoint]))
    parent_code = (
        "import os, subprocess, time\n"
        f"w = subprocess.Popen([{GRASPBO!r}, 'worker', '--connect', {endpoint!r}, '--id',"
        " 'orphan', '--no-warmup', '--allow', 'slow:quality', '--parent-pid', str(os.getpid())])\n"
        "print(w.pid, flush=True)\n"
        "time.sleep(120)\n"
    )
    env = {**os.environ, "PYTHONPATH": str(tmp_path), "GRASPBO_TEST_SLEEP_S": "60"}
    parent = subprocess.Popen(
        [sys.executable, "-c", parent_code], stdout=subprocess.PIPE, text=True, env=env
    )
    assert parent.stdout is not None
    worker_pid = int(parent.stdout.readline())
    try:
        wait_for_worker(router, "orphan")
        payload = trial_request(ObjectiveSpec(name="slow:quality"), {"a": 0.5, "b": 0.5})
        router.get(keys.worker_trial("orphan"), lambda _r: None, payload=payload, timeout=90.0)
        time.sleep(1.0)  # the worker is inside its 60 s trial
        parent.kill()
        parent.wait()
        deadline = time.monotonic() + 10
        while pid_alive(worker_pid) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not pid_alive(worker_pid), "the orphaned worker kept running its trial"
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.kill(worker_pid, signal.SIGKILL)
        if parent.poll() is None:
            parent.kill()
            parent.wait()
        router.close()


# The probe's payload of issue 30 (X1), byte for byte: before the space travelled inline, the
# worker read whatever path a request named, and /dev/zero ran it out of memory.
DEV_ZERO_AS_FILED = (
    b'{"type":"trial_request","run_id":"p","trial":0,"attempt":0,'
    b'"objective":{"name":"branin","space_file":"/dev/zero"},'
    b'"params":{"x1":0.1,"x2":0.2},"version":1}'
)


def _naming_a_file(path: str) -> bytes:
    return (
        b'{"type":"trial_request","run_id":"p","trial":0,"attempt":0,'
        b'"objective":{"name":"branin","space_file":' + json.dumps(path).encode() + b"},"
        b'"params":{"x1":0.1,"x2":0.2},"version":' + str(PROTOCOL_VERSION).encode() + b"}"
    )


@pytest.mark.parametrize("target", ["dev-zero-as-filed", "dev-zero", "a-file-of-the-worker"])
def test_a_request_naming_a_file_of_the_worker_host_is_refused_and_the_worker_serves_on(
    worker: tuple[Any, subprocess.Popen[bytes]], tmp_path: Path, target: str
) -> None:
    session, proc = worker
    # X2: a file on the worker's host (the worker runs on this host), whose content or
    # existence must not come back in a reply.
    secret = tmp_path / "secret.toml"
    secret.write_text("password = 'hunter2' = broken toml\n")
    payload = {
        "dev-zero-as-filed": DEV_ZERO_AS_FILED,
        "dev-zero": _naming_a_file("/dev/zero"),
        "a-file-of-the-worker": _naming_a_file(str(secret)),
    }[target]
    replies = ask(session, payload)
    assert len(replies) == 1 and not replies[0][0], replies
    error = replies[0][1].decode()
    assert error.startswith("malformed trial request:"), error
    assert "unknown field `space_file`" in error and "\n" not in error
    assert "hunter2" not in error and str(secret) not in error
    assert proc.poll() is None
    t = time.perf_counter()
    reply = one(session, trial_request(ObjectiveSpec("branin"), {"x1": 0.0, "x2": 0.0}))
    assert isinstance(reply, TrialResult) and time.perf_counter() - t < 5


def test_the_worker_evaluates_in_the_space_the_request_carries(worker_session) -> None:
    narrow = ObjectiveSpec(
        "branin", space=(ParameterSpec("x1", 0.0, 1.0), ParameterSpec("x2", 0.0, 1.0))
    )
    inside = one(worker_session, trial_request(narrow, {"x1": 0.5, "x2": 0.5}))
    assert isinstance(inside, TrialResult), inside
    # Inside branin's own space, outside the request's: the request's space is the one used.
    outside = one(worker_session, trial_request(narrow, {"x1": 3.0, "x2": 0.5}))
    assert isinstance(outside, TrialError) and outside.kind == "bad_request"
    assert "'x1'=3.0 is outside its bounds [0.0, 1.0]" in outside.error


def _with_space(space: Any, name: str = "branin") -> bytes:
    request = {
        "type": "trial_request",
        "run_id": "p",
        "trial": 0,
        "attempt": 0,
        "objective": {"name": name, "space": space},
        "params": {"x1": 0.1, "x2": 0.2},
        "version": PROTOCOL_VERSION,
    }
    return json.dumps(request).encode().replace(b'"HUGE"', b"1e999")


def _parameter(name: str, low: Any = 0.0, high: Any = 1.0) -> dict[str, Any]:
    return {"name": name, "low": low, "high": high}


@pytest.mark.parametrize(
    ("space", "name", "message"),
    [
        ([_parameter("x1", 1.0, 0.0)], "branin", "parameter 'x1': low must be < high"),
        (
            [_parameter("x1", 0.0, "HUGE")],
            "branin",
            "Number out of range - at `$.objective.space[0].high`",
        ),
        (
            [_parameter("x1", 0.0, "1")],
            "branin",
            "Expected `float`, got `str` - at `$.objective.space[0].high`",
        ),
        ([_parameter("/dev/zero")], "branin", "parameter name '/dev/zero' is not an identifier"),
        (
            [_parameter("x" * 65)],
            "branin",
            "Expected `str` of length <= 64 - at `$.objective.space[0].name`",
        ),
        (
            [_parameter(f"p{i}") for i in range(65)],
            "branin",
            "Expected `array` of length <= 64 - at `$.objective.space`",
        ),
        ([], "branin", "Expected `array` of length >= 1 - at `$.objective.space`"),
        ([_parameter("x1"), _parameter("x1")], "branin", "duplicate parameter names: x1"),
        ([{**_parameter("x1"), "file": "/etc/passwd"}], "branin", "unknown field `file`"),
        ([_parameter("distance_m")], "grasp", "the grasp objective's space comes from"),
    ],
)
def test_a_bad_inline_space_is_refused_naming_the_field_and_the_worker_serves_on(
    worker: tuple[Any, subprocess.Popen[bytes]], space: Any, name: str, message: str
) -> None:
    session, proc = worker
    replies = ask(session, _with_space(space, name))
    assert len(replies) == 1 and not replies[0][0], replies
    error = replies[0][1].decode()
    assert error.startswith("malformed trial request:") and message in error, error
    assert "\n" not in error
    assert proc.poll() is None
    reply = one(session, trial_request(ObjectiveSpec("branin"), {"x1": 0.0, "x2": 0.0}))
    assert isinstance(reply, TrialResult)


def test_a_negative_noise_seed_is_a_malformed_request_not_a_failed_evaluation(
    worker: tuple[Any, subprocess.Popen[bytes]],
) -> None:
    # C6 of issue 30: NumPy refused the seed mid-grasp, and the worker answered a failed
    # evaluation ("ValueError: expected non-negative integer", a traceback in its log): the
    # request was wrong, not the evaluation, and nothing named the field.
    session, proc = worker
    noisy = ObjectiveSpec("grasp", object="sphere", noise=PoseNoiseSpec(position_sigma_m=0.002))
    good = trial_request(noisy, {"distance_m": 0.01, "offset_m": 0.0})
    assert b'"noise_seed":0' in good
    replies = ask(session, good.replace(b'"noise_seed":0', b'"noise_seed":-1'))
    assert len(replies) == 1 and not replies[0][0], replies
    error = replies[0][1].decode()
    assert error.startswith("malformed trial request:") and "`$.noise_seed`" in error, error
    assert "\n" not in error
    assert proc.poll() is None
    reply = one(session, good)
    assert isinstance(reply, TrialResult), reply


def test_an_allowed_objective_that_calls_sys_exit_fails_its_trial_and_the_worker_serves_on(
    tmp_path: Path,
) -> None:
    import zenoh

    (tmp_path / "quits.py").write_text("import sys\n\ndef quality(params):\n    sys.exit(3)\n")
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    router = zenoh.open(session_config("router", listen=[endpoint]))
    proc = subprocess.Popen(
        [GRASPBO, "worker", "--connect", endpoint, "--id", "w-quits", "--no-warmup",
         "--allow", "quits:quality"],
        env={**os.environ, "PYTHONPATH": str(tmp_path)},
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )  # fmt: skip
    try:
        wait_for_worker(router, "w-quits")
        space = (ParameterSpec("a", 0.0, 1.0),)
        payload = trial_request(ObjectiveSpec("quits:quality", space=space), {"a": 0.5})
        reply = one_reply(router, "w-quits", payload)
        assert isinstance(reply, TrialError) and "SystemExit: 3" in reply.error, reply
        assert proc.poll() is None  # still serving
        reply = one_reply(
            router, "w-quits", trial_request(ObjectiveSpec("branin"), {"x1": 3.14159, "x2": 2.275})
        )
        assert isinstance(reply, TrialResult)
    finally:
        proc.terminate()
        proc.wait(timeout=10)
        router.close()
