"""``<out>/results.md`` for a hand or a set of objects other than the paper's: the ground truth
and BO vs random only (the experiments ``--hand`` and ``--objects`` apply to).

Every number is read from ``truth/truth.json``, ``random/random.json`` and ``timing.json``
under ``<out>``; the prose says what was run. What the maps *show* (where the good grasps are
and why) is not generated: it is written by whoever looked at them, next to the figures
(e.g. ``docs/parallel-gripper.md``).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from graspbo_common.grasping import LEGACY_PHYSICS
from graspbo_common.hands import get_hand

from graspbo.experiments.markdown import (
    doc_links,
    millimetres,
    table,
    tally,
    trial_count,
    verdict_text,
)
from graspbo.experiments.report_json import load
from graspbo.experiments.settings import Plan

__all__ = ["render_hand_report", "write_hand_report"]


def _section_truth(truth: dict[str, Any] | None, link: Callable[[str], str]) -> list[str]:
    lines = ["## Ground truth: dense noise-free scans", ""]
    if truth is None:
        return [*lines, "Not run yet (`graspbo experiment truth --hand H --objects ...`).", ""]
    headers = [
        "object",
        "Q*",
        "at (distance, offset)",
        "max with the palm clear",
        "at",
        "force closure",
        "no contact",
        "within 5 % of Q*",
        "Q*'s neighbours (median / Q*)",
        "failed",
        "approach: Q*, force closure",
        "map",
    ]
    rows = [
        [
            o,
            f"{t['max']:.4f}",
            millimetres(t["argmax"]),
            f"{t['max_palm_clear'] + 0.0:.4f}",
            millimetres(t["argmax_palm_clear"]),
            f"{100 * t['force_closure_fraction']:.1f} %",
            f"{100 * t['no_contact_fraction']:.1f} %",
            f"{100 * t['within_5_fraction']:.2f} %",
            _ratio(t.get("max_neighbour_median_ratio")),
            f"{100 * t.get('failed_fraction', 0.0):.1f} %",
            _approach_cell(t["approach"]),
            f"[png]({link(t['png'])})",
        ]
        for o, t in truth["objects"].items()
    ]
    lines += [
        f"{truth['grid']}×{truth['grid']} grids of `distance_m` × `offset_m`, made by "
        f"`{truth['command']}`. Q* is the map's maximum; the palm-clear maximum leaves out "
        "the column distance = 0, where the palm starts on the object (0.3 mm wide: no grasp "
        "executed with 2 mm of pose noise lands on it reliably). Q*'s neighbours: the median "
        "of the eight grid cells around it over Q* (1: a plateau; far below: a single-cell "
        "spike). Failed: closings that did not come to rest (dynamic; left out of the rest).",
        "",
        table(headers, rows),
        "",
    ]
    for o, t in truth["objects"].items():
        lines += [f"![{o}]({link(t['png'])})", ""]
    return lines


def _ratio(value: float | None) -> str:
    return "-" if value is None else f"{value:.2f}"


def _approach_cell(approach: dict[str, Any] | None) -> str:
    if approach is None:
        return "not run (dynamic)"
    return f"{approach['max']:.4f}, {100 * approach['force_closure_fraction']:.1f} %"


def _random_rows(random: dict[str, Any], n: int) -> list[list[str]]:
    rows = []
    for o, r in random["objects"].items():
        b, x, v = r["bo"], r["random"], r["bo_vs_random"]
        rows.append(
            [
                o,
                f"{b['area_mean']:.3f} ± {b['area_sd']:.3f}",
                f"{x['area_mean']:.3f} ± {x['area_sd']:.3f}",
                verdict_text(v),
                f"{b['final_mean']:.3f} ± {b['final_sd']:.3f}",
                f"{x['final_mean']:.3f} ± {x['final_sd']:.3f}",
                verdict_text(v["final"]),
                trial_count(b["t5"], n),
                trial_count(x["t5"], n),
                trial_count(b["clear_t5"], n),
                trial_count(x["clear_t5"], n),
            ]
        )
    return rows


def _section_random(random: dict[str, Any] | None, link: Callable[[str], str]) -> list[str]:
    lines = ["## BO versus random search", ""]
    if random is None:
        return [*lines, "Not run yet (`graspbo experiment random --hand H --objects ...`).", ""]
    n = random["trials"]
    noise = random["noise"]
    headers = [
        "object",
        "BO: area",
        "random: area",
        "BO vs random (area)",
        f"BO at trial {n}",
        f"random at trial {n}",
        f"BO vs random (trial {n})",
        "BO: trials to 5 % of Q*",
        "random: trials to 5 % of Q*",
        "BO: to 5 % (palm clear)",
        "random: to 5 % (palm clear)",
    ]
    verdicts = [r["bo_vs_random"] for r in random["objects"].values()]
    lines += [
        f"{n} trials, {random['seeds']} seeds each, in-process, observations noisy as in the "
        f"paper's experiments (pose N(0, {noise['position_m'] * 1000:g} mm) per axis and "
        f"N(0, {noise['rotation_rad']:g} rad) per rotation axis, quality + N(0, "
        f"{noise['output']:g})); BO with its default settings and the EI stop rule off, "
        "random search uniform in the box. Curves: the incumbent's noise-free quality, mean ± "
        f"sd over seeds. Made by `{random['command']}`.",
        "",
        f"![BO vs random]({link(random['figures']['all'])})",
        "",
        table(headers, _random_rows(random, n)),
        "",
        "Area = mean incumbent quality over the trials (how early a method gets somewhere), "
        f"mean ± sd over seeds; trial {n}: where it ends; verdicts by a two-sided Mann-Whitney "
        f"U test at p < 0.05. Against random search BO is, by area, {tally(verdicts)} "
        f"objects; by the final incumbent, {tally([v['final'] for v in verdicts])}. Trials "
        "to 5 %: median [quartiles] of the trials the incumbent needs to come within 5 % of "
        "Q* or of the best grasp with the palm clear (>N: not within the run; (k/N): runs "
        "that got there; for a palm-clear maximum <= 0 the 5 % are of the map's range).",
        "",
    ]
    for key, path in random["figures"].items():
        if key != "all":
            lines += [f"![{key}]({link(path)})", ""]
    return lines


def _section_times(timing: dict[str, Any] | None) -> list[str]:
    if not timing:
        return []
    rows = [
        [
            name,
            f"{t['seconds'] / 60:.1f} min",
            f"{t.get('cpu_seconds', 0) / 60:.1f} min",
            f"{t.get('load_average_1min', float('nan')):.1f}",
            str(t.get("cpus")),
            "quick" if t["quick"] else "full",
            t.get("commit") or "?",
        ]
        for name, t in timing.items()
    ]
    headers = ["experiment", "wall", "CPU", "load average", "cores", "mode", "commit"]
    return [
        "Wall time where they ran (`timing.json`; the load average says how busy the machine was):",
        "",
        table(headers, rows),
        "",
    ]


def render_hand_report(out: Path, doc: Path, plan: Plan) -> str:
    link = doc_links(out, doc)
    truth = load(out, "truth/truth.json")
    random = load(out, "random/random.json")
    hand = get_hand((truth or random or {}).get("hand", plan.hand))
    objects = list((truth or random or {"objects": {o: None for o in plan.objects}})["objects"])
    made = truth or random
    # A record without the grasper predates the dynamic closing: it was the kinematic one.
    physics = made.get("physics", LEGACY_PHYSICS) if made else plan.physics
    grasper = (
        ", kinematic closing (the paper's, the control)"
        if physics == "kinematic"
        else f", {physics} closing (docs/physics.md)"
    )
    lines = [
        f"# Results: the {hand.name} hand on {', '.join(objects)}{grasper}",
        "",
        f"Generated by `graspbo experiment` from the files in `{link('.')}/`; do not edit by hand.",
        "",
        f"The hand: {hand.description}. Its grasp space: `distance_m` in [0, "
        f"{(hand.reach_m + 0.005) * 1000:g}] mm (the reach, {hand.reach_m * 1000:g} mm, plus "
        "5 mm), "
        f"`offset_m` over the object's height ± {(hand.half_width_m + 0.01) * 1000:g} mm (the "
        "hand's half-width across the closing plane plus 1 cm). Quality as for every hand: +ε "
        "(Ferrari-Canny) under force closure, minus the distance from force closure otherwise, "
        "below every touching grasp when nothing touches.",
        "",
        *_section_times(load(out, "timing.json")),
        *_section_truth(truth, link),
        *_section_random(random, link),
    ]
    return "\n".join(lines).rstrip() + "\n"


def write_hand_report(out: Path, doc: Path, plan: Plan) -> None:
    doc.parent.mkdir(parents=True, exist_ok=True)
    doc.write_text(render_hand_report(out, doc, plan))
