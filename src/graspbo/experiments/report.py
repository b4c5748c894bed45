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

from graspbo.experiments.markdown import header, tally, verdict_text
from graspbo.experiments.report_robust import robust_section, robust_summary
from graspbo.experiments.searchers import LABELS, PEERS
from graspbo.experiments.settings import NOISE, Plan

__all__ = ["render_report", "write_report"]

PERCENTS = (5, 10, 20)


def _load(out: Path, relative: str) -> dict[str, Any] | None:
    path = out / relative
    return json.loads(path.read_text()) if path.exists() else None


def _count(summary: dict[str, Any], budget: int | str | None) -> str:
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


def _mm(grasp: dict[str, float]) -> str:
    return f"({grasp['distance_m'] * 1000:.1f}, {grasp['offset_m'] * 1000:.1f}) mm"


def _link(doc_dir: Path, out: Path, relative: str) -> str:
    return Path(os.path.relpath(out / relative, doc_dir)).as_posix()


def _provenance(timing: dict[str, Any]) -> str:
    """The commit an experiment ran at, and the files of common/, services/ or assets/ that
    other people had edited on top of it at the start (the checkout is shared)."""
    modified = timing.get("modified") or []
    names = ", ".join(f"`{Path(m).name}`" for m in modified)
    return f"{timing.get('commit') or '?'}" + (f" ({names})" if names else "")


def _section_commands(timing: dict[str, Any] | None) -> list[str]:
    lines = [
        "## Regenerating",
        "",
        "```sh",
        "uv run --group bench graspbo experiment all          # everything: results/, this file",
        "uv run --group bench graspbo experiment all --quick --out /tmp/quick   # smoke test",
        "uv run graspbo experiment truth                      # one at a time: truth first, then",
        "uv run graspbo experiment scan1d | table1 | random   # (random before peers: peers reuse",
        "uv run --group bench graspbo experiment peers        #  its BO curves)",
        "uv run graspbo experiment robust                     # UBO vs BO vs random, pose noise",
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
        cpus = sorted({t["cpus"] for t in timing.values() if t.get("cpus")})
        models = sorted({t["cpu_model"] for t in timing.values() if t.get("cpu_model")})
        machine = " / ".join(str(c) for c in cpus) + " cores" if cpus else "the machine"
        if models:
            machine += ", " + " / ".join(models)
        lines += [
            f"Wall time where they ran ({machine}, as `results/timing.json` records; the "
            "1-minute load average when each finished says how much other jobs took; CPU time "
            "is this process and its children):",
            "",
            "| experiment | wall | CPU | load average | mode | commit (files edited on top) |",
            "| --- | --- | --- | --- | --- | --- |",
        ]
        for name in ("truth", "scan1d", "table1", "random", "peers", "robust", "all"):
            t = timing.get(name)
            if t is None:
                continue
            lines.append(
                f"| {name} | {t['seconds'] / 60:.1f} min | {t.get('cpu_seconds', 0) / 60:.1f} min "
                f"| {t.get('load_average_1min', float('nan')):.1f} | "
                f"{'quick' if t['quick'] else 'full'} | {_provenance(t)} |"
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
    ratios = ", ".join(
        f"{o} {100 * objects[o]['max_palm_clear'] / objects[o]['max']:.0f} %" for o in on_palm
    )
    return [
        f"* **Where the maximum is.** On {which} the global maximum Q* of the scan is on the "
        "`distance_m = 0` column: the palm touches the object at the start pose and adds a "
        f"contact. Off that column the best grasp reaches, as a share of Q*: {ratios}. The "
        "column is a knife edge "
        "(the palm counts as touching within 0.3 mm): with 2 mm of pose noise a grasp "
        "commanded there is executed on it only by luck, and its noisy observation is mostly "
        "a grasp without the palm (or one backed off the object). So 5-20 % of Q* is a much "
        "harder target here than in the paper. The tables therefore also give the trials to "
        "within p % of the best grasp with the palm clear of the object (the scan's maximum "
        "over `distance_m > 0`), a target that noise does not wipe out. The scan meets "
        "`distance_m = 0` only at its grid points, so an optimiser can find values above Q* "
        "there (a 1-D example is in section 2).",
    ]


def _section_differences(budget: int, truth: dict[str, Any] | None) -> list[str]:
    return [
        "## How this set-up differs from the paper's, and what that does to the numbers",
        "",
        "* **Simulator.** PyBullet in DIRECT mode with OpenRAVE's grasper re-implemented "
        "(`services/worker/README.md`): the palm where commanded (the hand on an arm; a start "
        "pose in collision is backed off along the approach), then each finger closes in turn, "
        "its distal rigidly coupled (JF/3 + 0.8727 rad), until any of its links touches the "
        "object or the hand. There are no dynamics: a grasp is scored where the fingers stop.",
        "* **Hand.** OpenRAVE's BarrettHand kinematics built from primitives (box palm and "
        "knuckles, capsule links), not the BH8-280 meshes: open, it is flat and wide "
        "(fingertips 0.15 m from the palm axis), so no start pose of the 2-D maps collides "
        "with an object.",
        "* **Metric.** +ε (Ferrari-Canny, L1) under force closure, minus the distance from the "
        "origin to the wrench hull otherwise, and a penalty below every touching grasp for "
        "no contact that grows with the gap. The paper uses a metric after Roa and Suárez whose "
        "exact form it does not give. Values, and so the absolute size of a 5 % gap, are not "
        "comparable; only trial counts are.",
        *_maximum_notes(truth),
        "* **ξ and the stop rule.** graspbo's default margin is ξ = FᵀK⁻¹F / (100 n) "
        "(`per_point`, chosen by measurement, `docs/optimizer.md`), not eq. 19 as printed "
        "(FᵀK⁻¹F / 100, `--xi paper`). The paper's margin grows with n, keeps the search "
        "exploring, and goes with its long runs (306-564 trials). With ours EI is spent much "
        'earlier, or the noise keeps it alive up to the budget: our "Total" column measures a '
        f"different stop rule, capped at {budget} trials.",
        "* **Fit, start and stop.** graspbo fits the GP's hyperparameters by MAP under "
        "BoTorch's priors after a 5-point Sobol design, with one length scale per parameter "
        "(ARD) in these 1-D and 2-D spaces, and stops only when EI has been spent "
        "on 3 asks in a row, after 5 trials per dimension, with a fit that is not degenerate "
        "(`docs/optimizer.md`, chosen by measurement). The paper fits one length scale by "
        "maximum likelihood after one random point and stops the first time EI is spent "
        "(`--n-initial 1 --initial-design random --hyperprior none --stop-rule paper "
        "--isotropic`).",
        "* **Noise.** The paper says only that the 2-D observations are noisy. Ours: the "
        f"executed palm pose is the commanded one moved by N(0, {NOISE.position_m * 1000:g} mm) "
        f"per axis and turned by N(0, {NOISE.rotation_rad:g} rad) per axis (rotation vector), "
        f"and the measured quality gets N(0, {NOISE.output:g}) added. The scans and every "
        "incumbent quality are noise-free.",
        "* **Objects.** Sizes chosen to fit the hand (`graspbo objects`); the paper does not "
        "give its sizes, nor where the mug's handle points: here it faces the hand "
        "(`--object mug_side` turns it beside the closing plane).",
        "* **Touching.** A hand link within 0.3 mm of the object is a contact, the same for "
        "every link (the paper gives no tolerance; `--touch-tolerance-m` chooses another).",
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


def _section_definitions(grid: int, truth: dict[str, Any] | None) -> list[str]:
    return [
        "## Definitions",
        "",
        "* **Incumbent** after trial k: the trial the optimiser reports as best, the one with "
        "the highest *observed* (noisy) value among the first k completed trials (the "
        "earliest on ties). Its **quality** is the noise-free quality of that commanded grasp "
        "(`value_noise_free` in the journal, or re-evaluated noise-free in-process).",
        f"* **Global maximum** Q*: the maximum of the dense noise-free scan ({grid}×{grid}).",
        "* **Within p %**: incumbent quality ≥ (1 − p/100) Q* when Q* > 0. For Q* ≤ 0 the "
        "ratio would ask for more than the maximum, so the gap is measured against the "
        "scan's range instead: quality ≥ Q* − (p/100)(Q* − Q_min). The same rules apply with "
        "the palm-clear maximum in place of Q*." + _non_positive(truth),
        "* **Trials to p %**: the first k at which the incumbent is within p %. A run that never "
        "gets there counts as more than its length; a median or quartile that falls on such "
        "runs is shown as `>N` (in Table I, whose runs end at the stop rule, as `never`). "
        "Counts are `median [25th–75th percentile]`, followed by "
        "`(r/n)` when only r of the n runs got there.",
        "* **BO better / worse than X**: a two-sided Mann-Whitney U test on the per-seed area "
        'under the incumbent curve (its mean over the trials), p < 0.05; otherwise "no clear '
        'difference". The same test on the incumbent at the last trial gives the second '
        "verdict (where the runs end rather than how early they get there).",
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
        *header(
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
    return [*lines, *_truth_shares(truth)]


def _truth_shares(truth: dict[str, Any]) -> list[str]:
    """What share of each map is force closure, no contact, in collision, near Q*."""
    lines = [
        "",
        "Shares of each map (`place`, the default procedure; `approach`, OpenRAVE's "
        "free-flying hand, on the same grid):",
        "",
        *header(
            "object",
            "force closure",
            "no contact",
            "start in collision",
            "within 5 % of Q*",
            "within 20 % of Q*",
            "approach: collision",
            "approach: force closure",
            "approach: Q*",
        ),
    ]
    for o in OBJECT_NAMES:
        t = truth["objects"].get(o)
        if t is None or "approach" not in t:
            continue
        a = t["approach"]
        lines.append(
            f"| {o} | {100 * t['force_closure_fraction']:.1f} % | "
            f"{100 * t['no_contact_fraction']:.1f} % | {100 * t['collision_fraction']:.2f} % | "
            f"{100 * t['within_5_fraction']:.2f} % | {100 * t['within_20_fraction']:.2f} % | "
            f"{100 * a['collision_fraction']:.2f} % | {100 * a['force_closure_fraction']:.1f} % | "
            f"{a['max']:.4f} |"
        )
    lines += [
        "",
        "Force closure = share of the grid with Q > 0. Colours in the maps: touching grasps on "
        "viridis (force closure in the upper half, white outline), no contact in greys, start "
        "poses backed off the object outlined in red.",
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
        f"default BO settings, run to the stop rule with a budget of {budget} trials (above "
        "the paper's longest run, 564; a run that reaches it makes the Total column a lower "
        "bound). One run:",
        "",
        f"```\n{table1['run_command_example']}\n```",
        "",
        f"Made by `{table1['command']}`; per-run numbers in `results/table1/runs.csv`, the "
        "incumbent curves in `results/table1/incumbent_curves.npz`. These runs are not "
        "bit-reproducible: with two trials in flight, which one completes first depends on "
        "timing, and the GP takes the trials in that order (the in-process experiments of "
        "sections 4-5 are).",
        "",
        "Against the global maximum Q* (the definition above):",
        "",
        *header(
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
            + "".join(f"| {_count(r[f't{p}'], None)} " for p in PERCENTS)
            + f"| {paper['trials']} | {paper['t5']} | {paper['t10']} | {paper['t20']} |"
        )
    return [*lines, "", *_early_stops(table1), *_table1_palm_clear(table1)]


def _table1_palm_clear(table1: dict[str, Any]) -> list[str]:
    """Table I's trials to 5/10/20 % of the best grasp with the palm clear."""
    lines = [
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
            + "".join(f"| {_count(r[f'clear_t{p}'], None)} " for p in PERCENTS)
            + "|"
        )
    lines.append("")
    return lines


def _median(values: list[float]) -> float:
    ordered = sorted(values)
    return ordered[len(ordered) // 2]


def _early_stops(table1: dict[str, Any]) -> list[str]:
    """How many runs EI stopped within 10 trials, and what the GP looked like then."""
    objects = table1["objects"]
    runs = sum(r["trials"]["runs"] for r in objects.values())
    early = [h for r in objects.values() for h in r["early_stop_hyperparameters"]]
    budget = sum(r["trials"]["runs"] - r["stopped_by_ei"] for r in objects.values())
    text = (
        f"Of {runs} runs, {budget} ran to the budget of {table1['max_trials']} trials and "
        f"EI stopped {len(early)} within 10 trials."
    )
    if all("degenerate_fits" in r for r in objects.values()):
        fits = sum(r["degenerate_fits"] for r in objects.values())
        text += (
            f" The runs made {fits} degenerate fits in all (a hyperparameter on its bound or "
            "noise explaining at least 90 % of the variance); the stop rule does not fire on "
            "one."
        )
    noisy = [h for h in early if h["noise_variance"] is not None and h["noise_variance"] > 0.5]
    if noisy:
        text += (
            f" In {len(noisy)} of those {len(early)} the GP fitted at the stop (standardised "
            "units, where the observations have variance 1) had noise variance "
            f"{_median([h['noise_variance'] for h in noisy]):.2g}, signal variance "
            f"{_median([h['signal_variance'] for h in noisy]):.2g} and length scale "
            f"{_median([h['lengthscale'] for h in noisy]):.2g} (medians): the "
            "marginal-likelihood fit explains the first few noisy observations as noise, "
            "the posterior is flat, EI falls below the stop threshold and the run ends "
            "before the search has begun. Such a run counts as censored at its length in the "
            "p % columns. This comes from the optimiser's default fit and stop rule with "
            "noisy observations, not from the object; the BO vs random runs below have the "
            "stop rule off."
        )
    shares = ", ".join(
        f"{o} {100 * objects[o]['boundary_share_first_20']:.0f} %" for o in OBJECT_NAMES
    )
    text += (
        " Share of the first 20 trials on a face of the box (a unit coordinate within 0.01 "
        f"of 0 or 1): {shares}."
    )
    return [text]


def _section_posterior_pick(random: dict[str, Any]) -> list[str]:
    """The same BO runs, scored by the grasp the posterior-mean rule would have reported."""
    objects = random["objects"]
    if any("bo_posterior_mean" not in objects[o] for o in OBJECT_NAMES):
        return []
    n = random["trials"]
    lines = [
        "The same BO runs had they reported the observed point with the best posterior mean "
        "(`--incumbent posterior_mean`) instead of the best observation: area and the "
        f"reported grasp's noise-free quality at trial {n}, against random search and against "
        "the best observation:",
        "",
        *header(
            "object",
            "posterior mean: area",
            "vs random (area)",
            f"posterior mean at trial {n}",
            f"best observation at trial {n}",
            "vs best observation (area)",
        ),
    ]
    for o in OBJECT_NAMES:
        r = objects[o]
        pm, b = r["bo_posterior_mean"], r["bo"]
        lines.append(
            f"| {o} | {pm['area_mean']:.3f} ± {pm['area_sd']:.3f} | "
            f"{verdict_text(r['bo_posterior_mean_vs_random'])} | {pm['final_mean']:.3f} ± "
            f"{pm['final_sd']:.3f} | {b['final_mean']:.3f} ± {b['final_sd']:.3f} | "
            f"{verdict_text(r['bo_posterior_mean_vs_observed'])} |"
        )
    against = tally([objects[o]["bo_posterior_mean_vs_random"] for o in OBJECT_NAMES])
    lines += [
        "",
        f"Reporting the best posterior mean, BO against random search is, by area, {against} "
        "objects. The runs report the best observation (the default, chosen on these numbers "
        "and those in `docs/optimizer.md`).",
        "",
    ]
    return lines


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
        *header(
            "object",
            "BO: area",
            "random: area",
            "BO vs random (area)",
            f"BO at trial {n}",
            f"random at trial {n}",
            f"BO vs random (trial {n})",
        ),
    ]
    for o in OBJECT_NAMES:
        r = random["objects"][o]
        b, x, v = r["bo"], r["random"], r["bo_vs_random"]
        lines.append(
            f"| {o} | {b['area_mean']:.3f} ± {b['area_sd']:.3f} | "
            f"{x['area_mean']:.3f} ± {x['area_sd']:.3f} | {verdict_text(v)} | "
            f"{b['final_mean']:.3f} ± {b['final_sd']:.3f} | {x['final_mean']:.3f} ± "
            f"{x['final_sd']:.3f} | {verdict_text(v['final'])} |"
        )
    verdicts = [random["objects"][o]["bo_vs_random"] for o in OBJECT_NAMES]
    lines += [
        "",
        "Area = mean incumbent quality over the trials, mean ± sd over seeds (how early a "
        f"method gets somewhere); the trial-{n} columns say where it ends. Against random "
        f"search BO is, by area, {tally(verdicts)} objects; by the final incumbent, "
        f"{tally([v['final'] for v in verdicts])}.",
        "",
        *_section_posterior_pick(random),
        *_random_reach_table(random),
    ]
    for key in ("fig10", "fig11", "fig12"):
        if key in random["figures"]:
            lines += [f"![{key}]({link(random['figures'][key])})", ""]
    return lines


def _random_reach_table(random: dict[str, Any]) -> list[str]:
    """Trials to 5 % of the palm-clear best and of Q*, and the share of trials on a face."""
    n = random["trials"]
    lines = [
        "Trials to within 5 % of the best grasp with the palm clear and of Q*, and the share of "
        "the first 20 trials on a face of the box (a unit coordinate within 0.01 of 0 or 1: "
        "the far faces are out of the hand's reach, or the palm starts on the object), and "
        "in brackets on the face distance = 0 alone, where the palm starts on the object's "
        "bounding plane and where the maps of five of the seven objects have their maximum:",
        "",
        *header(
            "object",
            "BO: palm clear",
            "random: palm clear",
            "BO: Q*",
            "random: Q*",
            "BO on a face",
            "random on a face",
        ),
    ]
    for o in OBJECT_NAMES:
        r = random["objects"][o]
        b, x, share = r["bo"], r["random"], r["boundary_share"]
        near = r.get("near_face_share")
        bo_near = f" ({100 * near['bo']:.0f} %)" if near else ""
        random_near = f" ({100 * near['random']:.0f} %)" if near else ""
        lines.append(
            f"| {o} | {_count(b['clear_t5'], n)} | {_count(x['clear_t5'], n)} | "
            f"{_count(b['t5'], n)} | {_count(x['t5'], n)} | {100 * share['bo']:.0f} %{bo_near} | "
            f"{100 * share['random']:.0f} %{random_near} |"
        )
    return [*lines, ""]


def _run_seconds(peers: dict[str, Any], ran: list[str]) -> str:
    parts = []
    for p in ran:
        seconds = [peers["objects"][o][p]["run_seconds"] for o in OBJECT_NAMES]
        parts.append(f"{LABELS[p]} {sum(seconds) / len(seconds):.1f}")
    return ", ".join(parts)


def _section_peers(peers: dict[str, Any] | None, link: Callable[[str], str]) -> list[str]:
    lines = ["## 5. Peers: scikit-optimize and Optuna on the same objective and seeds", ""]
    if peers is None:
        return [*lines, "Not run yet (`graspbo experiment peers`).", ""]
    n = peers["trials"]
    ran = [p for p in PEERS if peers["status"][p] == "ran"]
    seeds = ", ".join(f"{LABELS[p]} {peers['seeds'][p]}" for p in PEERS)
    lines += [
        f"{n} trials per run, seeds 0..k-1 with k = {seeds}. Mean seconds per run here: "
        f"{_run_seconds(peers, ran)}; each verdict compares BO on the peer's seeds only. "
        "The peers run their "
        "documented defaults: scikit-optimize `gp_minimize(acq_func='EI')` with 10 random "
        "initial points, Optuna `TPESampler()` and `GPSampler()` with 10 random start-up "
        "trials, all in the unit box. BO curves: "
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
        "Area under the incumbent curve (mean ± sd over the peer's seeds), and BO against the "
        f"peer on the same seeds, by area and by the incumbent at trial {n}:",
        "",
        "| object | BO | " + " | ".join(LABELS[p] for p in ran) + " |",
        "| --- | --- | " + " | ".join("---" for _ in ran) + " |",
    ]
    for o in OBJECT_NAMES:
        r = peers["objects"][o]
        b = r["bo"]
        cells = [
            f"{r[p]['area_mean']:.3f} ± {r[p]['area_sd']:.3f}; "
            f"BO {verdict_text(r[p]['bo_vs_peer'])}"
            f", at trial {n} {verdict_text(r[p]['bo_vs_peer']['final'])}"
            for p in ran
        ]
        lines.append(
            f"| {o} | {b['area_mean']:.3f} ± {b['area_sd']:.3f} | " + " | ".join(cells) + " |"
        )
    lines.append("")
    for p in ran:
        verdicts = [peers["objects"][o][p]["bo_vs_peer"] for o in OBJECT_NAMES]
        lines.append(
            f"* BO against {LABELS[p]}: by area {tally(verdicts)} objects; by the final "
            f"incumbent {tally([v['final'] for v in verdicts])}."
        )
    return [*lines, *_peer_reach_tables(peers, ran)]


def _peer_reach_tables(peers: dict[str, Any], ran: list[str]) -> list[str]:
    """Trials to within 5 % (palm clear, Q*) and the share of trials on a face, per method."""
    n = peers["trials"]
    lines = [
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
    lines += [
        "",
        "Share of the first 20 trials on a face of the box:",
        "",
        *header("object", "BO", *(LABELS[p] for p in ran)),
    ]
    for o in OBJECT_NAMES:
        r = peers["objects"][o]
        shares = [r["bo_boundary_share"], *(r[p]["boundary_share"] for p in ran)]
        lines.append(f"| {o} | " + " | ".join(f"{100 * v:.0f} %" for v in shares) + " |")
    lines.append("")
    return lines


def _section_left_out(budget: int) -> list[str]:
    return [
        "## Left out, and known limits",
        "",
        "* Figs 7-9 (the optimiser's samples over the 2-D maps) are not redrawn; the noise-free "
        "maps of section 1 and the Table I journals (`results/raw/table1/*/trials.jsonl`, "
        "regenerated, not committed) hold what they would show.",
        "* Table I with the paper's margin (`--xi paper`) is not run: the default margin is "
        "what graspbo ships, and the time budget holds one variant.",
        f"* The Table I budget is capped at {budget} trials, above the paper's longest run.",
        "* One noise level only; the paper gives no noise model to match.",
        "* The robust maps of section 6 are 41 × 41 with 32 executions a point (each point "
        "costs 33 closings; 101 × 101 with 64 would take 12 times the closings); "
        "the runs' reported grasps are scored with 64 executions each.",
        "* Wall times depend on the other jobs on this shared machine (load average in the "
        "timing table); CPU time is the steadier measure of cost.",
        "",
    ]


def _section_summary(
    table1: dict[str, Any] | None,
    random: dict[str, Any] | None,
    peers: dict[str, Any] | None,
    robust: dict[str, Any] | None,
) -> list[str]:
    lines = ["## Summary", ""]
    if table1 is not None:
        objects = table1["objects"].values()
        runs = sum(r["trials"]["runs"] for r in objects)
        q5 = sum(r["t5"]["reached"] for r in objects)
        c5 = sum(r["clear_t5"]["reached"] for r in objects)
        early = sum(len(r["early_stop_hyperparameters"]) for r in objects)
        lines.append(
            f"* Table I ({runs} noisy runs through the service, budget {table1['max_trials']}): "
            f"the incumbent came within 5 % of Q* in {q5} runs and within 5 % of the best "
            f"grasp with the palm clear in {c5}; EI stopped {early} runs within 10 trials. The "
            "paper reports 1-105 trials to 5 % for every object; the set-up differences below "
            "say why the two targets are not the same."
        )
    if random is not None:
        verdicts = [random["objects"][o]["bo_vs_random"] for o in OBJECT_NAMES]
        lines.append(
            f"* BO against random search ({random['trials']} trials, {random['seeds']} seeds): "
            f"by area {tally(verdicts)} objects; by the incumbent at trial "
            f"{random['trials']} {tally([v['final'] for v in verdicts])}."
        )
    if peers is not None:
        for p in PEERS:
            if peers["status"][p] != "ran":
                lines.append(f"* {LABELS[p]}: not run ({peers['status'][p]}).")
                continue
            verdicts = [peers["objects"][o][p]["bo_vs_peer"] for o in OBJECT_NAMES]
            lines.append(
                f"* BO against {LABELS[p]} ({peers['seeds'][p]} seeds): by area "
                f"{tally(verdicts)} objects; at trial {peers['trials']} "
                f"{tally([v['final'] for v in verdicts])}."
            )
    if robust is not None:
        lines += robust_summary(robust)
    return [*lines, ""] if len(lines) > 2 else []


def render_report(out: Path, doc: Path, plan: Plan) -> str:
    doc_dir = doc.parent.resolve()
    out = out.resolve()

    def link(relative: str) -> str:
        return _link(doc_dir, out, relative)

    truth = _load(out, "truth/truth.json")
    table1 = _load(out, "table1/table1.json")
    random = _load(out, "random/random.json")
    peers = _load(out, "peers/peers.json")
    robust = _load(out, "robust/robust.json")
    # What the results were made with, where they say it; the plan otherwise.
    budget = table1["max_trials"] if table1 else plan.table1_max_trials
    grid = truth["grid"] if truth else plan.truth_grid
    lines = [
        "# Results: the paper's Section III, regenerated",
        "",
        "Generated by `graspbo experiment` from the files in "
        f"`{Path(os.path.relpath(out, doc_dir)).as_posix()}/`; do not edit by hand. Paper: "
        "Veiga and Bernardino, *Active Tactile Exploration for Grasping* (ICRA 2013 workshop).",
        "",
        *_section_summary(table1, random, peers, robust),
        *_section_commands(_load(out, "timing.json")),
        *_section_differences(budget, truth),
        *_section_definitions(grid, truth),
        *_section_truth(truth, link),
        *_section_scan1d(_load(out, "scan1d/scan1d.json"), link),
        *_section_table1(table1),
        *_section_random(random, link),
        *_section_peers(peers, link),
        "## 6. Grasps under pose noise: unscented BO (beyond the paper)",
        "",
        robust_section(robust, link) if robust else "Not run yet (`graspbo experiment robust`).",
        "",
        *_section_left_out(budget),
    ]
    return "\n".join(lines).rstrip() + "\n"


def write_report(out: Path, doc: Path, plan: Plan) -> None:
    doc.parent.mkdir(parents=True, exist_ok=True)
    doc.write_text(render_report(out, doc, plan))
