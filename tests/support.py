"""Shared helpers: run the real ``graspbo`` command as a subprocess."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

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
