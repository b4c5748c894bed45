"""Starting the Rerun writer process (:mod:`graspbo_optimizer.rerun_writer`)."""

from __future__ import annotations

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
    return subprocess.Popen(
        [sys.executable, "-c", _BOOTSTRAP],
        stdin=subprocess.PIPE,
        stdout=subprocess.DEVNULL,
    )
