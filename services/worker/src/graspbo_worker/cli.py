"""``graspbo objects | evaluate | scan``: the grasp worker's commands (filled in by issue 3)."""

from __future__ import annotations

import argparse
from typing import Any


def register(sub: Any) -> None:
    _ = (sub, argparse)
