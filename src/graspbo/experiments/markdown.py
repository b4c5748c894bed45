"""Markdown pieces the report's sections share: the template's fragments, tables, figures and
test verdicts."""

from __future__ import annotations

import os
import re
from collections.abc import Callable, Iterable, Mapping, Sequence
from functools import cache
from importlib.resources import files
from pathlib import Path
from string import Template

from graspbo.experiments.report_json import Count, Grasp, Verdict

__all__ = [
    "Link",
    "doc_links",
    "fill",
    "fragments",
    "image",
    "millimetres",
    "table",
    "tally",
    "trial_count",
    "verdict_text",
]

TEMPLATE = "report_template.md"
Link = Callable[[str], str]  # a path under the results folder -> its link from the document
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


def doc_links(out: Path, doc: Path) -> Link:
    """Links from the document ``doc`` to files under the results folder ``out``."""
    doc_dir, root = doc.parent.resolve(), out.resolve()

    def link(relative: str) -> str:
        return Path(os.path.relpath(root / relative, doc_dir)).as_posix()

    return link


def millimetres(grasp: Grasp) -> str:
    return f"({grasp['distance_m'] * 1000:.1f}, {grasp['offset_m'] * 1000:.1f}) mm"


def trial_count(summary: Count, budget: int | str | None) -> str:
    """``median [q25-q75]``; a quantile decided by runs that never got there is ``>budget``,
    or ``never`` when the runs end at the stop rule (``budget`` None)."""

    def one(v: float | None) -> str:
        if v is None:
            return "never" if budget is None else f">{budget}"
        return f"{v:g}"

    median, q25, q75 = summary["median"], summary["q25"], summary["q75"]
    text = f"{one(median)} [{one(q25)}–{one(q75)}]"
    if summary["reached"] < summary["runs"]:
        text += f" ({summary['reached']}/{summary['runs']})"
    return text
