"""Open a recording in Rerun's web viewer in headless Chromium; when it has arrived, save a PNG.

A docs-only tool (it makes the pictures in ``docs/figures``); neither Chromium nor Playwright is
a dependency of graspbo. On a machine without a GPU::

    apt-get install -y chromium          # the Debian package, used as the browser
    # Playwright's Python package joins the project's environment for this command only
    # (`--with`: never `playwright install`, which would fetch browsers):
    uv run --with playwright python docs/render_viewer.py runs/<run-id>/recording.rrd /tmp/v.png
    uv run --with playwright python docs/render_viewer.py REC.rrd /tmp/early.png --at 10
    uv run --with playwright python docs/render_viewer.py REC.rrd /tmp/v.png --json  # benchmarks

What it does:

1. ``rerun --serve-web`` (the binary rerun-sdk ships) serves the web viewer on loopback.
2. Chromium opens it with its software renderer (SwiftShader, WebGL), with
   ``?url=http://127.0.0.1:PORT/__render_viewer/recording.rrd``: the viewer fetches the
   recording like any ``.rrd`` on a web server, and this script answers that request with the
   file's bytes (Playwright's request interception; nothing else leaves loopback, so the
   viewer's calls to the internet fail at once instead of waiting on DNS).
3. It waits until the recording has **fully arrived**, then prints the time from opening the
   page to that moment.
4. It moves the time cursor (default: the end of the timeline the viewer opened on, ``trial``
   for graspbo; ``--at N`` for an earlier state) and pauses playback, waits until two
   screenshots in a row are identical, and writes the last one.

The arrival signal. Every ~0.5 s it reads the viewer's own state through the Viewer Control
API that the wasm app exposes on the page (``window._handle.viewer_state()``, the encoded
``rerun.viewer_control.v1alpha1.GetStateResponse``; decoded here by a few lines of protobuf,
so no protobuf package is needed). The load has finished when that state's ``loading`` list is
empty *and* it holds a recording with at least one timeline that has data. ``loading`` is what
Rerun documents for exactly this question (viewer_control.proto: "What the viewer is still
loading, empty once everything has arrived ... Poll until this list is empty before concluding
that a load finished, and prefer that over a screenshot"); the second half guards the moment
before the source is registered, which the proto also calls out ("a recording with no
timelines yet means still arriving"; so a recording of static data only never counts as
arrived). It is trustworthy because it is the viewer's
bookkeeping of its own data source, not a guess from the outside: no fixed sleep, no
"screenshots stopped changing" (a viewer busy ingesting paints no frames, so pictures stall
exactly when data is still coming in).

That is why the recording goes over HTTP and not through the gRPC message proxy that
``rerun FILE --web-viewer`` and docs/recording.md's SSH-tunnel recipe use: a proxy is an
endless stream (anyone may log more into it), so Rerun does not list it in ``loading`` at all
and the viewer can never say it is done; nor does the network say it, as the proxy's
streaming response never ends. The viewer ingests the same messages either way; a probe on a
busy 2-core machine had the 20-trial 1-D recording complete after about 13 s by either route,
and the 60-trial 2-D one after 18-19 s over HTTP and about 25 s over the proxy (where it
arrives in batches and only the time panel reaching the last trial shows it is all there).

The wait polls with ``page.evaluate``, which cannot run while the wasm thread is inside a long
frame (ingesting a batch of chunks), so the arrival time is accurate to the length of the
last such frame plus ~0.5 s. The screenshot is taken only after the viewer answers again, i.e.
when its thread is free: the old ``Page.screenshot: Timeout 30000ms exceeded`` came from
screenshotting a page whose only thread was busy rasterizing in software.

Exit status: 0 written; 2 bad arguments or no such recording; 3 the viewer (server, browser
or wasm app) did not start or crashed; 4 the recording did not arrive within ``--timeout``;
5 no screenshot within ``--screenshot-timeout``. Errors are one line on stderr.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
import urllib.parse
from pathlib import Path
from typing import Any

CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--enable-unsafe-swiftshader",
    "--use-angle=swiftshader",
]

RECORDING_PATH = "/__render_viewer/recording.rrd"
POLL_S = 0.5
_SERVERS: list[subprocess.Popen[bytes]] = []  # for the watchdog

# window._handle is the viewer's WebHandle, set by the bundled index.html once the app started.
STATE_JS = """() => {
    const h = window._handle;
    if (!h) return null;
    if (h.has_panicked()) return {panic: String(h.panic_message())};
    return {state: Array.from(h.viewer_state())};
}"""
CONTROL_JS = """async (request) => {
    const reply = await window._handle.viewer_control(new Uint8Array(request));
    return Array.from(reply);
}"""
IDLE_JS = "() => new Promise((done) => requestAnimationFrame(() => requestAnimationFrame(done)))"


class RenderError(Exception):
    """A one-line error with its exit status."""

    def __init__(self, status: int, message: str) -> None:
        super().__init__(message)
        self.status = status


# --- the protobuf wire format, just what GetStateResponse and SetTimeCursorRequest need ---


def _varint(buf: bytes, i: int) -> tuple[int, int]:
    value = shift = 0
    while True:
        byte = buf[i]
        i += 1
        value |= (byte & 0x7F) << shift
        shift += 7
        if byte < 0x80:
            return value, i


def _fields(buf: bytes) -> list[tuple[int, Any]]:
    """(field number, int or bytes) for each field of one message."""
    out: list[tuple[int, Any]] = []
    i = 0
    while i < len(buf):
        key, i = _varint(buf, i)
        number, wire = key >> 3, key & 7
        value: Any
        if wire == 0:
            value, i = _varint(buf, i)
        elif wire == 2:
            size, i = _varint(buf, i)
            value, i = buf[i : i + size], i + size
        elif wire == 1:
            value, i = buf[i : i + 8], i + 8
        elif wire == 5:
            value, i = buf[i : i + 4], i + 4
        else:
            raise ValueError(f"protobuf wire type {wire}")
        out.append((number, value))
    return out


def _int64(value: int) -> int:
    return value - (1 << 64) if value >= 1 << 63 else value


def _text(buf: bytes) -> str:
    return bytes(buf).decode("utf-8", "replace")


def _timeline_name(buf: bytes) -> str:  # rerun.common.v1alpha1.Timeline {name = 1}
    return next((_text(v) for n, v in _fields(buf) if n == 1), "")


def _time(buf: bytes) -> int:  # rerun.common.v1alpha1.TimelineTime {time = 1}
    return next((_int64(v) for n, v in _fields(buf) if n == 1), 0)


def decode_state(buf: bytes) -> dict[str, Any]:
    """The parts of a GetStateResponse this script uses.

    GetStateResponse: recordings = 3, loading = 7 (ViewerLoadingSource: name = 1, status = 2).
    ViewerRecording: store_id = 1, timelines = 2, current_time = 3.
    ViewerTimeline: timeline = 1, time_range = 3 (TimeRange: start = 1, end = 2; absent: no data).
    TimeCursor: timeline = 1, time = 3.
    """
    state: dict[str, Any] = {"loading": [], "recordings": []}
    for number, value in _fields(buf):
        if number == 7:
            source = dict(_fields(value))
            state["loading"].append(_text(source.get(2, source.get(1, b""))))
        elif number == 3:
            recording: dict[str, Any] = {"store_id": "", "timelines": {}, "cursor": None}
            for n, v in _fields(value):
                if n == 1:
                    recording["store_id"] = _text(v)
                elif n == 2:
                    name, span = "", None
                    for m, w in _fields(v):
                        if m == 1:
                            name = _timeline_name(w)
                        elif m == 3:
                            ends = {k: _int64(x) for k, x in _fields(w)}
                            span = (ends.get(1, 0), ends.get(2, 0))
                    recording["timelines"][name] = span
                elif n == 3:
                    cursor = dict(_fields(v))
                    recording["cursor"] = (
                        _timeline_name(cursor.get(1, b"")),
                        _time(cursor[3]) if 3 in cursor else None,
                    )
            state["recordings"].append(recording)
    return state


def _encode_varint(value: int) -> bytes:
    value &= (1 << 64) - 1
    out = bytearray()
    while True:
        byte = value & 0x7F
        value >>= 7
        if value:
            out.append(byte | 0x80)
        else:
            out.append(byte)
            return bytes(out)


def _message(number: int, payload: bytes) -> bytes:
    return _encode_varint(number << 3 | 2) + _encode_varint(len(payload)) + payload


def set_time_request(timeline: str, time_value: int) -> bytes:
    """ViewerControlRequest {set_time_cursor = 6 {timeline = 2, time = 3, play_state = 5}}."""
    paused = 1  # PlayState.PLAY_STATE_PAUSED
    body = (
        _message(2, _message(1, timeline.encode()))
        + _message(3, _encode_varint(1 << 3) + _encode_varint(time_value))
        + _encode_varint(5 << 3)
        + _encode_varint(paused)
    )
    return _message(6, body)


# --- processes ---


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _rerun_binary() -> Path:
    """The viewer binary that rerun-sdk ships (the `rerun` script only forwards to it)."""
    import rerun_cli

    binary = Path(rerun_cli.__file__).with_name("rerun")
    return binary if binary.is_file() else Path(sys.executable).with_name("rerun")


def _start_server(web_port: int, grpc_port: int) -> subprocess.Popen[bytes]:
    rerun = _rerun_binary()
    if not rerun.is_file():
        raise RenderError(3, f"no Rerun viewer binary at {rerun} (is rerun-sdk installed?)")
    server = subprocess.Popen(
        [
            str(rerun),
            "--serve-web",
            "--bind",
            "127.0.0.1",
            "--port",
            str(grpc_port),
            "--web-viewer-port",
            str(web_port),
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        stdin=subprocess.DEVNULL,
        start_new_session=True,
    )
    _SERVERS.append(server)
    deadline = time.monotonic() + 30.0
    while time.monotonic() < deadline:
        if server.poll() is not None:
            status = server.returncode
            raise RenderError(3, f"the Rerun web viewer server exited with status {status}")
        with socket.socket() as s, contextlib.suppress(OSError):
            s.connect(("127.0.0.1", web_port))
            return server
        time.sleep(0.2)
    _stop(server)
    raise RenderError(3, f"the Rerun web viewer server did not open port {web_port} in 30 s")


def _stop(server: subprocess.Popen[bytes]) -> None:
    """End the server's own process group (the binary may leave helpers)."""
    if server.poll() is not None:
        return
    with contextlib.suppress(ProcessLookupError):
        os.killpg(server.pid, signal.SIGTERM)
    try:
        server.wait(timeout=5)
    except subprocess.TimeoutExpired:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(server.pid, signal.SIGKILL)
        server.wait()


# --- the page ---


def _viewer_state(page: Any) -> dict[str, Any] | None:
    reply = page.evaluate(STATE_JS)
    if reply is None:
        return None
    if "panic" in reply:
        raise RenderError(3, f"the Rerun viewer crashed: {reply['panic'].splitlines()[0]}")
    return decode_state(bytes(reply["state"]))


def _arrived(state: dict[str, Any] | None) -> dict[str, Any] | None:
    """The loaded recording, once nothing is loading any more and it has timeline data."""
    if state is None or state["loading"]:
        return None
    for recording in state["recordings"]:
        if recording["store_id"].startswith("Recording:") and any(
            span is not None for span in recording["timelines"].values()
        ):
            return recording
    return None


def _describe(state: dict[str, Any] | None) -> str:
    if state is None:
        return "the viewer app had not started"
    if state["loading"]:
        return f"still loading ({state['loading'][0]})"
    return "nothing loaded"


def wait_for_arrival(page: Any, timeout_s: float, t0: float) -> tuple[dict[str, Any], float]:
    state = None
    while True:
        state = _viewer_state(page)
        recording = _arrived(state)
        if recording is not None:
            return recording, time.monotonic() - t0
        if time.monotonic() - t0 > timeout_s:
            raise RenderError(
                4, f"the recording had not arrived after {timeout_s:g} s: {_describe(state)}"
            )
        page.wait_for_timeout(POLL_S * 1000)


def _pick_time(recording: dict[str, Any], timeline: str | None, at: int | None) -> tuple[str, int]:
    spans = {name: span for name, span in recording["timelines"].items() if span is not None}
    if timeline is None:
        cursor = recording["cursor"]
        timeline = cursor[0] if cursor and cursor[0] in spans else next(iter(spans))
    if timeline not in spans:
        known = ", ".join(sorted(spans))
        raise RenderError(2, f"the recording has no timeline {timeline!r} (it has {known})")
    return timeline, spans[timeline][1] if at is None else at


def show_time(page: Any, timeline: str, time_value: int, deadline: float) -> None:
    """Pause the viewer at TIME on TIMELINE, and wait until its state says so."""
    page.evaluate(CONTROL_JS, list(set_time_request(timeline, time_value)))
    while time.monotonic() < deadline:
        state = _viewer_state(page)
        if state and any(r["cursor"] == (timeline, time_value) for r in state["recordings"]):
            return
        page.wait_for_timeout(POLL_S * 1000)
    raise RenderError(5, f"the viewer did not move to {timeline}={time_value}")


def settled_screenshot(page: Any, deadline: float) -> tuple[bytes, int]:
    """Screenshots until two in a row are identical: (the picture, how many it took)."""
    previous = None
    for attempt in range(1, 11):
        page.evaluate(IDLE_JS)  # two animation frames: the new time cursor is painted
        remaining_ms = max(1.0, deadline - time.monotonic()) * 1000
        picture = page.screenshot(timeout=remaining_ms, animations="disabled", caret="hide")
        if picture == previous:
            return picture, attempt
        previous = picture
        page.wait_for_timeout(1000)
    assert previous is not None
    return previous, 0


def render(args: argparse.Namespace) -> dict[str, Any]:
    try:
        from playwright.sync_api import Error as PlaywrightError
        from playwright.sync_api import sync_playwright
    except ImportError:
        raise RenderError(
            3, "Playwright is not installed: uv run --with playwright python docs/render_viewer.py"
        ) from None
    if not Path(args.chromium).is_file():
        raise RenderError(3, f"no Chromium at {args.chromium}: apt-get install chromium")

    data = args.recording.read_bytes()
    web_port, grpc_port = _free_port(), _free_port()
    origin = f"http://127.0.0.1:{web_port}"
    query = urllib.parse.urlencode({"url": origin + RECORDING_PATH, "renderer": "webgl"})
    server = _start_server(web_port, grpc_port)
    try:
        with sync_playwright() as p:
            try:
                browser = p.chromium.launch(executable_path=args.chromium, args=CHROMIUM_ARGS)
            except PlaywrightError as e:
                raise RenderError(3, f"Chromium did not start: {str(e).splitlines()[0]}") from None
            try:
                page = browser.new_page(
                    viewport={"width": args.width, "height": args.height}, device_scale_factor=1
                )
                page.route(
                    origin + RECORDING_PATH,
                    lambda route: route.fulfill(
                        status=200, body=data, content_type="application/octet-stream"
                    ),
                )
                page.route(lambda url: not url.startswith(origin), lambda route: route.abort())
                t0 = time.monotonic()
                page.goto(f"{origin}/?{query}", timeout=60_000)
                recording, arrived_s = wait_for_arrival(page, args.timeout, t0)
                if not args.json:
                    print(f"arrived in {arrived_s:.1f} s ({len(data)} bytes)", flush=True)
                deadline = time.monotonic() + args.screenshot_timeout
                timeline, time_value = _pick_time(recording, args.timeline, args.at)
                show_time(page, timeline, time_value, deadline)
                try:
                    picture, tries = settled_screenshot(page, deadline)
                except PlaywrightError as e:
                    raise RenderError(5, f"no screenshot: {str(e).splitlines()[0]}") from None
            finally:
                browser.close()
    finally:
        _stop(server)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_bytes(picture)
    return {
        "arrived_s": round(arrived_s, 2),
        "bytes": len(data),
        "screenshot": str(args.out),
        "shown": {"timeline": timeline, "time": time_value},
        "timelines": {k: list(v) for k, v in recording["timelines"].items() if v is not None},
        "settled_after": tries,
    }


def _watchdog(seconds: float) -> None:
    """A hard stop, for a page whose thread never comes back (evaluate has no timeout)."""

    def fire() -> None:
        print(f"render_viewer: error: gave up after {seconds:g} s", file=sys.stderr, flush=True)
        for server in _SERVERS:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(server.pid, signal.SIGKILL)
        os._exit(4)  # the Playwright driver sees its pipe close and ends the browser

    timer = threading.Timer(seconds, fire)
    timer.daemon = True
    timer.start()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("recording", type=Path, help="a .rrd file")
    parser.add_argument("out", type=Path, help="the PNG to write")
    parser.add_argument("--timeout", type=float, default=600.0, help="seconds to arrive (600)")
    parser.add_argument("--screenshot-timeout", type=float, default=300.0)
    parser.add_argument("--width", type=int, default=1600)
    parser.add_argument("--height", type=int, default=1000)
    parser.add_argument("--timeline", help="timeline to show (default: the one it opens on)")
    parser.add_argument("--at", type=int, help="time on it, e.g. a trial (default: its end)")
    parser.add_argument("--json", action="store_true", help="print one JSON line instead")
    parser.add_argument("--chromium", default=shutil.which("chromium") or "/usr/bin/chromium")
    args = parser.parse_args(argv)
    try:
        if not args.recording.is_file():
            raise RenderError(2, f"no such recording: {args.recording}")
        _watchdog(args.timeout + args.screenshot_timeout + 120.0)
        result = render(args)
    except RenderError as e:
        print(f"render_viewer: error: {e}", file=sys.stderr)
        return e.status
    except KeyboardInterrupt:
        print("render_viewer: error: interrupted", file=sys.stderr)
        return 130
    except Exception as e:  # one line, never a traceback
        first = str(e).splitlines()[0] if str(e) else ""
        print(f"render_viewer: error: {type(e).__name__}: {first}", file=sys.stderr)
        return 1
    if args.json:
        print(json.dumps(result))
    else:
        shown = result["shown"]
        print(f"wrote {args.out} ({shown['timeline']}={shown['time']})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
