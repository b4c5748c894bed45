"""Secure mode on loopback: TLS on every link, user/password authentication, access control.

The certificates, passwords and configs are made at test time by the script the guide tells
users to run (deploy/secure/make-secrets.sh, openssl) into a temporary folder; the router, the
workers and the optimiser are the real ``graspbo`` commands with those configs.
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import trimesh
from deploy.deployment import DEPLOY, Services, assert_each_trial_completed_once, read_journal
from graspbo_common import keys
from graspbo_common.protocol import ObjectiveSpec, TrialRequest, decode_reply, encode
from support import GRASPBO

from graspbo.launch import free_port

MAKE_SECRETS = DEPLOY / "secure" / "make-secrets.sh"


@pytest.fixture(scope="module")
def secrets(tmp_path_factory: pytest.TempPathFactory) -> Path:
    if shutil.which("openssl") is None:
        pytest.skip("openssl is not installed: make-secrets.sh needs it")
    out = tmp_path_factory.mktemp("tls") / "secrets"
    subprocess.run(
        ["bash", str(MAKE_SECRETS), str(out), "localhost", "IP:127.0.0.1"],
        check=True,
        capture_output=True,
        timeout=60,
    )
    return out


@pytest.fixture(scope="module")
def router(secrets: Path, tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    """A secure router on loopback; yields the TLS endpoint clients connect to."""
    port = free_port()
    services = Services(tmp_path_factory.mktemp("router"))
    services.start(
        "router",
        "router",
        "--zenoh-config",
        str(secrets / "router.json5"),
        "--listen",
        f"tls/127.0.0.1:{port}",
    )
    try:
        services.wait_for_log("router", "listening on")
        yield f"tls/localhost:{port}"  # the name in the router's certificate
    finally:
        services.end_all()


@pytest.fixture
def services(tmp_path: Path) -> Iterator[Services]:
    s = Services(tmp_path)
    try:
        yield s
    finally:
        s.end_all()


def variant(secrets: Path, role: str, tmp: Path, name: str, edit: str) -> Path:
    """A copy of a role's config with a 'wrong-password' or with 'no-password' at all.

    Each also waits 2 s instead of 30 for the router, so a refused worker gives up quickly.
    """
    text = (secrets / f"{role}.json5").read_text().replace("timeout_ms: 30000", "timeout_ms: 2000")
    if edit == "wrong-password":
        text = re.sub(r'password: "[^"]+"', 'password: "not-the-password"', text)
    elif edit == "no-password":
        text = re.sub(r"\n\s*auth: \{ usrpwd: \{[^}]*\} \},", "", text)
    assert text != (secrets / f"{role}.json5").read_text()
    path = tmp / f"{name}.json5"
    path.write_text(text)
    return path


def start_worker(
    services: Services, name: str, config: Path, endpoint: str, *extra: str, log: str = ""
) -> subprocess.Popen[bytes]:
    """Worker ``name`` (its id), logging to ``log`` (default: its name) + ``.log``."""
    return services.start(
        log or name,
        "worker",
        "--zenoh-config",
        str(config),
        "--connect",
        endpoint,
        "--id",
        name,
        "--no-warmup",
        *extra,
    )


def run_optimizer(
    services: Services,
    secrets: Path,
    endpoint: str,
    trials: int,
    objective: tuple[str, ...] = ("--objective", "branin"),
) -> dict:
    proc = subprocess.run(
        [
            GRASPBO,
            "optimizer",
            "--zenoh-config",
            str(secrets / "optimizer.json5"),
            "--connect",
            endpoint,
            *objective,
            "--strategy",
            "random",
            "--max-trials",
            str(trials),
            "--no-record",
            "--quiet",
            "--json",
            "--wait-for-workers",
            "20",
            "--out",
            str(services.cwd / "runs"),
        ],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr + services.logs()
    return json.loads(proc.stdout)


def request_for(worker: str) -> bytes:
    return encode(
        TrialRequest(
            run_id="intruder",
            trial=0,
            attempt=0,
            objective=ObjectiveSpec("branin"),
            params={"x1": 0.0, "x2": 0.0},
            noise_seed=0,
        )
    )


def replies_to(config: Path, endpoint: str, key: str, payload: bytes) -> list[bytes]:
    """Every OK reply a session with ``config`` gets to one query on ``key``."""
    import zenoh
    from graspbo_common.zenoh_config import session_config

    with zenoh.open(session_config("client", [endpoint], config_file=config)) as session:
        replies = session.get(key, payload=payload, timeout=3.0)
        return [r.ok.payload.to_bytes() for r in replies if r.ok is not None]


def test_an_authenticated_worker_serves_a_run_and_refused_ones_never_join(
    secrets: Path, router: str, services: Services, tmp_path: Path
) -> None:
    start_worker(services, "good", secrets / "worker.json5", router)
    wrong = variant(secrets, "worker", tmp_path, "wrong", "wrong-password")
    start_worker(services, "wrong-password", wrong, router)
    missing = variant(secrets, "worker", tmp_path, "missing", "no-password")
    start_worker(services, "no-password", missing, router)
    services.wait_for_log("good", "serving on")

    summary = run_optimizer(services, secrets, router, trials=12)
    assert summary["workers_seen"] == ["good"]
    records = read_journal(Path(summary["run_dir"]) / "trials.jsonl")
    assert_each_trial_completed_once(records, 12)
    assert {r.get("worker") for r in records if r.get("worker")} == {"good"}

    # The refused workers never opened a session: they exit with one line saying why.
    for name in ("wrong-password", "no-password"):
        proc = next(p for n, p, _ in services.procs if n == name)
        assert proc.wait(timeout=30) == 2, services.log(name)
        assert "cannot connect to the Zenoh router at tls/localhost" in services.log(name)
        assert "serving on" not in services.log(name)


def test_only_the_optimizer_credentials_can_issue_trials(
    secrets: Path, router: str, services: Services
) -> None:
    start_worker(services, "target", secrets / "worker.json5", router)
    services.wait_for_log("target", "serving on")
    key = keys.worker_trial("target")
    # A session with worker credentials (say, a compromised worker host): the router drops
    # its query, so the worker never sees it.
    assert replies_to(secrets / "worker.json5", router, key, request_for("target")) == []
    # The same query from the optimiser's credentials is answered by that worker.
    answered = replies_to(secrets / "optimizer.json5", router, key, request_for("target"))
    assert len(answered) == 1
    assert decode_reply(answered[0]).worker_id == "target"

    proc = next(p for n, p, _ in services.procs if n == "target")
    proc.terminate()
    proc.wait(timeout=10)
    assert "worker target served 1 trials" in services.log("target")


def test_a_session_without_the_worker_role_cannot_pose_as_a_worker(
    secrets: Path, router: str, services: Services
) -> None:
    import zenoh
    from graspbo_common.zenoh_config import session_config

    start_worker(services, "real", secrets / "worker.json5", router)
    services.wait_for_log("real", "serving on")
    seen: list[str] = []
    lock = threading.Lock()

    def on_query(query: object) -> None:
        with lock:
            seen.append(str(query.key_expr))  # type: ignore[attr-defined]
        query.drop()  # type: ignore[attr-defined]

    config = session_config("client", [router], config_file=secrets / "optimizer.json5")
    with zenoh.open(config) as impostor:
        queryable = impostor.declare_queryable(keys.worker_trial("impostor"), on_query)
        token = impostor.liveliness().declare_token(keys.worker_alive("impostor"))
        time.sleep(0.3)
        summary = run_optimizer(services, secrets, router, trials=6)
        asked = replies_to(
            secrets / "optimizer.json5", router, keys.worker_trial("impostor"), b"{}"
        )
        token.undeclare()
        queryable.undeclare()
    assert summary["workers_seen"] == ["real"]  # its token never reached the optimiser
    assert asked == []
    assert seen == []  # no query reached its queryable


def test_the_secure_router_refuses_to_listen_on_plain_tcp(secrets: Path) -> None:
    from support import run_graspbo

    endpoint = f"tcp/127.0.0.1:{free_port()}"
    result = run_graspbo(
        "router", "--zenoh-config", str(secrets / "router.json5"), "--listen", endpoint, timeout=30
    )
    assert result.returncode == 2
    assert f"cannot start the Zenoh router on {endpoint}" in result.stderr
    assert "Unsupported protocol: tcp" in result.stderr


def test_two_workers_grasp_a_users_mesh_fetched_from_the_optimiser(
    secrets: Path, router: str, services: Services, tmp_path: Path
) -> None:
    # F1 of issue 30: the ACL had no rule for graspbo/v1/asset/*, so no worker could fetch
    # the run's mesh and every --object-file trial failed.
    mesh = tmp_path / "box.obj"
    trimesh.creation.box((0.05, 0.04, 0.06)).export(mesh)
    # A cache each: both workers must fetch the mesh through the router.
    caches = {name: tmp_path / f"cache-{name}" for name in ("mesh-a", "mesh-b")}
    for name, cache in caches.items():
        start_worker(services, name, secrets / "worker.json5", router, "--asset-cache", str(cache))
    for name in caches:
        services.wait_for_log(name, "serving on")

    summary = run_optimizer(
        services, secrets, router, trials=8, objective=("--object-file", str(mesh), "--dims", "2")
    )
    assert sorted(summary["workers_seen"]) == ["mesh-a", "mesh-b"]
    records = read_journal(Path(summary["run_dir"]) / "trials.jsonl")
    assert_each_trial_completed_once(records, 8)  # none failed: "cannot fetch mesh" is gone
    assert {r["worker"] for r in records if r.get("event") == "completed"} == set(caches)
    sha256 = summary["objective"]["object_sha256"]
    for cache in caches.values():
        assert [p.name for p in cache.iterdir()] == [f"{sha256}.obj"]


def test_a_second_worker_with_an_id_in_use_is_refused_and_the_first_serves_on(
    secrets: Path, router: str, services: Services
) -> None:
    # F2 of issue 30: the liveliness query that finds a live worker with the same id was
    # denied, so the second worker joined and every trial on that key was computed twice.
    first = start_worker(services, "taken", secrets / "worker.json5", router)
    services.wait_for_log("taken", "serving on")
    second = start_worker(services, "taken", secrets / "worker.json5", router, log="second")
    assert second.wait(timeout=30) == 2, services.logs()
    log = services.log("second")
    errors = [line for line in log.splitlines() if "error" in line.lower()]
    assert errors == [
        "graspbo worker: error: worker id 'taken' is already serving on this router: give this "
        "worker another --id (or stop the other one)"
    ], log
    assert "serving on graspbo/" not in log

    assert first.poll() is None
    answered = replies_to(
        secrets / "optimizer.json5", router, keys.worker_trial("taken"), request_for("taken")
    )
    assert len(answered) == 1  # one worker on the key: asked once, answered once
    assert decode_reply(answered[0]).worker_id == "taken"


def test_a_secure_run_is_recorded_and_resumes_where_it_stopped(
    secrets: Path, router: str, services: Services
) -> None:
    # Issue 30 (what to build 3): resume and the recording through the secure set-up, as in a
    # plain one: the journal and the Rerun recording are the optimiser's, on its own disk.
    rr_chunk = pytest.importorskip("rerun.chunk")
    start_worker(services, "w-resume", secrets / "worker.json5", router)
    services.wait_for_log("w-resume", "serving on")
    base = [GRASPBO, "optimizer", "--zenoh-config", str(secrets / "optimizer.json5"),
            "--connect", router, "--quiet", "--json", "--wait-for-workers", "20"]  # fmt: skip
    first = subprocess.run(
        [*base, "--objective", "branin", "--max-trials", "4", "--run-id", "sec",
         "--out", str(services.cwd / "runs")],
        capture_output=True, text=True, timeout=180, check=False,
    )  # fmt: skip
    assert first.returncode == 0, first.stderr + services.logs()
    run_dir = services.cwd / "runs" / "sec"
    resumed = subprocess.run(
        [*base, "--resume", str(run_dir), "--max-trials", "7"],
        capture_output=True, text=True, timeout=180, check=False,
    )  # fmt: skip
    assert resumed.returncode == 0, resumed.stderr + services.logs()
    records = read_journal(run_dir / "trials.jsonl")
    assert_each_trial_completed_once(records, 7)
    assert [r["event"] for r in records].count("resumed") == 1
    # The first part's recording, and the resumed part's beside it (a file each).
    drawn = {}
    for name in ("recording.rrd", "recording-2.rrd"):
        trials: set[int] = set()
        for chunk in rr_chunk.RrdReader(run_dir / name).stream().to_chunks():
            batch = chunk.to_record_batch()
            if "trial" in batch.schema.names:
                trials |= {t for t in batch.column("trial").to_pylist() if t is not None}
        drawn[name] = trials
    assert {0, 1, 2, 3} <= drawn["recording.rrd"] and {4, 5, 6} <= drawn["recording-2.rrd"]
