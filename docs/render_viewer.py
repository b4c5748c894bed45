"""Render a recording in Rerun's web viewer in headless Chromium and save a screenshot.

A docs-only tool (it made ``docs/figures/rerun_viewer.png``); neither Chromium nor
Playwright is a dependency of graspbo. On a machine without a GPU::

    apt-get install -y chromium          # the Debian package, used as the browser
    uv pip install playwright            # the Python package only: no browser download
    uv run python docs/render_viewer.py runs/<run-id>/recording.rrd docs/figures/rerun_viewer.png

It serves the recording with ``rerun FILE --web-viewer`` on loopback, opens the viewer with
Chromium's software renderer (SwiftShader), waits for the WebAssembly bundle to load and
the recording to stream in, and takes the screenshot.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
import urllib.parse
from pathlib import Path

CHROMIUM_ARGS = [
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


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _wait_for_port(port: int, timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        with socket.socket() as s, contextlib.suppress(OSError):
            s.connect(("127.0.0.1", port))
            return
        time.sleep(0.2)
    raise SystemExit(f"the Rerun web viewer did not open port {port} in {timeout_s:g} s")


def _rerun_binary() -> Path:
    """The viewer binary that rerun-sdk ships (the `rerun` script only forwards to it)."""
    import rerun_cli

    binary = Path(rerun_cli.__file__).with_name("rerun")
    return binary if binary.is_file() else Path(sys.executable).with_name("rerun")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("recording", type=Path)
    parser.add_argument("out", type=Path)
    parser.add_argument("--width", type=int, default=1600)
    parser.add_argument("--height", type=int, default=1000)
    parser.add_argument("--wait", type=float, default=35.0, help="seconds to let it load")
    parser.add_argument(
        "--screenshot-timeout",
        type=float,
        default=180.0,
        help="seconds the screenshot may take (the software renderer is slow under load)",
    )
    parser.add_argument("--chromium", default=shutil.which("chromium") or "/usr/bin/chromium")
    args = parser.parse_args(argv)

    from playwright.sync_api import sync_playwright

    rerun = _rerun_binary()
    grpc_port, web_port = _free_port(), _free_port()
    server = subprocess.Popen(
        [
            str(rerun),
            str(args.recording),
            "--web-viewer",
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
    try:
        _wait_for_port(web_port, 30.0)
        source = urllib.parse.quote(f"rerun+http://127.0.0.1:{grpc_port}/proxy", safe="")
        url = f"http://127.0.0.1:{web_port}/?url={source}&renderer=webgl"
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=args.chromium, args=CHROMIUM_ARGS)
            page = browser.new_page(viewport={"width": args.width, "height": args.height})
            page.goto(url)
            page.wait_for_timeout(args.wait * 1000)
            args.out.parent.mkdir(parents=True, exist_ok=True)
            page.screenshot(path=str(args.out), timeout=args.screenshot_timeout * 1000)
            browser.close()
    finally:
        # The server's own process group: the `rerun` script leaves its binary running.
        with contextlib.suppress(ProcessLookupError):
            os.killpg(server.pid, signal.SIGTERM)
        try:
            server.wait(timeout=5)
        except subprocess.TimeoutExpired:
            os.killpg(server.pid, signal.SIGKILL)
            server.wait()
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
