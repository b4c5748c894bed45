"""``graspbo optimize``: the optimiser's in-process command."""

from __future__ import annotations

from typing import Any


def register(sub: Any) -> None:
    _ = sub
