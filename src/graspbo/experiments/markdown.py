"""Markdown pieces the report's sections share: table headers and test verdicts."""

from __future__ import annotations

from typing import Any

__all__ = ["header", "tally", "verdict_text"]


def header(*names: str) -> list[str]:
    return ["| " + " | ".join(names) + " |", "|" + " --- |" * len(names)]


def verdict_text(v: dict[str, Any]) -> str:
    return f"{v['result']} (p = {v['p']:.2g})"


def tally(verdicts: list[dict[str, Any]]) -> str:
    counts = {k: sum(v["result"] == k for v in verdicts) for k in ("better", "worse")}
    rest = len(verdicts) - counts["better"] - counts["worse"]
    return (
        f"better on {counts['better']}, worse on {counts['worse']}, no clear difference on {rest}"
    )
