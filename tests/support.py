"""Shared helpers: run the real ``graspbo`` command as a subprocess."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

GRASPBO = str(Path(sys.executable).with_name("graspbo"))


def run_graspbo(
    *args: str, cwd: Path | None = None, timeout: float = 300, check: bool = False
) -> subprocess.CompletedProcess[str]:
    result = subprocess.run(
        [GRASPBO, *args], cwd=cwd, capture_output=True, text=True, timeout=timeout, check=False
    )
    if check and result.returncode != 0:
        pytest.fail(f"graspbo {' '.join(args)} exited {result.returncode}: {result.stderr}")
    return result


def same_failures(curves: Any, key: str) -> None:
    """A run's trials are NaN exactly where they failed (a dynamic closing that did not come
    to rest), in the observed and the noise-free values alike, and most of them did not."""
    observed, noise_free = curves[f"{key}/observed"], curves[f"{key}/noise_free"]
    assert np.array_equal(np.isnan(observed), np.isnan(noise_free)), key
    assert np.isfinite(observed).mean() > 0.5, key
