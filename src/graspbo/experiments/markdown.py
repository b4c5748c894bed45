"""Markdown pieces the report's sections share: the template's fragments, tables, figures and
test verdicts."""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping, Sequence
from functools import cache
from importlib.resources import files
from string import Template

from graspbo.experiments.report_json import Verdict

__all__ = ["fill", "fragments", "image", "table", "tally", "verdict_text"]

TEMPLATE = "report_template.md"
_FRAGMENT = re.compile(r"^<!-- fragment: (\w+) -->\n", re.MULTILINE)
_LONE_PLACEHOLDER = re.compile(r"\$(?:(\w+)|\{(\w+)\})")


@cache
def fragments() -> dict[str, str]:
    """The template's fragments by name (the text before the first one is its comment)."""
    text = files("graspbo.experiments").joinpath(TEMPLATE).read_text(encoding="utf-8")
    _, *parts = _FRAGMENT.split(text)
    return {name: body.rstrip("\n") for name, body in zip(parts[::2], parts[1::2], strict=True)}


def fill(name: str, values: Mapping[str, str]) -> str:
    """Fragment ``name`` with its placeholders replaced by ``values``.

    A missing value raises KeyError (``Template.substitute``), a value the fragment has no
    place for ValueError. A line that holds only a placeholder whose value is empty is left
    out, and so is a paragraph left empty by that: an optional block leaves no blank line.
    """
    text = fragments()[name]
    unused = set(values) - set(Template(text).get_identifiers())
    if unused:
        raise ValueError(f"fragment {name!r} has no placeholder for {sorted(unused)}")
    paragraphs = []
    for paragraph in text.split("\n\n"):
        lines = [line for line in paragraph.split("\n") if not _empty_slot(line, values)]
        if lines:
            paragraphs.append("\n".join(lines))
    return Template("\n\n".join(paragraphs)).substitute(values)


def _empty_slot(line: str, values: Mapping[str, str]) -> bool:
    match = _LONE_PLACEHOLDER.fullmatch(line)
    return match is not None and values[match[1] or match[2]] == ""


def table(headers: Sequence[str], rows: Iterable[Sequence[str]]) -> str:
    """A Markdown table: the header, its rule, then one line per row (cells as given)."""
    lines = [_row(headers), "|" + " --- |" * len(headers)]
    for cells in rows:
        if len(cells) != len(headers):
            raise ValueError(f"{len(cells)} cells under {len(headers)} headers: {cells}")
        lines.append(_row(cells))
    return "\n".join(lines)


def _row(cells: Sequence[str]) -> str:
    return "| " + " | ".join(cells) + " |"


def image(alt: str, target: str) -> str:
    return f"![{alt}]({target})"


def verdict_text(v: Verdict) -> str:
    return f"{v['result']} (p = {v['p']:.2g})"


def tally(verdicts: list[Verdict]) -> str:
    counts = {k: sum(v["result"] == k for v in verdicts) for k in ("better", "worse")}
    rest = len(verdicts) - counts["better"] - counts["worse"]
    return (
        f"better on {counts['better']}, worse on {counts['worse']}, no clear difference on {rest}"
    )
