"""``docs/results.md``, generated from what the experiments wrote under ``results/``.

The report's prose is the template ``report_template.md``; its fragment ``report`` shows the
whole document. The functions here read the experiments' JSON files and compute the values of
its placeholders: numbers, tables and the sentences that depend on the data. A section whose
experiment has not run says so instead of showing numbers.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from graspbo_common.grasping import LEGACY_PHYSICS
from graspbo_common.objects import OBJECT_NAMES

from graspbo.experiments.markdown import (
    Link,
    doc_links,
    fill,
    image,
    millimetres,
    table,
    tally,
    trial_count,
    verdict_text,
)
from graspbo.experiments.report_highdim import highdim_values
from graspbo.experiments.report_holding import holding_values
from graspbo.experiments.report_json import load
from graspbo.experiments.report_robust import robust_summary, robust_values
from graspbo.experiments.searchers import LABELS, PEERS
from graspbo.experiments.settings import NOISE, Plan

__all__ = ["render_report", "write_report"]

PERCENTS = (5, 10, 20)
# The rows of the timing table, in the order the experiments run.
TIMED = ("truth", "scan1d", "table1", "random", "peers", "robust", "all")


def _in_order(objects: dict[str, Any]) -> list[tuple[str, Any]]:
    """Every object's entry, in the objects' order (each must be there)."""
    return [(o, objects[o]) for o in OBJECT_NAMES]


def _percent(share: float, digits: int = 0) -> str:
    return f"{100 * share:.{digits}f} %"


def _mean_sd(stats: dict[str, float], name: str) -> str:
    """``mean ± sd`` of ``name`` (``area`` or ``final``)."""
    return f"{stats[f'{name}_mean']:.3f} ± {stats[f'{name}_sd']:.3f}"


def _section(
    experiment: str,
    data: dict[str, Any] | None,
    values: Callable[[dict[str, Any]], dict[str, str]],
    control: Path | None = None,
) -> str:
    """The fragment of one experiment's section; or, when it has not run, the line that says
    so (and where the kinematic control's is, when ``control`` has it)."""
    if data is not None:
        return fill(experiment, values(data))
    if control is not None and (control / experiment / f"{experiment}.json").exists():
        return fill("pending_dynamic", {"experiment": experiment})
    return fill("not_run", {"experiment": experiment})


def _holding(out: Path, physics: str) -> str:
    """Section 8 closes every grasp both ways: the kinematic control's folder points to the
    default report's, where it is."""
    data = load(out, "holding/holding.json")
    if data is None and physics == "kinematic" and (out.parent / "holding").is_dir():
        return fill("holding_elsewhere", {})
    return _section("holding", data, holding_values)


def _provenance(timing: dict[str, Any]) -> str:
    """The commit an experiment ran at, and the files of common/, services/ or assets/ that
    other people had edited on top of it at the start (the checkout is shared)."""
    modified = timing.get("modified") or []
    names = ", ".join(f"`{Path(m).name}`" for m in modified)
    return f"{timing.get('commit') or '?'}" + (f" ({names})" if names else "")


def _timing(timing: dict[str, Any] | None) -> str:
    """Where and how long each experiment ran, from ``timing.json``."""
    if not timing:
        return ""
    cpus = sorted({t["cpus"] for t in timing.values() if t.get("cpus")})
    models = sorted({t["cpu_model"] for t in timing.values() if t.get("cpu_model")})
    machine = " / ".join(str(c) for c in cpus) + " cores" if cpus else "the machine"
    if models:
        machine += ", " + " / ".join(models)
    rows = [
        [
            name,
            f"{t['seconds'] / 60:.1f} min",
            f"{t.get('cpu_seconds', 0) / 60:.1f} min",
            f"{t.get('load_average_1min', float('nan')):.1f}",
            "quick" if t["quick"] else "full",
            _provenance(t),
        ]
        for name in TIMED
        if (t := timing.get(name)) is not None
    ]
    headers = ["experiment", "wall", "CPU", "load average", "mode", "commit (files edited on top)"]
    return fill("timing", {"machine": machine, "table": table(headers, rows)})


def _grasper(physics: str) -> dict[str, str]:
    """The lines that say which grasper made the results (and where the other one's are)."""
    return {
        "grasper_line": fill(f"grasper_line_{physics}", {}),
        "grasper_bullet": fill(f"grasper_bullet_{physics}", {}),
        "touching_bullet": fill(f"touching_bullet_{physics}", {}),
    }


def _maximum_notes(truth: dict[str, Any] | None) -> str:
    """What the scans say about where the maximum is (only what the data shows)."""
    if truth is None:
        return ""
    objects = truth["objects"]
    on_palm = [o for o in OBJECT_NAMES if o in objects and objects[o]["argmax"]["distance_m"] == 0]
    if not on_palm:
        return ""
    which = "every object" if len(on_palm) == len(objects) else ", ".join(on_palm)
    ratios = ", ".join(
        f"{o} {100 * objects[o]['max_palm_clear'] / objects[o]['max']:.0f} %" for o in on_palm
    )
    return fill("maximum_notes", {"which": which, "ratios": ratios})


def _non_positive(truth: dict[str, Any] | None) -> str:
    """The sentence that ends the definition of "within p %": where its Q* <= 0 rule applies."""
    if truth is None:
        return ""
    cases = [
        f"{o} ({label})"
        for o, t in truth["objects"].items()
        for key, label in (("max", "Q*"), ("max_palm_clear", "palm-clear maximum"))
        if t[key] <= 0
    ]
    if not cases:
        return " " + fill("non_positive_none", {})
    return " " + fill("non_positive_cases", {"cases": ", ".join(cases)})


def _truth_values(truth: dict[str, Any], link: Link) -> dict[str, str]:
    maxima = [
        [
            o,
            f"{t['max']:.4f}",
            millimetres(t["argmax"]),
            f"{t['max_palm_clear']:.4f}",
            millimetres(t["argmax_palm_clear"]),
            f"{t['min']:.3f}",
            _percent(t["force_closure_fraction"], 1),
            f"[png]({link(t['png'])})",
        ]
        for o in OBJECT_NAMES
        if (t := truth["objects"].get(o)) is not None
    ]
    headers = [
        "object",
        "Q*",
        "at (distance, offset)",
        "max with the palm clear",
        "at",
        "min",
        "force closure",
        "scan",
    ]
    return {
        "grid": str(truth["grid"]),
        "command": truth["command"],
        "maxima": table(headers, maxima),
        "shares": _truth_shares(truth),
    }


def _truth_shares(truth: dict[str, Any]) -> str:
    """What share of each map is force closure, no contact, in collision, near Q*, how wide
    Q* is, and (where it was scanned) what the approach procedure gives."""
    present = [(o, truth["objects"][o]) for o in OBJECT_NAMES if o in truth["objects"]]
    approach = any(t.get("approach") for _, t in present)
    rows = []
    for o, t in present:
        ratio = t.get("max_neighbour_median_ratio")
        row = [
            o,
            _percent(t["force_closure_fraction"], 1),
            _percent(t["no_contact_fraction"], 1),
            _percent(t["collision_fraction"], 2),
            _percent(t["within_5_fraction"], 2),
            _percent(t["within_20_fraction"], 2),
            "—" if ratio is None else f"{ratio:.2f}",
            _percent(t.get("failed_fraction", 0.0), 1),
        ]
        if approach:
            a = t.get("approach")
            row += (
                ["—"] * 3
                if a is None
                else [
                    _percent(a["collision_fraction"], 2),
                    _percent(a["force_closure_fraction"], 1),
                    f"{a['max']:.4f}",
                ]
            )
        rows.append(row)
    headers = [
        "object",
        "force closure",
        "no contact",
        "start in collision",
        "within 5 % of Q*",
        "within 20 % of Q*",
        "Q*'s neighbours / Q*",
        "failed closings",
    ]
    if approach:
        headers += ["approach: collision", "approach: force closure", "approach: Q*"]
    return table(headers, rows)


def _scan1d_values(scan1d: dict[str, Any], link: Link) -> dict[str, str]:
    cases = scan1d["cases"].values()
    rows = [
        [
            c["title"],
            f"{c['start_m'] * 1000:.1f} mm ({c['start_contacts']} contacts)",
            f"{c['start_quality']:.3f}",
            f"{c['stopped_by']}",
            f"{c['trials']}",
            f"{c['best_quality']:.4f} at {c['best_m'] * 1000:.2f} mm",
            f"{c['scan_max']:.4f} at {c['scan_argmax_m'] * 1000:.1f} mm",
        ]
        for c in cases
    ]
    headers = [
        "case",
        "start",
        "start quality",
        "stopped by",
        "trials",
        "best found",
        "scan max (grid)",
    ]
    return {
        "command": scan1d["command"],
        "cases": table(headers, rows),
        "figures": "\n\n".join(image(c["title"], link(c["png"])) for c in cases),
    }


def _table1_values(table1: dict[str, Any]) -> dict[str, str]:
    objects = table1["objects"]
    budget = table1["max_trials"]
    rows = [
        [
            o,
            trial_count(r["trials"], budget),
            f"{r['stopped_by_ei']}/{r['trials']['runs']}",
            *(trial_count(r[f"t{p}"], None) for p in PERCENTS),
            *(f"{r['paper'][key]}" for key in ("trials", "t5", "t10", "t20")),
        ]
        for o, r in _in_order(objects)
    ]
    headers = [
        "object",
        "total (ours)",
        "stopped by EI",
        *(f"{p} %" for p in PERCENTS),
        "paper total",
        *(f"paper {p} %" for p in PERCENTS),
    ]
    return {
        "seeds": str(table1["seeds"]),
        "workers": str(table1["workers"]),
        "parallel_runs": str(table1["parallel_runs"]),
        "budget": str(budget),
        "run_command": table1["run_command_example"],
        "command": table1["command"],
        "against_maximum": table(headers, rows),
        **_early_stops(objects),
        "face_shares": ", ".join(
            f"{o} {_percent(objects[o]['boundary_share_first_20'])}" for o in OBJECT_NAMES
        ),
        "against_palm_clear": _table1_palm_clear(objects),
    }


def _table1_palm_clear(objects: dict[str, Any]) -> str:
    """Table I's trials to 5/10/20 % of the best grasp with the palm clear."""
    rows = [
        [
            o,
            f"{objects[o]['max_palm_clear']:.4f}",
            *(trial_count(objects[o][f"clear_t{p}"], None) for p in PERCENTS),
        ]
        for o in OBJECT_NAMES
    ]
    return table(["object", "max with the palm clear", *(f"{p} %" for p in PERCENTS)], rows)


def _median(values: list[float]) -> float:
    ordered = sorted(values)
    return ordered[len(ordered) // 2]


def _early_stops(objects: dict[str, Any]) -> dict[str, str]:
    """How many runs EI stopped within 10 trials, and what the GP looked like then."""
    early = [h for r in objects.values() for h in r["early_stop_hyperparameters"]]
    values = {
        "runs": str(sum(r["trials"]["runs"] for r in objects.values())),
        "at_budget": str(sum(r["trials"]["runs"] - r["stopped_by_ei"] for r in objects.values())),
        "early": str(len(early)),
        "degenerate_fits": "",
        "noisy_stops": "",
    }
    if all("degenerate_fits" in r for r in objects.values()):
        fits = sum(r["degenerate_fits"] for r in objects.values())
        values["degenerate_fits"] = " " + fill("table1_degenerate_fits", {"fits": str(fits)})
    noisy = [h for h in early if h["noise_variance"] is not None and h["noise_variance"] > 0.5]
    if noisy:
        medians = {
            key: f"{_median([h[key] for h in noisy]):.2g}"
            for key in ("noise_variance", "signal_variance", "lengthscale")
        }
        stops = {"noisy": str(len(noisy)), "early": str(len(early)), **medians}
        values["noisy_stops"] = " " + fill("table1_noisy_stops", stops)
    return values


def _random_values(random: dict[str, Any], link: Link) -> dict[str, str]:
    n = random["trials"]
    objects = random["objects"]
    rows = [
        [
            o,
            _mean_sd(r["bo"], "area"),
            _mean_sd(r["random"], "area"),
            verdict_text(r["bo_vs_random"]),
            _mean_sd(r["bo"], "final"),
            _mean_sd(r["random"], "final"),
            verdict_text(r["bo_vs_random"]["final"]),
        ]
        for o, r in _in_order(objects)
    ]
    headers = [
        "object",
        "BO: area",
        "random: area",
        "BO vs random (area)",
        f"BO at trial {n}",
        f"random at trial {n}",
        f"BO vs random (trial {n})",
    ]
    verdicts = [objects[o]["bo_vs_random"] for o in OBJECT_NAMES]
    figures = [key for key in ("fig10", "fig11", "fig12") if key in random["figures"]]
    return {
        "trials": str(n),
        "seeds": str(random["seeds"]),
        "command": random["command"],
        "figure": link(random["figures"]["all"]),
        "areas": table(headers, rows),
        "by_area": tally(verdicts),
        "by_final": tally([v["final"] for v in verdicts]),
        "posterior_mean": _random_posterior_mean(random),
        "reach": _random_reach_table(random),
        "figures": "\n\n".join(image(key, link(random["figures"][key])) for key in figures),
    }


def _random_posterior_mean(random: dict[str, Any]) -> str:
    """The same BO runs, scored by the grasp the posterior-mean rule would have reported."""
    objects = random["objects"]
    if any("bo_posterior_mean" not in objects[o] for o in OBJECT_NAMES):
        return ""
    n = random["trials"]
    rows = [
        [
            o,
            _mean_sd(r["bo_posterior_mean"], "area"),
            verdict_text(r["bo_posterior_mean_vs_random"]),
            _mean_sd(r["bo_posterior_mean"], "final"),
            _mean_sd(r["bo"], "final"),
            verdict_text(r["bo_posterior_mean_vs_observed"]),
        ]
        for o, r in _in_order(objects)
    ]
    headers = [
        "object",
        "posterior mean: area",
        "vs random (area)",
        f"posterior mean at trial {n}",
        f"best observation at trial {n}",
        "vs best observation (area)",
    ]
    against = tally([objects[o]["bo_posterior_mean_vs_random"] for o in OBJECT_NAMES])
    values = {"trials": str(n), "table": table(headers, rows), "by_area": against}
    return fill("random_posterior_mean", values)


def _random_reach_table(random: dict[str, Any]) -> str:
    """Trials to 5 % of the palm-clear best and of Q*, and the share of trials on a face."""
    n = random["trials"]
    rows = []
    for o in OBJECT_NAMES:
        r = random["objects"][o]
        b, x, share = r["bo"], r["random"], r["boundary_share"]
        near = r.get("near_face_share")
        bo_near = f" ({_percent(near['bo'])})" if near else ""
        random_near = f" ({_percent(near['random'])})" if near else ""
        rows.append(
            [
                o,
                trial_count(b["clear_t5"], n),
                trial_count(x["clear_t5"], n),
                trial_count(b["t5"], n),
                trial_count(x["t5"], n),
                _percent(share["bo"]) + bo_near,
                _percent(share["random"]) + random_near,
            ]
        )
    headers = [
        "object",
        "BO: palm clear",
        "random: palm clear",
        "BO: Q*",
        "random: Q*",
        "BO on a face",
        "random on a face",
    ]
    return table(headers, rows)


def _run_seconds(peers: dict[str, Any], ran: list[str]) -> str:
    parts = []
    for p in ran:
        seconds = [peers["objects"][o][p]["run_seconds"] for o in OBJECT_NAMES]
        parts.append(f"{LABELS[p]} {sum(seconds) / len(seconds):.1f}")
    return ", ".join(parts)


def _peers_values(peers: dict[str, Any], link: Link) -> dict[str, str]:
    ran = [p for p in PEERS if peers["status"][p] == "ran"]
    not_run = [
        fill("peer_not_run", {"peer": LABELS[p], "status": peers["status"][p]})
        for p in PEERS
        if p not in ran
    ]
    return {
        "trials": str(peers["trials"]),
        "seeds": ", ".join(f"{LABELS[p]} {peers['seeds'][p]}" for p in PEERS),
        "run_seconds": _run_seconds(peers, ran),
        "bo_curves": peers["bo_curves"],
        "command": peers["command"],
        "not_run": "\n".join(not_run),
        "results": _peers_results(peers, ran, link) if ran else "",
    }


def _peers_results(peers: dict[str, Any], ran: list[str], link: Link) -> str:
    """The figure, the areas and verdicts, and the reach tables of the peers that ran."""
    n = peers["trials"]
    rows = []
    for o in OBJECT_NAMES:
        r = peers["objects"][o]
        cells = [
            f"{_mean_sd(r[p], 'area')}; BO {verdict_text(r[p]['bo_vs_peer'])}"
            f", at trial {n} {verdict_text(r[p]['bo_vs_peer']['final'])}"
            for p in ran
        ]
        rows.append([o, _mean_sd(r["bo"], "area"), *cells])
    verdicts = []
    for p in ran:
        against = [peers["objects"][o][p]["bo_vs_peer"] for o in OBJECT_NAMES]
        values = {
            "peer": LABELS[p],
            "by_area": tally(against),
            "by_final": tally([v["final"] for v in against]),
        }
        verdicts.append(fill("peer_verdict", values))
    values = {
        "figure": link(peers["figure"]),
        "trials": str(n),
        "areas": table(["object", "BO", *(LABELS[p] for p in ran)], rows),
        "verdicts": "\n".join(verdicts),
        **_peer_reach_tables(peers, ran),
    }
    return fill("peers_results", values)


def _peer_reach_tables(peers: dict[str, Any], ran: list[str]) -> dict[str, str]:
    """Trials to within 5 % (palm clear, Q*) and the share of trials on a face, per method."""
    n = peers["trials"]
    reach, shares = [], []
    for o in OBJECT_NAMES:
        r = peers["objects"][o]
        cells = [
            f"{trial_count(r[m]['clear_t5'], n)} / {trial_count(r[m]['t5'], n)}"
            for m in ("bo", *ran)
        ]
        reach.append([o, *cells])
        on_a_face = [r["bo_boundary_share"], *(r[p]["boundary_share"] for p in ran)]
        shares.append([o, *(_percent(v) for v in on_a_face)])
    bo_seeds = peers["objects"][OBJECT_NAMES[0]]["bo"]["seeds"]
    reach_headers = [
        "object",
        f"BO ({bo_seeds})",
        *(f"{LABELS[p]} ({peers['seeds'][p]})" for p in ran),
    ]
    return {
        "reach": table(reach_headers, reach),
        "face_shares": table(["object", "BO", *(LABELS[p] for p in ran)], shares),
    }


def _summary(
    table1: dict[str, Any] | None,
    random: dict[str, Any] | None,
    peers: dict[str, Any] | None,
    robust: dict[str, Any] | None,
) -> str:
    """The summary's bullets, one or more per experiment that has run; none, no summary."""
    bullets = []
    if table1 is not None:
        bullets.append(_summary_table1(table1))
    if random is not None:
        verdicts = [random["objects"][o]["bo_vs_random"] for o in OBJECT_NAMES]
        values = {
            "trials": str(random["trials"]),
            "seeds": str(random["seeds"]),
            "by_area": tally(verdicts),
            "by_final": tally([v["final"] for v in verdicts]),
        }
        bullets.append(fill("summary_random", values))
    if peers is not None:
        bullets += _summary_peers(peers)
    if robust is not None:
        bullets += robust_summary(robust)
    return fill("summary", {"bullets": "\n".join(bullets)}) if bullets else ""


def _summary_table1(table1: dict[str, Any]) -> str:
    objects = table1["objects"].values()
    values = {
        "runs": str(sum(r["trials"]["runs"] for r in objects)),
        "budget": str(table1["max_trials"]),
        "q5": str(sum(r["t5"]["reached"] for r in objects)),
        "c5": str(sum(r["clear_t5"]["reached"] for r in objects)),
        "early": str(sum(len(r["early_stop_hyperparameters"]) for r in objects)),
    }
    return fill("summary_table1", values)


def _summary_peers(peers: dict[str, Any]) -> list[str]:
    bullets = []
    for p in PEERS:
        if peers["status"][p] != "ran":
            values = {"peer": LABELS[p], "status": peers["status"][p]}
            bullets.append(fill("summary_peer_not_run", values))
            continue
        verdicts = [peers["objects"][o][p]["bo_vs_peer"] for o in OBJECT_NAMES]
        values = {
            "peer": LABELS[p],
            "seeds": str(peers["seeds"][p]),
            "by_area": tally(verdicts),
            "trials": str(peers["trials"]),
            "by_final": tally([v["final"] for v in verdicts]),
        }
        bullets.append(fill("summary_peer", values))
    return bullets


def render_report(out: Path, doc: Path, plan: Plan) -> str:
    link = doc_links(out, doc)
    truth = load(out, "truth/truth.json")
    table1 = load(out, "table1/table1.json")
    random = load(out, "random/random.json")
    peers = load(out, "peers/peers.json")
    robust = load(out, "robust/robust.json")
    highdim = load(out, "highdim/highdim.json")
    # What the results were made with, where they say it; the plan otherwise.
    budget = table1["max_trials"] if table1 else plan.table1_max_trials
    grid = truth["grid"] if truth else plan.truth_grid
    physics = truth.get("physics", LEGACY_PHYSICS) if truth else plan.physics
    # The default grasper's folder keeps the kinematic control's results in kinematic/.
    control = out / "kinematic" if physics == "dynamic" else None
    values = {
        "results_dir": link("."),
        **_grasper(physics),
        "summary": _summary(table1, random, peers, robust),
        "timing": _timing(load(out, "timing.json")),
        "maximum_notes": _maximum_notes(truth),
        "budget": str(budget),
        "noise_position_mm": f"{NOISE.position_m * 1000:g}",
        "noise_rotation_rad": f"{NOISE.rotation_rad:g}",
        "noise_output": f"{NOISE.output:g}",
        "grid": str(grid),
        "non_positive": _non_positive(truth),
        "truth": _section("truth", truth, lambda t: _truth_values(t, link), control),
        "scan1d": _section(
            "scan1d", load(out, "scan1d/scan1d.json"), lambda s: _scan1d_values(s, link), control
        ),
        "table1": _section("table1", table1, _table1_values, control),
        "random": _section("random", random, lambda r: _random_values(r, link), control),
        "peers": _section("peers", peers, lambda p: _peers_values(p, link), control),
        "robust": _section("robust", robust, lambda r: robust_values(r, link), control),
        "highdim": _section("highdim", highdim, lambda h: highdim_values(h, link), control),
        "holding": _holding(out, physics),
    }
    return fill("report", values) + "\n"


def write_report(out: Path, doc: Path, plan: Plan) -> None:
    doc.parent.mkdir(parents=True, exist_ok=True)
    doc.write_text(render_report(out, doc, plan))
