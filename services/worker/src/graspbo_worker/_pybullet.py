"""Import PyBullet without its build banner on standard output.

PyBullet's C extension prints "pybullet build time: ..." when it loads; on stdout that would
corrupt the JSON that ``graspbo evaluate --json`` prints, and on stderr it is noise in every
worker's log. The banner goes to /dev/null instead (C's stdio buffers are flushed before the
streams are restored).
"""

from __future__ import annotations

import ctypes
import importlib
import os
import sys
from types import ModuleType

__all__ = [
    "DISTANCE",
    "LINK_FRAME_ORIENTATION",
    "LINK_FRAME_POSITION",
    "LINK_INDEX_A",
    "LINK_INDEX_B",
    "NORMAL_ON_B",
    "POSITION_ON_B",
    "pybullet",
]

# Fields of a row of getClosestPoints / getContactPoints (PyBullet quickstart guide).
LINK_INDEX_A = 3
LINK_INDEX_B = 4
POSITION_ON_B = 6
NORMAL_ON_B = 7  # from B towards A
DISTANCE = 8  # negative: penetration
# Fields of a row of getLinkState(s): the link frame (URDF origin), not the inertial frame.
LINK_FRAME_POSITION = 4
LINK_FRAME_ORIENTATION = 5


def pybullet() -> ModuleType:
    loaded = sys.modules.get("pybullet")
    if loaded is not None:
        return loaded
    # Both streams: PyBullet 3.2.7 prints its banner on stderr, earlier builds on stdout.
    sys.stdout.flush()
    sys.stderr.flush()
    try:
        saved = [os.dup(1), os.dup(2)]
    except OSError:  # no usable stdout or stderr: nothing to protect
        return importlib.import_module("pybullet")
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        os.dup2(devnull, 2)
        module = importlib.import_module("pybullet")
        ctypes.CDLL(None).fflush(None)
    finally:
        for fd, copy in zip((1, 2), saved, strict=True):
            os.dup2(copy, fd)
            os.close(copy)
        os.close(devnull)
    return module
