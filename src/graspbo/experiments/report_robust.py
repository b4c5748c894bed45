"""The report's section on grasps under pose noise (``graspbo experiment robust``): the values
of the template's ``robust*`` fragments."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from graspbo.experiments.markdown import fill, image, table, tally, verdict_text
from graspbo.experiments.report_json import Grasp

__all__ = ["robust_summary", "robust_values"]

NAMES = {
    "random": "random",
    "bo": "BO",
    "bo_posterior_mean": "BO, posterior-mean pick",
    "ubo": "UBO",
}
# The methods UBO is tested against, in the tables' column order.
BASELINES = ("bo", "random", "bo_posterior_mean")


def _wins(objects: dict[str, Any], a: str, b: str, statistic: str) -> tuple[int, int, int]:
    """(objects where a's median is above b's, of them significant, objects)."""
    key = "median_robust_mean" if statistic == "mean" else "median_robust_p10"
    above = [o for o, r in objects.items() if r[a][key] > r[b][key]]
    significant = [
        o for o in above if objects[o][f"{a}_vs_{b}"][statistic]["final"]["result"] == "better"
    ]
    return len(above), len(significant), len(objects)


def _wins_against(objects: dict[str, Any], b: str) -> str:
    mean, p10 = _wins(objects, "ubo", b, "mean"), _wins(objects, "ubo", b, "p10")
    return fill(
        "robust_wins",
        {
            "method": NAMES[b],
            "above": str(mean[0]),
            "objects": str(mean[2]),
            "significant": str(mean[1]),
            "above_p10": str(p10[0]),
            "significant_p10": str(p10[1]),
        },
    )


def robust_summary(robust: dict[str, Any]) -> list[str]:
    """The summary's bullets: the issue's measures, one bullet per space."""
    lines = []
    for entry in robust["settings"].values():
        objects = entry["objects"]
        # The same BO runs reporting their best posterior mean: what UBO adds beyond that.
        picks = [r["ubo_vs_bo_posterior_mean"]["mean"]["final"] for r in objects.values()]
        values = {
            "trials": str(robust["trials"]),
            "title": entry["title"],
            "seeds": str(robust["seeds"]),
            "executions": str(robust["executions"]),
            "wins": "; ".join(_wins_against(objects, b) for b in ("bo", "random")),
            "against_posterior_mean": tally(picks),
        }
        lines.append(fill("robust_summary", values))
    return lines


def robust_values(robust: dict[str, Any], link: Callable[[str], str]) -> dict[str, str]:
    """The values of the fragment ``robust``: the section's numbers, tables and parts."""
    noise, inputs, m = robust["noise"], robust["ubo_input_noise"], robust["map"]
    settings = [_setting(robust, name, entry, link) for name, entry in robust["settings"].items()]
    return {
        "trials": str(robust["trials"]),
        "seeds": str(robust["seeds"]),
        "position_mm": f"{noise['position_m'] * 1000:g}",
        "rotation_rad": f"{noise['rotation_rad']:g}",
        "output": f"{noise['output']:g}",
        "executions": str(robust["executions"]),
        "robust_seed": str(robust["robust_seed"]),
        "input_noise_2d": ", ".join(f"{v:g}" for v in inputs["2d"]),
        "input_noise_3d": ", ".join(f"{v:g}" for v in inputs["3d"]),
        "command": robust["command"],
        "settings": "\n\n".join(settings),
        "summary": "\n".join(robust_summary(robust)),
        "grid": str(m["grid"]),
        "map_executions": str(m["executions"]),
        "map_command": next(iter(m["commands"].values())),
        "maps": "\n\n".join(_maps(robust, link)),
    }


def _setting(
    robust: dict[str, Any], name: str, entry: dict[str, Any], link: Callable[[str], str]
) -> str:
    """One setting's tables (robust mean, 10th percentile, length scales) and its curves."""
    curves = robust["figures"].get(f"curves_{name}")
    lengthscales = [
        [
            o,
            _values(r["input_noise_unit"]),
            _values(r["ubo"]["median_lengthscale"]),
            _values(r["bo"]["median_lengthscale"]),
        ]
        for o, r in entry["objects"].items()
    ]
    return fill(
        "robust_setting",
        {
            "title": entry["title"],
            "parameters": ", ".join(entry["parameters"]),
            "trials": str(robust["trials"]),
            "mean_table": _space_table(entry, "mean"),
            "p10_table": _space_table(entry, "p10"),
            "lengthscale_table": table(
                ["object", "input noise", "UBO's length scales", "BO's length scales"],
                lengthscales,
            ),
            "curves": image(f"robust quality, {name}", link(curves)) if curves else "",
        },
    )


def _space_table(entry: dict[str, Any], statistic: str) -> str:
    key = "median_robust_mean" if statistic == "mean" else "median_robust_p10"
    rows = [
        [o]
        + [f"{r[m][key]:.3f}" for m in NAMES]
        + [verdict_text(r[f"ubo_vs_{b}"][statistic]["final"]) for b in BASELINES]
        for o, r in entry["objects"].items()
    ]
    headers = [
        "object",
        *NAMES.values(),
        "UBO vs BO",
        "UBO vs random",
        "UBO vs BO posterior-mean pick",
    ]
    return table(headers, rows)


def _maps(robust: dict[str, Any], link: Callable[[str], str]) -> list[str]:
    """Per setting with a map figure: the figure, its table, where UBO is not above BO."""
    parts = []
    for name, entry in robust["settings"].items():
        figure = robust["figures"].get(f"maps_{name}")
        if figure is None:
            continue
        misses = _no_win(entry)
        values = {
            "title": entry["title"],
            "name": name,
            "figure": link(figure),
            "table": _map_table(entry),
            "misses": fill("robust_misses", {"title": entry["title"], "bullets": misses})
            if misses
            else "",
        }
        parts.append(fill("robust_map", values))
    return parts


def _map_table(entry: dict[str, Any]) -> str:
    headers = [
        "object",
        "noise-free best (distance, offset)",
        "its robust mean",
        "robust best (distance, offset)",
        "reported at distance 0: BO",
        "UBO",
    ]
    rows = []
    for o, r in entry["objects"].items():
        m = r["map"]
        rows.append(
            [
                o,
                f"{m['max_noise_free']:.3f} at {_mm(m['argmax_noise_free'])}",
                f"{m['robust_at_noise_free_max']:.3f}",
                f"{m['max_robust_mean']:.3f} at {_mm(m['argmax_robust_mean'])}",
                _percent(r["bo"]["reported_at_distance_zero"]),
                _percent(r["ubo"]["reported_at_distance_zero"]),
            ]
        )
    return table(headers, rows)


def _values(values: list[float]) -> str:
    return ", ".join(f"{v:.3g}" for v in values)


def _mm(grasp: Grasp) -> str:
    return f"({grasp['distance_m'] * 1000:.0f}, {grasp['offset_m'] * 1000:.0f}) mm"


def _percent(share: float) -> str:
    return f"{100 * share:.0f} %"


def _no_win(entry: dict[str, Any]) -> str:
    """Where UBO's median is not significantly above BO's, what the map and the runs say."""
    bullets = []
    for o, r in entry["objects"].items():
        v = r["ubo_vs_bo"]["mean"]["final"]
        if v["result"] == "better":
            continue
        m = r["map"]
        values = {
            "object": o,
            "ubo": f"{r['ubo']['median_robust_mean']:.3f}",
            "bo": f"{r['bo']['median_robust_mean']:.3f}",
            "p": f"{v['p']:.2g}",
            "map_best": f"{m['max_robust_mean']:.3f}",
            "at_noise_free_best": f"{m['robust_at_noise_free_max']:.3f}",
            "bo_at_zero": f"{100 * r['bo']['reported_at_distance_zero']:.0f}",
            "ubo_at_zero": f"{100 * r['ubo']['reported_at_distance_zero']:.0f}",
        }
        bullets.append(fill("robust_no_win", values))
    return "\n".join(bullets)
