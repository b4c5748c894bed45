"""What every test shares: user meshes fetched by workers are cached in a folder of the test
session's own, never in the home folder of whoever runs the tests."""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import pytest


@pytest.fixture(scope="session", autouse=True)
def asset_cache(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    folder = tmp_path_factory.mktemp("asset-cache")
    before = os.environ.get("GRASPBO_ASSET_CACHE")
    os.environ["GRASPBO_ASSET_CACHE"] = str(folder)  # the processes tests start inherit it
    yield folder
    if before is None:
        os.environ.pop("GRASPBO_ASSET_CACHE", None)
    else:
        os.environ["GRASPBO_ASSET_CACHE"] = before
