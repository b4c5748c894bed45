"""Thousands of random and malformed payloads on the service's keys: nothing falls over."""

from __future__ import annotations

import json
import random
import time
from pathlib import Path

from graspbo_common import keys
from graspbo_common.protocol import PROTOCOL_VERSION, ObjectiveSpec, TrialRequest, encode
from graspbo_common.zenoh_config import session_config
from launching import Launch, completed


def garbage(rng: random.Random, valid: bytes) -> bytes:
    choice = rng.randrange(8)
    if choice == 0:
        return rng.randbytes(rng.randrange(0, 512))
    if choice == 1:
        return valid[: rng.randrange(len(valid))]
    if choice == 2:
        return json.dumps({"type": "trial_request", "trial": "x", "params": [1, 2]}).encode()
    if choice == 3:
        return valid.replace(b'"version":%d' % PROTOCOL_VERSION, b'"version":99')
    if choice == 4:
        return valid.replace(b'"a":0.5', b'"a":1e308').replace(b'"b":0.5', b'"b":"nan"')
    if choice == 5:
        return json.dumps([rng.random() for _ in range(50)]).encode()
    if choice == 6:
        return b"\xff\xfe" + rng.randbytes(16)
    return valid.replace(b"slow:quality", b"os:system")


def test_random_and_malformed_payloads_do_not_stop_the_services(
    slow_objective: Path, launches: list[Launch]
) -> None:
    import zenoh

    launch = Launch(
        slow_objective,
        "--objective",
        "slow:quality",
        "--workers",
        "2",
        "--max-trials",
        "40",
        "--max-attempts",
        "6",
        "--stop-ei",
        "0",
        "--quiet",
        # ~6 s of trials: the storm (~3.5 s on a loaded machine) must end first.
        sleep_s=0.25,
    )
    launches.append(launch)
    procs = launch.processes()
    endpoint = procs[0]["endpoint"]
    run_id = launch.run_dir().name
    workers = [p["id"] for p in procs if p["role"] == "worker"]
    rng = random.Random(0)
    valid = encode(
        TrialRequest(
            run_id=run_id,
            trial=0,
            attempt=0,
            objective=ObjectiveSpec("slow:quality"),
            params={"a": 0.5, "b": 0.5},
        )
    )
    # Both real workers are serving before the storm starts.
    launch.wait_for(lambda r: len({x["worker"] for x in completed(r)}) == 2, what="workers")
    with zenoh.open(session_config("client", [endpoint])) as session:
        # A worker that announces itself but never answers, and one that answers garbage.
        ghost = session.liveliness().declare_token(keys.worker_alive("ghost"))

        def hostile_reply(query) -> None:
            with query:
                query.reply(query.key_expr, rng.randbytes(64))

        hostile_q = session.declare_queryable(keys.worker_trial("hostile"), hostile_reply)
        hostile = session.liveliness().declare_token(keys.worker_alive("hostile"))
        targets = [
            keys.run_event(run_id),
            keys.optimizer_alive(run_id),
            *[keys.worker_trial(w) for w in workers],
            *[keys.worker_alive(w) for w in workers],
        ]
        sent = 0
        deadline = time.monotonic() + 60
        while sent < 3000 and time.monotonic() < deadline:
            payload = garbage(rng, valid)
            key = rng.choice(targets)
            if "/trial" in key and rng.random() < 0.5:
                session.get(
                    key, zenoh.handlers.Callback(lambda _r: None), payload=payload, timeout=2.0
                )
            else:
                session.put(key, payload)
            sent += 1
            time.sleep(0.0005)
        assert sent == 3000
        assert launch.proc.poll() is None, "the run should outlast the storm"
        assert launch.wait(timeout=240) == 0
        hostile.undeclare()
        hostile_q.undeclare()
        ghost.undeclare()
    records = launch.journal()
    done = sorted(r["trial"] for r in completed(records))
    assert done == list(range(40))
    assert {r["worker"] for r in completed(records)} <= set(workers)
    logs = "".join(p.read_text() for p in (launch.run_dir() / "workers").glob("*.log"))
    assert "dropping malformed request" in logs
