"""Zenoh session configuration, built the same way by every graspbo process.

Multicast scouting and gossip are off everywhere: peers find each other only through the
endpoints they are given, so tests on loopback never reach another machine and a run never
joins a stranger's router. Worker sessions announce a short lease so a frozen worker is
noticed in about a second (the lease a session *announces* is what others use to drop it).

A deployment may start from a Zenoh 1.x JSON5 file (``--zenoh-config``, see ``deploy/``) for
what graspbo does not decide itself: TLS certificates, user/password authentication, access
control, buffer sizes. graspbo's own settings are applied on top of the file: the mode, the
endpoints given on the command line, scouting off and the worker lease. Endpoints not given on
the command line are taken from the file, and only where the file has none either does a
session fall back to ``DEFAULT_ENDPOINT`` on loopback (never Zenoh's all-interfaces default).

:func:`unanswered` words why a query brought nothing the same way wherever one is asked.
"""

from __future__ import annotations

import argparse
import json
import re
from pathlib import Path
from typing import Any, Literal

from graspbo_common.errors import GraspboError

__all__ = [
    "DEFAULT_ENDPOINT",
    "ZenohConfigError",
    "ZenohConnectError",
    "add_zenoh_config_argument",
    "endpoints_of",
    "load_config_file",
    "open_session",
    "session_config",
    "unanswered",
]

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"
Mode = Literal["router", "client", "peer"]

# Settings in a config file that name files: a missing one is reported by name at start-up
# rather than as Zenoh's "Unable to connect" (a TLS link with a missing CA just fails).
FILE_SETTINGS = (
    "transport/link/tls/root_ca_certificate",
    "transport/link/tls/listen_certificate",
    "transport/link/tls/listen_private_key",
    "transport/link/tls/connect_certificate",
    "transport/link/tls/connect_private_key",
    "transport/auth/usrpwd/dictionary_file",
)
_RUST_LOCATION = re.compile(r"\s+at\s+\S+\.rs:\d+\.?\s*$")


def unanswered(key: str, timeout_s: float, waited_s: float, errors: list[str]) -> str:
    """Why a query on ``key`` that ended after ``waited_s`` brought no sample, told by how
    long it took: Zenoh ends a query at once when nothing serves its key, and at its timeout
    with an error reply of its own, ``Timeout``, which is not the server refusing."""
    if waited_s >= timeout_s:
        refusals = [e for e in errors if e != "Timeout"]
        also = f"; refused: {'; '.join(refusals)}" if refusals else ""
        return f"no answer within {timeout_s:g} s{also}"
    if errors:
        return f"refused: {'; '.join(errors)}"
    return f"no reply: nothing answers on {key}"


class ZenohConfigError(GraspboError, ValueError):
    """A ``--zenoh-config`` file that is missing, not JSON5, or not a Zenoh 1.x config."""


class ZenohConnectError(GraspboError, ConnectionError):
    """A session that could not be opened (router down, wrong endpoint or credentials)."""


def _one_line(exc: BaseException) -> str:
    text = _RUST_LOCATION.sub("", str(exc).strip())
    return " ".join(text.split())


def load_config_file(path: str | Path) -> Any:
    """The ``zenoh.Config`` in a JSON5 file, with every file it names checked to exist."""
    import zenoh

    path = Path(path)
    if not path.is_file():
        raise ZenohConfigError(
            f"Zenoh config file {path} does not exist: expected a Zenoh 1.x JSON5 file "
            "(examples in deploy/etc/graspbo/ and deploy/secure/)"
        )
    try:
        config = zenoh.Config.from_file(str(path))
    except Exception as exc:
        raise ZenohConfigError(
            f"{path} is not a valid Zenoh 1.x JSON5 config: {_one_line(exc)}"
        ) from None
    for setting in FILE_SETTINGS:
        named = json.loads(config.get_json(setting))
        if named is not None and not Path(named).expanduser().is_file():
            raise ZenohConfigError(f"{path}: {setting} names {named}, which does not exist")
    return config


def add_zenoh_config_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--zenoh-config",
        type=Path,
        default=None,
        metavar="FILE.json5",
        help="Zenoh 1.x config to start from (TLS, authentication, access control; see "
        "deploy/); graspbo's mode, endpoints, scouting off and lease are applied on top",
    )


def _is_default(config: Any, key: str) -> bool:
    import zenoh

    return bool(json.loads(config.get_json(key)) == json.loads(zenoh.Config().get_json(key)))


def _insert_endpoints(config: Any, kind: str, endpoints: list[str]) -> None:
    for endpoint in endpoints:
        try:  # one at a time, to name the bad one
            config.insert_json5(f"{kind}/endpoints", json.dumps([endpoint]))
        except Exception:
            raise ZenohConfigError(
                f"--{kind} {endpoint!r} is not a Zenoh endpoint: expected PROTOCOL/ADDRESS, "
                "e.g. tcp/127.0.0.1:7447 or tls/router.example.org:7447"
            ) from None
    config.insert_json5(f"{kind}/endpoints", json.dumps(endpoints))


def session_config(
    mode: Mode,
    connect: list[str] | None = None,
    listen: list[str] | None = None,
    lease_ms: int | None = None,
    extra: dict[str, Any] | None = None,
    config_file: str | Path | None = None,
) -> Any:
    """A ``zenoh.Config``; ``extra`` maps JSON5 paths (``transport/link/tls/...``) to values.

    With ``config_file`` the file is the base and everything else is applied on top of it;
    ``connect``/``listen`` left as None then keep the file's endpoints.
    """
    import zenoh

    config = zenoh.Config() if config_file is None else load_config_file(config_file)
    config.insert_json5("mode", json.dumps(mode))
    config.insert_json5("scouting/multicast/enabled", "false")
    config.insert_json5("scouting/gossip/enabled", "false")
    if connect:
        _insert_endpoints(config, "connect", connect)
    elif config_file is not None and mode != "router" and _is_default(config, "connect/endpoints"):
        config.insert_json5("connect/endpoints", json.dumps([DEFAULT_ENDPOINT]))
    if listen is not None:
        _insert_endpoints(config, "listen", listen)
    elif config_file is not None and mode == "router" and _is_default(config, "listen/endpoints"):
        config.insert_json5("listen/endpoints", json.dumps([DEFAULT_ENDPOINT]))
    if lease_ms is not None:
        config.insert_json5("transport/link/tx/lease", json.dumps(int(lease_ms)))
        # Keep-alives must be sent several times per lease or the link is dropped.
        config.insert_json5("transport/link/tx/keep_alive", "4")
    for path, value in (extra or {}).items():
        config.insert_json5(path, json.dumps(value))
    return config


def endpoints_of(config: Any, mode: Mode) -> list[str]:
    """The endpoints a session will connect to (client) or listen on (router), for messages."""
    key = "listen/endpoints" if mode == "router" else "connect/endpoints"
    value = json.loads(config.get_json(key))
    if isinstance(value, dict):
        value = value.get(mode, [])
    return [str(v) for v in value]


def open_session(config: Any, mode: Mode) -> Any:
    """``zenoh.open(config)``, with a failure reported as one line that names the endpoints."""
    import zenoh

    try:
        return zenoh.open(config)
    except Exception as exc:
        where = ", ".join(endpoints_of(config, mode)) or "no endpoint"
        if mode == "router":
            raise ZenohConnectError(
                f"cannot start the Zenoh router on {where}: {_one_line(exc)}"
            ) from None
        raise ZenohConnectError(
            f"cannot connect to the Zenoh router at {where}: {_one_line(exc)} "
            "(is the router running there, and are the certificates and credentials of "
            "--zenoh-config the ones it expects?)"
        ) from None
