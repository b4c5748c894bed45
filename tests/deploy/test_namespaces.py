"""Three hosts in network namespaces: router and optimiser on A, one worker each on B and C.

    B (198.18.1.2) ──veth── (198.18.1.1) A (198.18.2.1) ──veth── (198.18.2.2) C

Each process runs with the deploy/etc/graspbo configs, as on real hosts. The addresses are in
198.18.0.0/15 (set aside for network benchmarks, RFC 2544) and exist only inside the
namespaces this test makes; every namespace (and with it every veth) and every process is
removed at the end, whatever happened. Needs root and iproute2; skipped otherwise.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import subprocess
import time
import uuid
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest
from deploy.deployment import (
    DEPLOY,
    Services,
    assert_each_trial_completed_once,
    read_journal,
    wait_for_journal,
)
from launching import SLOW_OBJECTIVE, completed, in_flight_on

PORT = 7447
ETC = DEPLOY / "etc" / "graspbo"


def ip(*args: str, check: bool = True) -> subprocess.CompletedProcess[str]:
    return subprocess.run(["ip", *args], check=check, capture_output=True, text=True, timeout=10)


def namespaces_unavailable() -> str | None:
    if shutil.which("ip") is None:
        return "iproute2 (`ip`) is not installed"
    if os.geteuid() != 0:
        return "network namespaces need root"
    probe = f"gbo-probe-{uuid.uuid4().hex[:8]}"
    made = ip("netns", "add", probe, check=False)
    if made.returncode != 0:
        return f"`ip netns add` fails here: {made.stderr.strip()}"
    ip("netns", "del", probe, check=False)
    return None


@dataclass
class Hosts:
    a: str
    b: str
    c: str

    def exec_in(self, ns: str) -> tuple[str, ...]:
        return ("ip", "netns", "exec", ns)


@pytest.fixture
def hosts() -> Iterator[Hosts]:
    reason = namespaces_unavailable()
    if reason:
        pytest.skip(reason)
    tag = uuid.uuid4().hex[:8]
    h = Hosts(f"gbo-{tag}-a", f"gbo-{tag}-b", f"gbo-{tag}-c")
    made: list[str] = []
    try:
        for ns in (h.a, h.b, h.c):
            ip("netns", "add", ns)
            made.append(ns)
            ip("-n", ns, "link", "set", "lo", "up")
        # The veths are made inside the namespaces: the host's own stack never sees them.
        for peer, subnet, ours in ((h.b, 1, "tob"), (h.c, 2, "toc")):
            ip(*f"-n {h.a} link add {ours} type veth peer name eth0 netns {peer}".split())
            ip("-n", h.a, "addr", "add", f"198.18.{subnet}.1/24", "dev", ours)
            ip("-n", peer, "addr", "add", f"198.18.{subnet}.2/24", "dev", "eth0")
            ip("-n", h.a, "link", "set", ours, "up")
            ip("-n", peer, "link", "set", "eth0", "up")
        yield h
    finally:
        for ns in made:
            for pid in ip("netns", "pids", ns, check=False).stdout.split():
                with contextlib.suppress(ProcessLookupError):
                    os.kill(int(pid), signal.SIGKILL)
            ip("netns", "del", ns, check=False)
        left = ip("netns", "list", check=False).stdout
        assert not [ns for ns in made if ns in left], f"namespaces left behind: {left}"


@pytest.fixture
def services(tmp_path: Path) -> Iterator[Services]:
    (tmp_path / "slow.py").write_text(SLOW_OBJECTIVE)
    s = Services(tmp_path, env={"GRASPBO_TEST_SLEEP_S": "0.3"})
    try:
        yield s
    finally:
        s.end_all()


def start_router_and_workers(h: Hosts, s: Services) -> None:
    s.start(
        "router",
        "router",
        "--zenoh-config",
        str(ETC / "router.json5"),
        "--listen",
        f"tcp/198.18.1.1:{PORT}",
        "--listen",
        f"tcp/198.18.2.1:{PORT}",
        "--listen",
        f"tcp/127.0.0.1:{PORT}",
        prefix=h.exec_in(h.a),
    )
    s.wait_for_log("router", "listening on")
    for ns, name, router in ((h.b, "host-b", "198.18.1.1"), (h.c, "host-c", "198.18.2.1")):
        s.start(
            name,
            "worker",
            "--zenoh-config",
            str(ETC / "worker.json5"),
            "--connect",
            f"tcp/{router}:{PORT}",
            "--id",
            name,
            "--lease-ms",
            "1000",
            "--no-warmup",
            "--allow",
            "slow:quality",
            prefix=h.exec_in(ns),
        )
    for name in ("host-b", "host-c"):
        s.wait_for_log(name, "serving on")


def start_optimizer(h: Hosts, s: Services, trials: int) -> subprocess.Popen[bytes]:
    return s.start(
        "optimizer",
        "optimizer",
        "--zenoh-config",
        str(ETC / "optimizer.json5"),
        "--connect",
        f"tcp/127.0.0.1:{PORT}",
        "--objective",
        "slow:quality",
        "--max-trials",
        str(trials),
        "--stop-ei",
        "0",
        "--no-record",
        "--quiet",
        "--json",
        "--out",
        "runs",
        "--run-id",
        "netns",
        prefix=h.exec_in(h.a),
    )


def test_a_run_across_three_namespaces_uses_both_remote_workers(
    hosts: Hosts, services: Services
) -> None:
    start_router_and_workers(hosts, services)
    optimizer = start_optimizer(hosts, services, trials=10)
    assert optimizer.wait(timeout=90) == 0, services.logs()
    summary = json.loads(services.log("optimizer").strip().splitlines()[-1])
    assert summary["stopped_by"] == "budget"
    assert summary["workers_seen"] == ["host-b", "host-c"]
    records = read_journal(services.cwd / "runs" / "netns" / "trials.jsonl")
    assert_each_trial_completed_once(records, 10)
    assert {r["worker"] for r in completed(records)} == {"host-b", "host-c"}


def test_a_worker_whose_link_goes_down_mid_trial_has_its_trial_reissued_to_the_other(
    hosts: Hosts, services: Services
) -> None:
    start_router_and_workers(hosts, services)
    optimizer = start_optimizer(hosts, services, trials=14)
    journal = services.cwd / "runs" / "netns" / "trials.jsonl"
    wait_for_journal(journal, lambda r: len(completed(r)) >= 3, "three trials", services=services)
    # Issued within the last 0.1 s of its 0.3 s: still running when the link goes down.
    records = wait_for_journal(
        journal,
        lambda r: in_flight_on(r, "host-b", issued_within_s=0.1) is not None,
        "a trial just issued to host-b",
        services=services,
    )
    trial = in_flight_on(records, "host-b")
    ip("-n", hosts.b, "link", "set", "eth0", "down")
    cut_at = time.time()
    records = wait_for_journal(
        journal,
        lambda r: any(x["event"] == "reissued" and x["trial"] == trial for x in r),
        f"the re-issue of trial {trial}",
        timeout=15,
        services=services,
    )
    reissue = next(x for x in records if x["event"] == "reissued" and x["trial"] == trial)
    assert reissue["worker"] == "host-c"
    assert reissue["attempt"] == 1
    # host-b announced a 1 s lease: the router drops it about a lease after its last message.
    delay_s = reissue["t"] - cut_at
    print(f"trial {trial} re-issued to host-c {delay_s:.2f} s after host-b's link went down")
    assert delay_s < 3.0, delay_s
    assert optimizer.wait(timeout=90) == 0, services.logs()
    records = read_journal(journal)
    assert_each_trial_completed_once(records, 14)
    after_cut = [r for r in completed(records) if r["t"] > reissue["t"]]
    assert after_cut and all(r["worker"] == "host-c" for r in after_cut)
