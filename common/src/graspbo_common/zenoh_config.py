"""Zenoh session configuration, built the same way by every graspbo process.

Multicast scouting and gossip are off everywhere: peers find each other only through the
endpoints they are given, so tests on loopback never reach another machine and a run never
joins a stranger's router. Worker sessions announce a short lease so a frozen worker is
noticed in about a second (the lease a session *announces* is what others use to drop it).
"""

from __future__ import annotations

import json
from typing import Any, Literal

__all__ = ["DEFAULT_ENDPOINT", "session_config"]

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"
Mode = Literal["router", "client", "peer"]


def session_config(
    mode: Mode,
    connect: list[str] | None = None,
    listen: list[str] | None = None,
    lease_ms: int | None = None,
    extra: dict[str, Any] | None = None,
) -> Any:
    """A ``zenoh.Config``; ``extra`` maps JSON5 paths (``transport/link/tls/...``) to values."""
    import zenoh

    config = zenoh.Config()
    config.insert_json5("mode", json.dumps(mode))
    config.insert_json5("scouting/multicast/enabled", "false")
    config.insert_json5("scouting/gossip/enabled", "false")
    if connect:
        config.insert_json5("connect/endpoints", json.dumps(connect))
    if listen is not None:
        config.insert_json5("listen/endpoints", json.dumps(listen))
    if lease_ms is not None:
        config.insert_json5("transport/link/tx/lease", json.dumps(int(lease_ms)))
        # Keep-alives must be sent several times per lease or the link is dropped.
        config.insert_json5("transport/link/tx/keep_alive", "4")
    for path, value in (extra or {}).items():
        config.insert_json5(path, json.dumps(value))
    return config
