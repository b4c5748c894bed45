"""``--zenoh-config``: a Zenoh file as the base, graspbo's settings on top, one-line errors."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from deploy.deployment import Services
from graspbo_common.zenoh_config import ZenohConfigError, session_config
from support import run_graspbo

from graspbo.launch import free_port


def value(config: object, key: str) -> object:
    return json.loads(config.get_json(key))  # type: ignore[attr-defined]


def test_graspbo_settings_override_the_file_but_its_other_settings_stay(tmp_path: Path) -> None:
    path = tmp_path / "base.json5"
    path.write_text(
        """{
          mode: "peer",  // graspbo decides the mode
          connect: { endpoints: ["tcp/127.0.0.1:1"] },
          scouting: { multicast: { enabled: true } },
          transport: { link: { tx: { lease: 20000 }, rx: { buffer_size: 12345 } } },
        }"""
    )
    config = session_config("client", ["tcp/127.0.0.1:2"], lease_ms=1500, config_file=path)
    assert value(config, "mode") == "client"
    assert value(config, "connect/endpoints") == ["tcp/127.0.0.1:2"]
    assert value(config, "scouting/multicast/enabled") is False
    assert value(config, "scouting/gossip/enabled") is False
    assert value(config, "transport/link/tx/lease") == 1500
    assert value(config, "transport/link/rx/buffer_size") == 12345
    # Endpoints left off the command line come from the file.
    assert value(session_config("client", None, config_file=path), "connect/endpoints") == [
        "tcp/127.0.0.1:1"
    ]


def test_a_file_without_endpoints_falls_back_to_loopback_not_every_interface(
    tmp_path: Path,
) -> None:
    path = tmp_path / "empty.json5"
    path.write_text("{}")
    assert value(session_config("router", config_file=path), "listen/endpoints") == [
        "tcp/127.0.0.1:7447"
    ]
    assert value(session_config("client", config_file=path), "connect/endpoints") == [
        "tcp/127.0.0.1:7447"
    ]


BAD_CONFIGS = {
    "missing": (None, "does not exist: expected a Zenoh 1.x JSON5 file"),
    "not-json5": ('{ mode: "client", ', "is not a valid Zenoh 1.x JSON5 config"),
    "unknown-key": ("{ not_a_zenoh_setting: 1 }", "unknown field `not_a_zenoh_setting`"),
    "missing-certificate": (
        '{ transport: { link: { tls: { root_ca_certificate: "/nonexistent/ca.pem" } } } }',
        "transport/link/tls/root_ca_certificate names /nonexistent/ca.pem",
    ),
}
# Every case on the worker; one each on the router and the optimiser (3 s to start).
CASES = [("worker", case) for case in BAD_CONFIGS] + [
    ("router", "missing-certificate"),
    ("optimizer", "not-json5"),
]


@pytest.mark.parametrize(("command", "case"), CASES, ids=[f"{c}-{k}" for c, k in CASES])
def test_a_bad_config_file_stops_each_service_with_one_line(
    tmp_path: Path, command: str, case: str
) -> None:
    text, expected = BAD_CONFIGS[case]
    path = tmp_path / "config.json5"
    if text is not None:
        path.write_text(text)
    with pytest.raises(ZenohConfigError) as raised:
        session_config("client", config_file=path)
    assert expected in str(raised.value) and "\n" not in str(raised.value)
    extra = ["--objective", "branin"] if command == "optimizer" else []
    result = run_graspbo(command, "--zenoh-config", str(path), *extra, timeout=60)
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith(f"graspbo {command}: error: ")
    assert expected in lines[0]
    assert ".rs:" not in lines[0]  # no Rust source locations in a user-facing message


def test_the_worker_module_reports_a_bad_config_in_one_line_too(tmp_path: Path) -> None:
    # `python -m graspbo_worker.service` is what worker-only hosts and the worker image run.
    result = subprocess.run(
        [sys.executable, "-m", "graspbo_worker.service", "--zenoh-config", str(tmp_path / "x")],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert result.returncode == 2
    assert result.stderr.strip().splitlines() == [
        f"graspbo worker: error: Zenoh config file {tmp_path / 'x'} does not exist: expected a "
        "Zenoh 1.x JSON5 file (examples in deploy/etc/graspbo/ and deploy/secure/)"
    ]


def test_a_worker_with_a_config_file_and_no_connect_option_uses_the_files_router(
    tmp_path: Path,
) -> None:
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    config = tmp_path / "worker.json5"
    config.write_text(json.dumps({"connect": {"endpoints": [endpoint]}}))
    services = Services(tmp_path)
    try:
        services.start("router", "router", "--listen", endpoint)
        services.wait_for_log("router", "listening on")
        services.start("worker", "worker", "--zenoh-config", str(config), "--no-warmup")
        services.wait_for_log("worker", "serving on")
    finally:
        services.end_all()
