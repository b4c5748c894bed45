"""Fixtures that start real graspbo processes and make sure every one of them ends."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest
from launching import SLOW_OBJECTIVE, Launch, pid_alive


@pytest.fixture
def slow_objective(tmp_path: Path) -> Path:
    (tmp_path / "slow.py").write_text(SLOW_OBJECTIVE)
    return tmp_path


@pytest.fixture
def launches() -> Iterator[list[Launch]]:
    started: list[Launch] = []
    yield started
    for launch in started:
        launch.end_everything()
    leftovers = [pid for launch in started for pid in launch.pids if pid_alive(pid)]
    assert not leftovers, f"processes left running: {leftovers}"
