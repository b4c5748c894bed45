"""Synthetic objectives for the service benchmark: a fixed amount of CPU work per trial."""

from __future__ import annotations

import os
import time


def burn(params: dict[str, float]) -> float:
    """Spin the CPU for GRASPBO_BURN_S seconds of process time (default 0.05)."""
    budget = float(os.environ.get("GRASPBO_BURN_S", "0.05"))
    end = time.process_time() + budget
    x = 0.0
    while time.process_time() < end:
        for _ in range(1000):
            x += 1e-9
    return -((params["a"] - 0.3) ** 2 + (params["b"] - 0.7) ** 2) + x * 0.0


SPACE = {
    "parameters": [{"name": "a", "low": 0.0, "high": 1.0}, {"name": "b", "low": 0.0, "high": 1.0}]
}
