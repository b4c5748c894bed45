"""The report's section on grasps under pose noise (``graspbo experiment robust``)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from graspbo.experiments.markdown import header, tally, verdict_text

__all__ = ["robust_summary", "section_robust"]

NAMES = {
    "random": "random",
    "bo": "BO",
    "bo_posterior_mean": "BO, posterior-mean pick",
    "ubo": "UBO",
}


def _wins(objects: dict[str, Any], a: str, b: str, statistic: str) -> tuple[int, int, int]:
    """(objects where a's median is above b's, of them significant, objects)."""
    key = "median_robust_mean" if statistic == "mean" else "median_robust_p10"
    above = [o for o, r in objects.items() if r[a][key] > r[b][key]]
    significant = [
        o for o in above if objects[o][f"{a}_vs_{b}"][statistic]["final"]["result"] == "better"
    ]
    return len(above), len(significant), len(objects)


def robust_summary(robust: dict[str, Any]) -> list[str]:
    """The summary's bullet: the issue's measures in one line per space."""
    lines = []
    n = robust["trials"]
    for entry in robust["settings"].values():
        objects = entry["objects"]
        parts = []
        for b in ("bo", "random"):
            m = _wins(objects, "ubo", b, "mean")
            p = _wins(objects, "ubo", b, "p10")
            parts.append(
                f"above {NAMES[b]} on {m[0]} of {m[2]} objects ({m[1]} significantly), "
                f"10th percentile above on {p[0]} ({p[1]} significantly)"
            )
        # The same BO runs reporting their best posterior mean: what UBO adds beyond that.
        picks = [r["ubo_vs_bo_posterior_mean"]["mean"]["final"] for r in objects.values()]
        lines.append(
            f"* Robust quality of the reported grasp at trial {n} ({entry['title']}, "
            f"{robust['seeds']} seeds, {robust['executions']} executions each): UBO's median "
            + "; ".join(parts)
            + f". Against BO's own runs reporting their best posterior mean: {tally(picks)}."
        )
    return lines


def _space_table(entry: dict[str, Any], n: int, statistic: str) -> list[str]:
    key = "median_robust_mean" if statistic == "mean" else "median_robust_p10"
    methods = list(NAMES)
    lines = header(
        "object",
        *(NAMES[m] for m in methods),
        "UBO vs BO",
        "UBO vs random",
        "UBO vs BO posterior-mean pick",
    )
    for o, r in entry["objects"].items():
        cells = [f"{r[m][key]:.3f}" for m in methods]
        cells += [
            verdict_text(r[f"ubo_vs_{b}"][statistic]["final"])
            for b in ("bo", "random", "bo_posterior_mean")
        ]
        lines.append(f"| {o} | " + " | ".join(cells) + " |")
    return [*lines, ""]


def _map_table(entry: dict[str, Any]) -> list[str]:
    lines = header(
        "object",
        "noise-free best (distance, offset)",
        "its robust mean",
        "robust best (distance, offset)",
        "reported at distance 0: BO",
        "UBO",
    )
    for o, r in entry["objects"].items():
        m = r["map"]
        lines.append(
            f"| {o} | {m['max_noise_free']:.3f} at {_mm(m['argmax_noise_free'])} | "
            f"{m['robust_at_noise_free_max']:.3f} | {m['max_robust_mean']:.3f} at "
            f"{_mm(m['argmax_robust_mean'])} | "
            f"{100 * r['bo']['reported_at_distance_zero']:.0f} % | "
            f"{100 * r['ubo']['reported_at_distance_zero']:.0f} % |"
        )
    return [*lines, ""]


def _values(values: list[float]) -> str:
    return ", ".join(f"{v:.3g}" for v in values)


def _mm(grasp: dict[str, float]) -> str:
    return f"({grasp['distance_m'] * 1000:.0f}, {grasp['offset_m'] * 1000:.0f}) mm"


def _no_win(entry: dict[str, Any]) -> list[str]:
    """Where UBO's median is not significantly above BO's, what the map and the runs say."""
    lines = []
    for o, r in entry["objects"].items():
        v = r["ubo_vs_bo"]["mean"]["final"]
        if v["result"] == "better":
            continue
        m = r["map"]
        lines.append(
            f"* {o}: UBO {r['ubo']['median_robust_mean']:.3f}, BO "
            f"{r['bo']['median_robust_mean']:.3f} (p = {v['p']:.2g}); the robust map's best is "
            f"{m['max_robust_mean']:.3f} and the robust mean at the noise-free best is "
            f"{m['robust_at_noise_free_max']:.3f}; BO reported a distance-0 grasp in "
            f"{100 * r['bo']['reported_at_distance_zero']:.0f} % of its runs, UBO in "
            f"{100 * r['ubo']['reported_at_distance_zero']:.0f} %."
        )
    return lines


def section_robust(robust: dict[str, Any] | None, link: Callable[[str], str]) -> list[str]:
    lines = ["## 6. Grasps under pose noise: unscented BO (beyond the paper)", ""]
    if robust is None:
        return [*lines, "Not run yet (`graspbo experiment robust`).", ""]
    lines += _intro(robust)
    for name, entry in robust["settings"].items():
        lines += _setting_part(robust, name, entry, link)
    return [*lines, *robust_summary(robust), "", *_maps_part(robust, link)]


def _intro(robust: dict[str, Any]) -> list[str]:
    n, seeds, executions = robust["trials"], robust["seeds"], robust["executions"]
    noise = robust["noise"]
    inputs = robust["ubo_input_noise"]
    return [
        f"{n} trials, {seeds} seeds per method, on the noisy objective of Table I (pose "
        f"{noise['position_m'] * 1000:g} mm / {noise['rotation_rad']:g} rad per axis, "
        f"output {noise['output']:g}). After every trial the grasp the run would report is "
        f"scored by its robust quality: the mean (and 10th percentile) of its quality over "
        f"{executions} executions with the same pose noise and no output noise, the same "
        f"{executions} pose errors for every grasp (seed {robust['robust_seed']}: common "
        "random numbers). Methods: random search and BO report their best observation (BO's "
        "default); *BO, posterior-mean pick* is the same BO runs reporting the observed point "
        "with the best GP mean; UBO (`--strategy ubo`, alpha = 0, kappa = 3 - d) reports the "
        "sample with the best unscented mean, its input noise the pose noise of each "
        f"parameter ({', '.join(f'{v:g}' for v in inputs['2d'])} in 2-D, "
        f"{', '.join(f'{v:g}' for v in inputs['3d'])} in 3-D). The control *trials executed "
        "exactly* learns from the commanded grasps themselves (no pose or output noise while "
        "learning, as a simulator would) and is scored the same way. "
        "Verdicts: two-sided "
        f"Mann-Whitney on the per-seed values at trial {n}, p < 0.05. Made by "
        f"`{robust['command']}`.",
        "",
    ]


def _setting_part(
    robust: dict[str, Any], name: str, entry: dict[str, Any], link: Callable[[str], str]
) -> list[str]:
    """One setting's tables (robust mean, 10th percentile, length scales) and its curves."""
    n = robust["trials"]
    lines: list[str] = []
    lines += [
        f"**{entry['title']}** ({', '.join(entry['parameters'])}): median over seeds of "
        f"the reported grasp's robust mean at trial {n}:",
        "",
        *_space_table(entry, n, "mean"),
        "Its 10th percentile (the worse executions):",
        "",
        *_space_table(entry, n, "p10"),
    ]
    lines += [
        "UBO's input noise against its GP's length scales at the last trial (median over "
        "seeds), both on the unit box, per parameter (the sigma points lie "
        "sqrt(d + kappa) input-noise sds from the point):",
        "",
        *header("object", "input noise", "UBO's length scales", "BO's length scales"),
    ]
    for o, r in entry["objects"].items():
        lines.append(
            f"| {o} | {_values(r['input_noise_unit'])} | "
            f"{_values(r['ubo']['median_lengthscale'])} | "
            f"{_values(r['bo']['median_lengthscale'])} |"
        )
    lines.append("")
    if f"curves_{name}" in robust["figures"]:
        lines += [f"![robust quality, {name}]({link(robust['figures'][f'curves_{name}'])})", ""]
    return lines


def _maps_part(robust: dict[str, Any], link: Callable[[str], str]) -> list[str]:
    """The maps with the reported grasps, and where UBO is not significantly above BO."""
    n = robust["trials"]
    lines: list[str] = []
    m = robust["map"]
    lines += [
        f"The maps: noise-free and robust mean ({m['grid']}×{m['grid']} grid, "
        f"{m['executions']} executions per point, the first {m['executions']} of the same "
        "pose errors; e.g. "
        f"`{next(iter(m['commands'].values()))}`), with the grasp every BO and UBO run "
        f"reported at trial {n}:",
        "",
    ]
    for name, entry in robust["settings"].items():
        if f"maps_{name}" not in robust["figures"]:
            continue
        lines += [
            f"{entry['title']}:",
            "",
            f"![maps, {name}]({link(robust['figures'][f'maps_{name}'])})",
            "",
            *_map_table(entry),
        ]
        misses = _no_win(entry)
        if misses:
            lines += [
                f"Where UBO is not significantly above BO ({entry['title']}):",
                "",
                *misses,
                "",
            ]
    return lines
