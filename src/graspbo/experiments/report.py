"""``docs/results.md``, generated from what the experiments wrote under ``results/``.

Every number in the report is read from the experiments' JSON files; the prose around them
says what was run, how it differs from the paper and how to read the numbers. A section
whose experiment has not run says so instead of showing numbers.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

from graspbo_common.objects import OBJECT_NAMES

from graspbo.experiments.searchers import LABELS, PEERS
from graspbo.experiments.settings import NOISE, Plan

__all__ = ["render_report", "write_report"]

PERCENTS = (5, 10, 20)


def _load(out: Path, relative: str) -> dict[str, Any] | None:
    path = out / relative
    return json.loads(path.read_text()) if path.exists() else None


def _count(summary: dict[str, Any], budget: int | str) -> str:
    """``median [q25-q75]``; a quantile decided by runs that never got there is ``>budget``."""

    def one(v: float | None) -> str:
        return f">{budget}" if v is None else f"{v:g}"

    median, q25, q75 = summary["median"], summary["q25"], summary["q75"]
    text = f"{one(median)} [{one(q25)}–{one(q75)}]"
    if summary["reached"] < summary["runs"]:
        text += f" ({summary['reached']}/{summary['runs']})"
    return text


def _header(*names: str) -> list[str]:
    return ["| " + " | ".join(names) + " |", "|" + " --- |" * len(names)]


def _mm(grasp: dict[str, float]) -> str:
    return f"({grasp['distance_m'] * 1000:.1f}, {grasp['offset_m'] * 1000:.1f}) mm"


def _link(doc_dir: Path, out: Path, relative: str) -> str:
    return Path(os.path.relpath(out / relative, doc_dir)).as_posix()


def _section_commands(plan: Plan, timing: dict[str, Any] | None) -> list[str]:
    lines = [
        "## Regenerating",
        "",
        "```sh",
        "uv run --group bench graspbo experiment all          # everything: results/, this file",
        "uv run --group bench graspbo experiment all --quick --out /tmp/quick   # smoke test",
        "uv run graspbo experiment truth                      # one at a time: truth first, then",
        "uv run graspbo experiment scan1d | table1 | random   # (random before peers: peers reuse",
        "uv run --group bench graspbo experiment peers        #  its BO curves)",
        "uv run graspbo experiment report                     # only this file, from results/",
        "```",
        "",
        "`--seeds N` replaces every seed count. The peers need the `bench` dependency group "
        "(scikit-optimize, Optuna) and, for Optuna's GPSampler, PyTorch: `bench/install-torch.sh` "
        "installs the CPU wheel. Data and figures are in `results/`; the Table I journals in "
        "`results/raw/` (not committed).",
        "",
    ]
    if timing:
        lines += [
            "Wall time on this machine (2 cores, shared with other jobs: the 1-minute load "
            "average when each finished says how much they took; CPU time is this process "
            "and its children):",
            "",
            "| experiment | wall | CPU | load average | mode |",
            "| --- | --- | --- | --- | --- |",
        ]
        for name in ("truth", "scan1d", "table1", "random", "peers", "all"):
            t = timing.get(name)
            if t is None:
                continue
            lines.append(
                f"| {name} | {t['seconds'] / 60:.1f} min | {t.get('cpu_seconds', 0) / 60:.1f} min "
                f"| {t.get('load_average_1min', float('nan')):.1f} | "
                f"{'quick' if t['quick'] else 'full'} |"
            )
        lines.append("")
    return lines


def _maximum_notes(truth: dict[str, Any] | None) -> list[str]:
    """What the scans say about where the maximum is (only what the data shows)."""
    if truth is None:
        return []
    objects = truth["objects"]
    on_palm = [o for o in OBJECT_NAMES if o in objects and objects[o]["argmax"]["distance_m"] == 0]
    if not on_palm:
        return []
    which = "every object" if len(on_palm) == len(objects) else ", ".join(on_palm)
    ratios = [objects[o]["max_palm_clear"] / objects[o]["max"] for o in on_palm]
    return [
        f"* **Where the maximum is.** On {which} the global maximum Q* of the scan is on the "
        "`distance_m = 0` column: the palm touches the object at the start pose and adds a "
        "contact. Off that column the best grasp reaches "
        f"{min(ratios) * 100:.0f}-{max(ratios) * 100:.0f} % of Q*. The column is a knife edge "
        "(the palm counts as touching within 0.3 mm): with 2 mm of pose noise a grasp "
        "commanded there is executed on it only by luck, and its noisy observation is mostly "
        "a grasp without the palm or a start pose in collision. So 5-20 % of Q* is a much "
        "harder target here than in the paper. The tables therefore also give the trials to "
        "within p % of the best grasp with the palm clear of the object (the scan's maximum "
        "over `distance_m > 0`), a target that noise does not wipe out. The scan meets "
        "`distance_m = 0` only at its grid points, so an optimiser can find values above Q* "
        "there (a 1-D example is in section 2).",
    ]


def _section_differences(plan: Plan, truth: dict[str, Any] | None) -> list[str]:
    return [
        "## How this set-up differs from the paper's, and what that does to the numbers",
        "",
        "* **Simulator.** PyBullet in DIRECT mode, kinematic closing (each link closes until "
        "it touches, with the BarrettHand breakaway), not OpenRAVE's grasper with the real "
        "arm. There are no dynamics: a grasp is scored where the fingers stop.",
        "* **Hand.** A Barrett-like hand built from primitives (box palm, capsule links, "
        "`services/worker/README.md`), not the BH8-280 meshes. Open, its fingertips are bent "
        "in towards the approach axis, so every map has a wide band of start poses in "
        'collision between "object inside the open hand" and "object beyond the '
        'fingertips" (roughly 25-90 mm of `distance_m`). Those get the collision quality, '
        "the worst value there is; the paper's landscapes (Figs 7-9) have no such band. Our "
        "landscapes are plateaus separated by cliffs.",
        "* **Metric.** +ε (Ferrari-Canny, L1) under force closure, minus the distance from the "
        "origin to the wrench hull otherwise, and penalties below every touching grasp for "
        "no contact and for collision. The paper uses a metric after Roa and Suárez whose "
        "exact form it does not give. Values, and so the absolute size of a 5 % gap, are not "
        "comparable; only trial counts are.",
        *_maximum_notes(truth),
        "* **ξ and the stop rule.** graspbo's default margin is ξ = FᵀK⁻¹F / (100 n) "
        "(`per_point`, chosen by measurement, `docs/optimizer.md`), not eq. 19 as printed "
        "(FᵀK⁻¹F / 100, `--xi paper`). The paper's margin grows with n, keeps the search "
        "exploring, and goes with its long runs (306-564 trials). With ours EI is spent much "
        'earlier, or the noise keeps it alive up to the budget: our "Total" column measures a '
        f"different stop rule, capped at {plan.table1_max_trials} trials.",
        "* **Noise.** The paper says only that the 2-D observations are noisy. Ours: the "
        f"executed palm pose is the commanded one moved by N(0, {NOISE.position_m * 1000:g} mm) "
        f"per axis and turned by N(0, {NOISE.rotation_rad:g} rad) per axis (rotation vector), "
        f"and the measured quality gets N(0, {NOISE.output:g}) added. The scans and every "
        "incumbent quality are noise-free.",
        "* **Objects.** Sizes chosen to fit the hand (`graspbo objects`); the paper does not "
        "give its sizes.",
        "* **Parallel trials.** Table I runs use 2 workers, so the optimiser proposes a trial "
        "while another is in flight (Kriging believer). The paper is sequential. BO vs random "
        "and the peers are sequential and in-process.",
        "",
    ]


def _non_positive(truth: dict[str, Any] | None) -> str:
    if truth is None:
        return ""
    cases = [
        f"{o} ({label})"
        for o, t in truth["objects"].items()
        for key, label in (("max", "Q*"), ("max_palm_clear", "palm-clear maximum"))
        if t[key] <= 0
    ]
    if not cases:
        return " Every maximum measured against here is positive."
    return " The rule for a non-positive maximum applies to: " + ", ".join(cases) + "."


def _section_definitions(plan: Plan, truth: dict[str, Any] | None) -> list[str]:
    return [
        "## Definitions",
        "",
        "* **Incumbent** after trial k: the trial the optimiser reports as best, the one with "
        "the highest *observed* (noisy) value among the first k completed trials (the "
        "earliest on ties). Its **quality** is the noise-free quality of that commanded grasp "
        "(`value_noise_free` in the journal, or re-evaluated noise-free in-process).",
        "* **Global maximum** Q*: the maximum of the dense noise-free scan "
        f"({plan.truth_grid}×{plan.truth_grid}).",
        "* **Within p %**: incumbent quality ≥ (1 − p/100) Q* when Q* > 0. For Q* ≤ 0 the "
        "ratio would ask for more than the maximum, so the gap is measured against the "
        "scan's range instead: quality ≥ Q* − (p/100)(Q* − Q_min). The same rules apply with "
        "the palm-clear maximum in place of Q*." + _non_positive(truth),
        "* **Trials to p %**: the first k at which the incumbent is within p %. A run that never "
        "gets there counts as more than its length; a median or quartile that falls on such "
        "runs is shown as `>N`. Counts are `median [25th–75th percentile]`, followed by "
        "`(r/n)` when only r of the n runs got there.",
        "* **BO better / worse than X**: a two-sided Mann-Whitney U test on the per-seed area "
        'under the incumbent curve (its mean over the trials), p < 0.05; otherwise "no clear '
        'difference".',
        "",
    ]


def _section_truth(truth: dict[str, Any] | None, link: Callable[[str], str]) -> list[str]:
    lines = ["## 1. Ground truth: dense noise-free scans", ""]
    if truth is None:
        return [*lines, "Not run yet (`graspbo experiment truth`).", ""]
    lines += [
        f"{truth['grid']}×{truth['grid']} grids of `distance_m` × `offset_m`, made by "
        f"`{truth['command']}` (each scan alone: `graspbo scan --object O --dims 2 --grid "
        f"{truth['grid']}`). Data: `results/truth/<object>.npz` (the worker's scan format plus "
        "the command).",
        "",
        *_header(
            "object",
            "Q*",
            "at (distance, offset)",
            "max with the palm clear",
            "at",
            "min",
            "force closure",
            "scan",
        ),
    ]
    for o in OBJECT_NAMES:
        t = truth["objects"].get(o)
        if t is None:
            continue
        lines.append(
            f"| {o} | {t['max']:.4f} | {_mm(t['argmax'])} | {t['max_palm_clear']:.4f} | "
            f"{_mm(t['argmax_palm_clear'])} | {t['min']:.3f} | "
            f"{100 * t['force_closure_fraction']:.1f} % | [png]({link(t['png'])}) |"
        )
    lines += [
        "",
        "Force closure = share of the grid with Q > 0. Colours in the maps: touching grasps on "
        "viridis (force closure in the upper half, white outline), no contact in greys, start "
        "poses in collision in red.",
        "",
    ]
    return lines


def _section_scan1d(scan1d: dict[str, Any] | None, link: Callable[[str], str]) -> list[str]:
    lines = ["## 2. 1-D exploration (Figs 5-6)", ""]
    if scan1d is None:
        return [*lines, "Not run yet (`graspbo experiment scan1d`).", ""]
    lines += [
        "BO along `distance_m` alone (offset 0), noise-free, default settings, from the start "
        "the paper describes, until the EI stop rule. Each panel is the model after the "
        "number of trials in its title: GP mean (red), ±2σ (dashed), trials (dots), EI (blue, "
        "right axis, quality units), the next trial (dotted), and the dense noise-free scan "
        f"(grey) for reference. Made by `{scan1d['command']}`.",
        "",
        "| case | start | start quality | stopped by | trials | best found | scan max (grid) |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for c in scan1d["cases"].values():
        lines.append(
            f"| {c['title']} | {c['start_m'] * 1000:.1f} mm ({c['start_contacts']} contacts) "
            f"| {c['start_quality']:.3f} | {c['stopped_by']} | {c['trials']} | "
            f"{c['best_quality']:.4f} at {c['best_m'] * 1000:.2f} mm | "
            f"{c['scan_max']:.4f} at {c['scan_argmax_m'] * 1000:.1f} mm |"
        )
    lines.append("")
    for c in scan1d["cases"].values():
        lines += [f"![{c['title']}]({link(c['png'])})", ""]
    return lines


def _section_table1(table1: dict[str, Any] | None) -> list[str]:
    lines = ["## 3. Table I: trials with noisy observations, 2-D, through the service", ""]
    if table1 is None:
        return [*lines, "Not run yet (`graspbo experiment table1`).", ""]
    budget = table1["max_trials"]
    lines += [
        f"{table1['seeds']} seeds per object, each a real distributed run with "
        f"{table1['workers']} worker processes ({table1['parallel_runs']} runs at a time), "
        f"default BO settings, budget {budget} trials. One run:",
        "",
        f"```\n{table1['run_command_example']}\n```",
        "",
        f"Made by `{table1['command']}`; per-run numbers in `results/table1/runs.csv`, the "
        "incumbent curves in `results/table1/incumbent_curves.npz`.",
        "",
        "Against the global maximum Q* (the definition above):",
        "",
        *_header(
            "object",
            "total (ours)",
            "stopped by EI",
            "5 %",
            "10 %",
            "20 %",
            "paper total",
            "paper 5 %",
            "paper 10 %",
            "paper 20 %",
        ),
    ]
    for o in OBJECT_NAMES:
        r = table1["objects"][o]
        paper = r["paper"]
        lines.append(
            f"| {o} | {_count(r['trials'], budget)} | {r['stopped_by_ei']}/{r['trials']['runs']} "
            + "".join(f"| {_count(r[f't{p}'], budget)} " for p in PERCENTS)
            + f"| {paper['trials']} | {paper['t5']} | {paper['t10']} | {paper['t20']} |"
        )
    lines += ["", *_early_stops(table1)]
    lines += [
        "",
        "Against the best grasp with the palm clear of the object (the scan's maximum over "
        "`distance_m > 0`):",
        "",
        "| object | max with the palm clear | 5 % | 10 % | 20 % |",
        "| --- | --- | --- | --- | --- |",
    ]
    for o in OBJECT_NAMES:
        r = table1["objects"][o]
        lines.append(
            f"| {o} | {r['max_palm_clear']:.4f} "
            + "".join(f"| {_count(r[f'clear_t{p}'], budget)} " for p in PERCENTS)
            + "|"
        )
    lines.append("")
    return lines


def _early_stops(table1: dict[str, Any]) -> list[str]:
    """How many runs EI stopped within 10 trials, and what the GP looked like then."""
    objects = table1["objects"]
    runs = sum(r["trials"]["runs"] for r in objects.values())
    early = sum(r["stopped_by_ei_within_10"] for r in objects.values())
    budget = sum(r["trials"]["runs"] - r["stopped_by_ei"] for r in objects.values())
    text = (
        f"Of {runs} runs, {budget} ran to the budget of {table1['max_trials']} trials and "
        f"{early} were stopped by EI within 10 trials."
    )
    variances = [
        v for r in objects.values() for v in r["early_stop_noise_variance"] if v is not None
    ]
    if early and variances:
        median = sorted(variances)[len(variances) // 2]
        text += (
            f" At those early stops the fitted GP noise variance was {min(variances):.2g}-"
            f"{max(variances):.2g} (median {median:.2g}) in the GP's standardised units, where "
            "the observations have variance 1."
        )
        if median > 0.5:
            text += (
                " The marginal-likelihood fit explains the first few noisy observations as "
                "noise: the posterior mean is flat, its variance small, EI falls below the "
                "stop threshold and the run ends before the search has begun. Such a run "
                "counts as censored at its length in the p % columns. This is a property of "
                "the optimiser's default stop rule with noisy observations, not of the "
                "object; the BO vs random runs below have the stop rule off."
            )
    return [text]


def _verdict(v: dict[str, Any]) -> str:
    return f"{v['result']} (p = {v['p']:.2g})"


def _section_random(random: dict[str, Any] | None, link: Callable[[str], str]) -> list[str]:
    lines = ["## 4. BO versus random search (Figs 10-12)", ""]
    if random is None:
        return [*lines, "Not run yet (`graspbo experiment random`).", ""]
    n = random["trials"]
    lines += [
        f"{n} trials, {random['seeds']} seeds each, in-process, on the same noisy objective as "
        "Table I. BO runs its default settings with the EI stop rule off, so that every run "
        "has all its trials. Random search draws uniformly in the box. Curves: incumbent "
        "quality (noise-free), mean ± sd over seeds. Dashed: Q*, dotted: 95 % of Q*, "
        f"dash-dot: the best grasp with the palm clear. Made by `{random['command']}`.",
        "",
        f"![BO vs random, all objects]({link(random['figures']['all'])})",
        "",
        "| object | BO: area | random: area | BO vs random | BO at trial "
        f"{n} | random at trial {n} | BO: trials to 5 % (palm clear) | random: same |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    wins = 0
    for o in OBJECT_NAMES:
        r = random["objects"][o]
        b, x = r["bo"], r["random"]
        wins += r["bo_vs_random"]["result"] == "better"
        lines.append(
            f"| {o} | {b['area_mean']:.3f} ± {b['area_sd']:.3f} | "
            f"{x['area_mean']:.3f} ± {x['area_sd']:.3f} | {_verdict(r['bo_vs_random'])} | "
            f"{b['final_mean']:.3f} ± {b['final_sd']:.3f} | {x['final_mean']:.3f} ± "
            f"{x['final_sd']:.3f} | {_count(b['clear_t5'], n)} | {_count(x['clear_t5'], n)} |"
        )
    lines += [
        "",
        f"BO is better than random search on {wins} of {len(OBJECT_NAMES)} objects by this "
        "test. Area = mean incumbent quality over the trials (mean ± sd over seeds). Trials to "
        "5 % of Q* itself:",
        "",
        "| object | BO | random |",
        "| --- | --- | --- |",
    ]
    for o in OBJECT_NAMES:
        r = random["objects"][o]
        lines.append(f"| {o} | {_count(r['bo']['t5'], n)} | {_count(r['random']['t5'], n)} |")
    lines.append("")
    for key in ("fig10", "fig11", "fig12"):
        if key in random["figures"]:
            lines += [f"![{key}]({link(random['figures'][key])})", ""]
    return lines


def _section_peers(peers: dict[str, Any] | None, link: Callable[[str], str]) -> list[str]:
    lines = ["## 5. Peers: scikit-optimize and Optuna on the same objective and seeds", ""]
    if peers is None:
        return [*lines, "Not run yet (`graspbo experiment peers`).", ""]
    n = peers["trials"]
    ran = [p for p in PEERS if peers["status"][p] == "ran"]
    seeds = ", ".join(f"{LABELS[p]} {peers['seeds'][p]}" for p in PEERS)
    lines += [
        f"{n} trials per run, seeds 0..k-1 with k = {seeds}. The GP peers take 10-20 s a run "
        "on this machine, so they run fewer seeds than BO; each verdict compares BO on the "
        "peer's seeds only. The peers run their documented defaults: scikit-optimize "
        "`gp_minimize(acq_func='EI')` with 10 random initial points, Optuna `TPESampler()` and "
        "`GPSampler()` with 10 random start-up trials, all in the unit box. BO curves: "
        f"{peers['bo_curves']}. Made by `{peers['command']}`.",
        "",
    ]
    for p in PEERS:
        if peers["status"][p] != "ran":
            lines.append(f"* {LABELS[p]}: not run, {peers['status'][p]}.")
    if not ran:
        return [*lines, ""]
    lines += [
        f"![BO vs peers]({link(peers['figure'])})",
        "",
        "Area under the incumbent curve (mean ± sd over the peer's seeds) and BO against the "
        "peer on the same seeds:",
        "",
        "| object | BO | " + " | ".join(LABELS[p] for p in ran) + " |",
        "| --- | --- | " + " | ".join("---" for _ in ran) + " |",
    ]
    for o in OBJECT_NAMES:
        r = peers["objects"][o]
        b = r["bo"]
        cells = [
            f"{r[p]['area_mean']:.3f} ± {r[p]['area_sd']:.3f}: BO {_verdict(r[p]['bo_vs_peer'])}"
            for p in ran
        ]
        lines.append(
            f"| {o} | {b['area_mean']:.3f} ± {b['area_sd']:.3f} | " + " | ".join(cells) + " |"
        )
    lines += [
        "",
        "Trials to within 5 % of the best grasp with the palm clear, and (after the slash) of "
        "Q*; each method on its own seeds (count in brackets):",
        "",
        f"| object | BO ({peers['objects'][OBJECT_NAMES[0]]['bo']['seeds']}) | "
        + " | ".join(f"{LABELS[p]} ({peers['seeds'][p]})" for p in ran)
        + " |",
        "| --- | --- | " + " | ".join("---" for _ in ran) + " |",
    ]
    for o in OBJECT_NAMES:
        r = peers["objects"][o]
        cells = [f"{_count(r[m]['clear_t5'], n)} / {_count(r[m]['t5'], n)}" for m in ("bo", *ran)]
        lines.append(f"| {o} | " + " | ".join(cells) + " |")
    lines.append("")
    return lines


def render_report(out: Path, doc: Path, plan: Plan) -> str:
    doc_dir = doc.parent.resolve()
    out = out.resolve()

    def link(relative: str) -> str:
        return _link(doc_dir, out, relative)

    truth = _load(out, "truth/truth.json")
    lines = [
        "# Results: the paper's Section III, regenerated",
        "",
        "Generated by `graspbo experiment` from the files in "
        f"`{Path(os.path.relpath(out, doc_dir)).as_posix()}/`; do not edit by hand. Paper: "
        "Veiga and Bernardino, *Active Tactile Exploration for Grasping* (ICRA 2013 workshop).",
        "",
        *_section_commands(plan, _load(out, "timing.json")),
        *_section_differences(plan, truth),
        *_section_definitions(plan, truth),
        *_section_truth(truth, link),
        *_section_scan1d(_load(out, "scan1d/scan1d.json"), link),
        *_section_table1(_load(out, "table1/table1.json")),
        *_section_random(_load(out, "random/random.json"), link),
        *_section_peers(_load(out, "peers/peers.json"), link),
    ]
    return "\n".join(lines).rstrip() + "\n"


def write_report(out: Path, doc: Path, plan: Plan) -> None:
    doc.parent.mkdir(parents=True, exist_ok=True)
    doc.write_text(render_report(out, doc, plan))
