"""A bare Zenoh query and reply between two Python processes on loopback, by reply handler.

    uv run python bench/bench_zenoh_reply.py [--queries 400]

The querier is a router session (as in ``graspbo run``); a second process answers on one key
(callback queryable handing queries to its main thread, as the worker does). Per round the
querier sends a 300-byte payload and waits for the reply and the end of the query, with the
replies delivered by

* ``callback``: a ``zenoh.handlers.Callback`` per query (what the service used before);
* ``fifo``: the default FIFO channel, drained by one standing thread (what it uses now).

Prints the median and p90 round trip and the time of the ``get`` call itself, alternating the
two handlers in two rounds each.
"""

from __future__ import annotations

import argparse
import queue
import socket
import statistics
import subprocess
import sys
import threading
import time
from typing import Any


def answer(endpoint: str) -> None:
    import zenoh

    cfg = zenoh.Config()
    cfg.insert_json5("mode", '"client"')
    cfg.insert_json5("connect/endpoints", f'["{endpoint}"]')
    cfg.insert_json5("scouting/multicast/enabled", "false")
    queries: queue.SimpleQueue[Any] = queue.SimpleQueue()
    with zenoh.open(cfg) as session:
        session.declare_queryable("bench/q", queries.put)
        while True:
            query = queries.get()
            query.reply(query.key_expr, query.payload.to_bytes())
            query.drop()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--queries", type=int, default=400)
    parser.add_argument("--answer", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.answer:
        answer(args.answer)
        return
    import zenoh

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        endpoint = f"tcp/127.0.0.1:{s.getsockname()[1]}"
    cfg = zenoh.Config()
    cfg.insert_json5("mode", '"router"')
    cfg.insert_json5("listen/endpoints", f'["{endpoint}"]')
    cfg.insert_json5("scouting/multicast/enabled", "false")
    cfg.insert_json5("scouting/gossip/enabled", "false")
    with zenoh.open(cfg) as session:
        peer = subprocess.Popen([sys.executable, __file__, "--answer", endpoint])
        try:
            time.sleep(2.0)
            events: queue.SimpleQueue[str] = queue.SimpleQueue()
            channels: queue.SimpleQueue[Any] = queue.SimpleQueue()

            def drain() -> None:
                while (replies := channels.get()) is not None:
                    for reply in replies:
                        reply.ok.payload.to_bytes()
                        events.put("reply")
                    events.put("done")

            threading.Thread(target=drain, daemon=True).start()
            callback = zenoh.handlers.Callback  # one per query, as a service would make it
            payload = b"x" * 300
            for handler in ("callback", "fifo", "callback", "fifo"):
                trips, calls = [], []
                for _ in range(args.queries):
                    t = time.monotonic()
                    if handler == "callback":
                        session.get(
                            "bench/q",
                            callback(lambda r: events.put("reply"), lambda: events.put("done")),
                            payload=payload,
                            timeout=5.0,
                        )
                    else:
                        channels.put(session.get("bench/q", payload=payload, timeout=5.0))
                    calls.append(time.monotonic() - t)
                    for _ in range(2):
                        if events.get(timeout=5.0) == "reply":
                            trips.append(time.monotonic() - t)
                trips, calls = sorted(trips[50:]), calls[50:]
                print(
                    f"{handler:8s}: round trip median {1e3 * statistics.median(trips):.3f} ms, "
                    f"p90 {1e3 * trips[int(0.9 * len(trips))]:.3f} ms; get call median "
                    f"{1e3 * statistics.median(calls):.3f} ms"
                )
            channels.put(None)
        finally:
            peer.kill()
            peer.wait()


if __name__ == "__main__":
    main()
