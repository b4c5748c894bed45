"""docs/api.md: every python block runs as it stands (in order, one namespace, a fresh
folder), and its TOML block is a space file the library reads."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

DOC = Path(__file__).resolve().parents[1] / "docs" / "api.md"


def blocks(language: str) -> list[str]:
    return re.findall(rf"```{language}\n(.*?)```", DOC.read_text(), re.S)


def test_the_api_examples_run(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    namespace: dict[str, object] = {"__name__": "docs_api"}
    code = blocks("python")
    assert len(code) >= 5
    for i, block in enumerate(code):
        exec(compile(block, f"{DOC.name} block {i + 1}", "exec"), namespace)
    assert (tmp_path / "study.jsonl").exists() and (tmp_path / "trials.csv").exists()


def test_the_space_file_of_the_page_is_read(tmp_path: Path) -> None:
    from graspbo import ParameterSpace

    (toml,) = blocks("toml")
    path = tmp_path / "space.toml"
    path.write_text(toml)
    space = ParameterSpace.from_toml(path)
    assert space.names == ("approach_m", "fingers_closed", "speed")
    assert space["fingers_closed"].kind == "int" and space["speed"].log
