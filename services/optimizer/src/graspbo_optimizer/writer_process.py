"""Starting the Rerun writer process (:mod:`graspbo_optimizer.rerun_writer`)."""

from __future__ import annotations

import os
import subprocess
import sys

__all__ = ["start_writer"]

# Ctrl-C reaches the whole process group: the writer ignores it from its first instruction
# (before its import of Rerun, which takes a while) and ends when the optimiser closes the
# pipe, after the optimiser's last entries.
_BOOTSTRAP = (
    "import signal; signal.signal(signal.SIGINT, signal.SIG_IGN); import runpy; "
    "runpy.run_module('graspbo_optimizer.rerun_writer', run_name='__main__', alter_sys=True)"
)


def start_writer() -> subprocess.Popen[bytes]:
    """A writer process that reads pickled entries on its stdin until it closes."""
    # Rerun's Rust side logs every failed write (a full disk: five coloured lines) on stderr;
    # the optimiser names a failed recording in its own message. RUST_LOG, if set, still wins.
    env = {**os.environ, "RUST_LOG": os.environ.get("RUST_LOG", "off")}
    return subprocess.Popen(
        [sys.executable, "-c", _BOOTSTRAP],
        stdin=subprocess.PIPE,
        stdout=subprocess.DEVNULL,
        env=env,
    )
