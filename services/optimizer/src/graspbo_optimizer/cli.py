"""``graspbo optimize``: Bayesian optimisation of a synthetic or user objective, in-process."""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Any

from graspbo_common.cli_types import (
    SEED,
    TIMEOUT_S,
    TRIALS,
    FloatRange,
)
from graspbo_common.errors import GraspboError


def add_bo_arguments(parser: argparse.ArgumentParser) -> None:
    """The optimiser's options, shared by every command that runs an optimiser."""
    g = parser.add_argument_group("optimiser")
    for add in (
        _strategy_arguments,
        _design_arguments,
        _model_arguments,
        _prior_arguments,
        _stop_arguments,
    ):
        add(g)


def _strategy_arguments(g: Any) -> None:
    """The strategy and, for UBO, its input noise, kappa and alpha."""
    g.add_argument(
        "--strategy",
        choices=["bo", "ubo", "random"],
        default="bo",
        help="bo: the paper's GP-EI; ubo: unscented BO, safe under input noise; random",
    )
    g.add_argument(
        "--input-noise",
        default=None,
        metavar="SD,...",
        help="ubo: the input noise, one standard deviation per parameter in its units "
        "(grasp runs default to their pose noise)",
    )
    g.add_argument(
        "--ubo-kappa",
        type=UBO_KAPPA,
        default=None,
        help=UBO_KAPPA.help("ubo: kappa (default 3 - d)"),
    )
    g.add_argument(
        "--ubo-alpha",
        type=UBO_ALPHA,
        default=None,
        help=UBO_ALPHA.help("ubo: weight of EI's spread (default 0)"),
    )


UBO_ALPHA = FloatRange(0.0, 1.0)
# In signal standard deviations, as --xi: above 1000 no EI ever reaches it.
STOP_EI = FloatRange(0.0, 1000.0)
# Sigma points lie sqrt(d + kappa) standard deviations out: beyond 100 they are ten sd away.
UBO_KAPPA = FloatRange(-100.0, 100.0)
# In the unit box a length scale of 1000 is a kernel flat to 1e-6 over the box; the noise
# variance is in units of the signal's (standardised): 1000 drowns any signal.
LENGTHSCALE = FloatRange(0.0, 1000.0, low_open=True)
NOISE_VARIANCE = FloatRange(0.0, 1000.0, low_open=True)
# A log-normal prior's median (unit box or standardised units) and its sd in log space.
PRIOR_MEDIAN_MAX = 1000.0
PRIOR_SD_MAX = 100.0
# EI's margin is in the standardised units of the objective: a margin of 1e3 signal standard
# deviations already asks for an improvement nothing can give.
XI_FIXED = FloatRange(0.0, 1000.0)


def xi_option(text: str) -> str | float:
    """``paper``, ``per_point`` or a fixed margin in :data:`XI_FIXED`."""
    if text in ("paper", "per_point"):
        return text
    try:
        return XI_FIXED(text)
    except argparse.ArgumentTypeError:
        raise argparse.ArgumentTypeError(
            f"expected paper, per_point or {XI_FIXED.expected()}, got {text!r}"
        ) from None


def _design_arguments(g: Any) -> None:
    """The seed, the EI margin and the initial design."""
    g.add_argument(
        "--seed",
        type=SEED,
        default=0,
        help="seed of every random choice (default 0; 0 to 2^32 - 1)",
    )
    g.add_argument(
        "--xi",
        type=xi_option,
        default=None,
        help="EI margin: 'paper' (F^T K^-1 F / 100, eq. 19), 'per_point' (the same / n) "
        f"or a fixed number in {XI_FIXED.describe()} (default: the BOConfig default)",
    )
    g.add_argument("--n-initial", type=TRIALS, default=None, help="trials before the GP is used")
    g.add_argument(
        "--initial-design",
        choices=["random", "center", "sobol"],
        default=None,
        help="where the --n-initial first trials go (default sobol; the paper: one random)",
    )


def _model_arguments(g: Any) -> None:
    """The GP: its length scales, hyperparameters and their priors, the reported grasp."""
    lengthscales = g.add_mutually_exclusive_group()
    lengthscales.add_argument(
        "--ard",
        action="store_true",
        help="one length scale per parameter (default: in spaces of up to 3 parameters)",
    )
    lengthscales.add_argument(
        "--isotropic",
        action="store_true",
        help="one length scale for all parameters, as the paper (default above 3 parameters)",
    )
    g.add_argument(
        "--fixed-hyperparameters",
        action="store_true",
        help="never fit the GP's hyperparameters; use --lengthscale, --noise-variance",
    )
    g.add_argument(
        "--lengthscale",
        type=LENGTHSCALE,
        default=None,
        help=LENGTHSCALE.help("the kernel's length scale in the unit box"),
    )
    g.add_argument(
        "--noise-variance",
        type=NOISE_VARIANCE,
        default=None,
        help=NOISE_VARIANCE.help("the observation noise variance, standardised units"),
    )
    g.add_argument(
        "--refit-every",
        type=TRIALS,
        default=None,
        help="trials between hyperparameter fits after the first 30 (default 5)",
    )
    g.add_argument(
        "--hyperprior",
        choices=["none", "botorch", "noise"],
        default=None,
        help="priors on the GP hyperparameters (MAP); none = maximum likelihood",
    )
    g.add_argument(
        "--incumbent",
        choices=["observed", "posterior_mean"],
        default=None,
        help="the grasp a run reports: the best observation (default) or the observed point "
        "with the best GP posterior mean",
    )
    g.add_argument(
        "--failure-model",
        choices=["pessimistic", "constrained", "none"],
        default=None,
        help="where trials fail, learnt by a GP classifier: EI x P(feasible) (constrained), "
        "also believing the worst value at failed points (pessimistic, the default), or not "
        "at all, only avoiding the failed points (none)",
    )


def _prior_arguments(g: Any) -> None:
    """Log-normal priors replacing the named hyperprior's terms."""
    g.add_argument(
        "--lengthscale-prior",
        default=None,
        metavar="MEDIAN,SD",
        help="log-normal length-scale prior (unit box) in place of the named one",
    )
    g.add_argument(
        "--noise-prior",
        default=None,
        metavar="MEDIAN,SD",
        help="log-normal noise-variance prior (standardised units) in place of the named one",
    )


def _stop_arguments(g: Any) -> None:
    """When the run stops, and how DIRECT maximises EI."""
    g.add_argument(
        "--stop-ei",
        type=STOP_EI,
        default=None,
        help=STOP_EI.help("stop when max EI < this x signal sd"),
    )
    g.add_argument(
        "--direct",
        choices=["batch", "scipy"],
        default=None,
        help="DIRECT's implementation: graspbo's batched one (default) or SciPy's",
    )
    g.add_argument(
        "--stop-rule",
        choices=["paper", "robust"],
        default=None,
        help="paper: stop when EI is spent; robust: spent on --stop-patience asks in a row, "
        "after 5 x d trials, never on a degenerate fit",
    )
    g.add_argument(
        "--stop-patience",
        type=TRIALS,
        default=None,
        metavar="K",
        help="robust stop rule: asks in a row with EI spent before stopping (default 3)",
    )


def bo_config_from(args: argparse.Namespace) -> Any:
    from graspbo_optimizer.optimizer import BOConfig

    return BOConfig(**bo_changes(args))


def bo_changes(args: argparse.Namespace) -> dict[str, Any]:
    """The BOConfig fields the command line sets (the rest keep their defaults)."""
    changes: dict[str, Any] = {}
    if args.xi is not None:
        if isinstance(args.xi, str):
            changes["xi_mode"] = args.xi
        else:
            changes["xi_fixed"] = float(args.xi)
            changes["xi_mode"] = "fixed"
    for arg, key in [
        ("n_initial", "n_initial"),
        ("initial_design", "initial_design"),
        ("lengthscale", "lengthscale"),
        ("noise_variance", "noise_variance"),
        ("refit_every", "refit_every"),
        ("stop_ei", "stop_ei"),
        ("direct", "direct"),
        ("stop_rule", "stop_rule"),
        ("stop_patience", "stop_patience"),
        ("hyperprior", "hyperprior"),
        ("incumbent", "incumbent"),
        ("failure_model", "failure_model"),
    ]:
        if getattr(args, arg) is not None:
            changes[key] = getattr(args, arg)
    if getattr(args, "input_noise", None) is not None:
        changes["input_noise"] = _input_noise(args.input_noise)
    if getattr(args, "ubo_kappa", None) is not None:
        changes["ubo_kappa"] = args.ubo_kappa
    if getattr(args, "ubo_alpha", None) is not None:
        changes["ubo_alpha"] = args.ubo_alpha
    for arg, key in [("lengthscale_prior", "lengthscale_prior"), ("noise_prior", "noise_prior")]:
        if getattr(args, arg) is not None:
            changes[key] = _prior_term(f"--{arg.replace('_', '-')}", getattr(args, arg))
    if args.ard:
        changes["ard"] = True
    if args.isotropic:
        changes["ard"] = False
    if args.fixed_hyperparameters:
        changes["fit_hyperparameters"] = False
    return changes


def _input_noise(text: str) -> tuple[float, ...]:
    try:
        values = tuple(float(p) for p in text.split(","))
    except ValueError:
        raise GraspboError(
            f"--input-noise {text!r}: expected SD,... (one standard deviation per parameter)"
        ) from None
    if not all(math.isfinite(v) and v >= 0 for v in values):
        raise GraspboError(f"--input-noise {text!r}: standard deviations must be finite and >= 0")
    return values


def _prior_term(flag: str, text: str) -> tuple[float, float]:
    parts = text.split(",")
    try:
        median, sd = (float(p) for p in parts)
    except ValueError:
        raise GraspboError(
            f"{flag} {text!r}: expected MEDIAN,SD, two positive numbers (e.g. 0.3,1.0)"
        ) from None
    if not all(math.isfinite(v) and v > 0 for v in (median, sd)):
        raise GraspboError(f"{flag} {text!r}: MEDIAN and SD must be finite and > 0")
    if median > PRIOR_MEDIAN_MAX or sd > PRIOR_SD_MAX:
        raise GraspboError(
            f"{flag} {text!r}: expected MEDIAN in (0, {PRIOR_MEDIAN_MAX:g}] and SD in "
            f"(0, {PRIOR_SD_MAX:g}]"
        )
    return median, sd


def register(sub: Any) -> None:
    p = sub.add_parser(
        "optimize",
        help="optimise a synthetic or user objective in this process",
        description="Bayesian optimisation (GP Matérn-3/2 + EI + DIRECT) of an objective, "
        "in-process. Objectives: branin, six_hump_camel, hartmann3, hartmann6, or "
        "package.module:function taking a dict of parameters and returning a float.",
    )
    p.add_argument("--objective", required=True, help="built-in name or package.module:function")
    p.add_argument("--space", default=None, help="TOML file with the parameter space")
    p.add_argument(
        "--trials",
        type=TRIALS,
        default=40,
        help="trial budget (default 40; at most 10^6; --max-trials is the same option)",
    )
    p.add_argument("--max-trials", dest="trials", type=TRIALS, default=40, help=argparse.SUPPRESS)
    p.add_argument(
        "--trial-timeout",
        type=TIMEOUT_S,
        default=60.0,
        metavar="S",
        help=TIMEOUT_S.help(
            "seconds the objective has per trial; a trial past it fails (default 60)"
        ),
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    add_bo_arguments(p)
    p.set_defaults(handler=_optimize)


def _optimize(args: argparse.Namespace) -> int:
    from graspbo_common.objective import load_objective
    from graspbo_common.space import ParameterSpace

    from graspbo_optimizer.loop import run_sequential
    from graspbo_optimizer.optimizer import Optimizer, TrialRecord

    if args.trials < 1:
        raise GraspboError(f"--trials must be >= 1, got {args.trials}")
    space = None if args.space is None else ParameterSpace.from_toml(args.space)
    objective = load_objective(args.objective, space)
    optimizer = Optimizer(objective.space, args.strategy, args.seed, bo_config_from(args))

    def show(record: TrialRecord) -> None:
        if args.json:
            return
        value = f"{record.value:.6g}" if record.value is not None else f"failed: {record.error}"
        params = ", ".join(f"{k}={v:.4g}" for k, v in record.params.items())
        print(f"trial {record.trial:4d}  {value:>12}  {params}", file=sys.stderr)

    result = run_sequential(
        objective, optimizer, args.trials, on_trial=show, trial_timeout_s=args.trial_timeout
    )
    out = result.to_dict(optimizer, objective)
    _print_result(out, args.json)
    if out["n_failed"] == out["n_trials"]:
        first = result.trials[0].error if result.trials else None
        raise GraspboError(f"every trial failed ({out['n_failed']} of them); the first: {first}")
    return 0


def _print_result(out: dict[str, Any], as_json: bool) -> None:
    if as_json:
        json.dump(out, sys.stdout)
        sys.stdout.write("\n")
    else:
        best = out["best"]
        print(f"stopped by {out['stopped_by']} after {out['n_trials']} trials")
        if best is not None:
            params = ", ".join(f"{k}={v:.6g}" for k, v in best["params"].items())
            print(f"best {best['value']:.6g} at trial {best['trial']}: {params}")
        chosen = out["incumbent"]
        if chosen is not None and best is not None and chosen["trial"] != best["trial"]:
            params = ", ".join(f"{k}={v:.6g}" for k, v in chosen["params"].items())
            print(
                f"reported (best {chosen['rule'].replace('_', ' ')}) {chosen['value']:.6g} "
                f"at trial "
                f"{chosen['trial']}: {params}"
            )
