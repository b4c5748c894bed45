"""ask() latency of graspbo's optimiser against peers, on the same data, side by side.

    uv run --group bench python bench/bench_optimizer.py            # everything
    uv run python bench/bench_optimizer.py --peers none             # graspbo only
    uv run python bench/bench_optimizer.py --peers none --ubo --sizes 200,500 --dims 2

For n = 50, 100, 200, 500 observations in d = 2 (Branin) and d = 6 (Hartmann-6) it prints:

* graspbo ``ask()`` latency (median, p90) between refits: the GP grows by one row of its
  (inverse) Cholesky factor per trial and DIRECT maximises log-EI with ``500 d``
  evaluations, batched per iteration;
* the hyperparameter refit on its own (marginal likelihood, 3 starts);
* the same ask with ``scipy.optimize.direct`` in place of the batched DIRECT, and the EI each
  found (equal optimum quality is the condition for preferring the faster one);
* Optuna's GPSampler and scikit-optimize's ``Optimizer`` (GP, EI) fed the same n
  observations: the time to take one more observation and propose the next point.

Optuna's GPSampler needs PyTorch; install the CPU wheel with ``bench/install-torch.sh``.
Peers that are not installed are reported as such, not skipped silently.
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from graspbo_common.objective import Objective
from graspbo_common.synthetic import SYNTHETIC
from graspbo_optimizer.optimizer import BOConfig, Optimizer


def percentile(values: list[float], q: float) -> float:
    return float(np.percentile(np.asarray(values), q))


def observations(objective: Objective, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    U = rng.uniform(size=(n + 64, objective.space.dim))
    y = np.array([objective.function(objective.space.from_unit(u)) for u in U])
    return U, y


def primed_optimizer(
    objective: Objective, U: np.ndarray, y: np.ndarray, n: int, direct: str, strategy: str = "bo"
) -> Optimizer:
    # UBO's input noise: 1 % of each parameter's range (2 mm of the grasp distance's 0.11 m).
    noise = tuple(0.01 * (p.high - p.low) for p in objective.space.parameters)
    config = BOConfig(
        stop_ei=0.0,
        refit_every=10**9,
        refit_until=0,
        direct=direct,  # type: ignore[arg-type]
        input_noise=noise if strategy == "ubo" else None,
    )
    opt = Optimizer(objective.space, strategy, 0, config)  # type: ignore[arg-type]
    for u, v in zip(U[:n], y[:n], strict=True):
        opt.add_trial(objective.space.from_unit(u), float(v))
    return opt


def bench_graspbo(
    objective: Objective, n: int, repeats: int, direct: str, strategy: str = "bo"
) -> tuple[list[float], float, list[float]]:
    """Proposal latencies, one refit time, and the EI of each proposal (standardised units).

    Before each timed proposal one more (random) observation is added, so every
    implementation and peer sees the same data: n, n + 1, ..., n + repeats - 1 points.
    """
    U, y = observations(objective, n, seed=n)
    opt = primed_optimizer(objective, U, y, n - 1, direct, strategy)
    t = time.perf_counter()
    opt.config = BOConfig(**{**vars(opt.config), "refit_until": n})
    opt.add_trial(objective.space.from_unit(U[n - 1]), float(y[n - 1]))
    opt.model()  # the refit, once, at n
    refit = time.perf_counter() - t
    opt.config = BOConfig(**{**vars(opt.config), "refit_until": 0})
    latencies, eis = [], []
    for k in range(repeats):
        if k:
            opt.add_trial(objective.space.from_unit(U[n + k - 1]), float(y[n + k - 1]))
        t = time.perf_counter()
        proposal = opt._propose()  # what ask() computes; the trial record is bookkeeping
        latencies.append(time.perf_counter() - t)
        eis.append(proposal.max_ei)
    return latencies, refit, eis


def bench_optuna(objective: Objective, n: int, repeats: int) -> list[float] | str:
    try:
        import optuna
        from optuna.distributions import FloatDistribution
        from optuna.trial import TrialState
    except ImportError as exc:
        return f"not installed ({exc.name})"
    try:
        import torch  # noqa: F401
    except ImportError:
        return "needs torch: bench/install-torch.sh"
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    U, y = observations(objective, n, seed=n)
    dists = {p.name: FloatDistribution(p.low, p.high) for p in objective.space.parameters}
    study = optuna.create_study(direction="maximize", sampler=optuna.samplers.GPSampler(seed=0))

    def add(k: int) -> None:
        study.add_trial(
            optuna.trial.create_trial(
                params=objective.space.from_unit(U[k]), distributions=dists, value=float(y[k])
            )
        )

    for k in range(n):
        add(k)
    latencies = []
    for k in range(repeats):
        if k:
            add(n + k - 1)
        t = time.perf_counter()
        trial = study.ask(dists)
        latencies.append(time.perf_counter() - t)
        study.tell(trial, state=TrialState.FAIL)  # failed trials are not in the GP
    return latencies


def bench_skopt(objective: Objective, n: int, repeats: int) -> list[float] | str:
    try:
        from skopt import Optimizer as SkOptimizer
    except ImportError as exc:
        return f"not installed ({exc.name})"
    U, y = observations(objective, n, seed=n)
    space = objective.space
    dims = [(p.low, p.high) for p in space.parameters]
    sk = SkOptimizer(dims, base_estimator="GP", acq_func="EI", n_initial_points=1, random_state=0)
    X = [list(space.from_unit(u).values()) for u in U[: n - 1]]
    sk.tell(X, [-float(v) for v in y[: n - 1]])
    latencies = []
    for k in range(repeats):
        # skopt refits its GP and optimises EI inside tell(): time tell + ask.
        t = time.perf_counter()
        sk.tell(list(space.from_unit(U[n + k - 1]).values()), -float(y[n + k - 1]))
        sk.ask()
        latencies.append(time.perf_counter() - t)
    return latencies


def fmt(values: list[float] | str) -> str:
    if isinstance(values, str):
        return f"{values:>22s}"
    return f"{statistics.median(values) * 1e3:9.1f} /{percentile(values, 90) * 1e3:9.1f}  "


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawTextHelpFormatter
    )
    parser.add_argument("--sizes", default="50,100,200,500")
    parser.add_argument("--dims", default="2,6")
    parser.add_argument("--repeats", type=int, default=15)
    parser.add_argument("--peers", default="optuna,skopt", help="comma list or 'none'")
    parser.add_argument(
        "--ubo", action="store_true", help="also unscented BO's ask (2d + 1 sigma points)"
    )
    args = parser.parse_args()
    peers = [] if args.peers == "none" else args.peers.split(",")
    objectives = {2: SYNTHETIC["branin"], 6: SYNTHETIC["hartmann6"]}
    runners: dict[str, Callable[[Objective, int, int], Any]] = {
        "optuna": bench_optuna,
        "skopt": bench_skopt,
    }
    header = (
        f"{'d':>2} {'n':>4}  {'graspbo ask ms med/p90':>22}  {'refit ms':>9}  "
        f"{'scipy-DIRECT ms med/p90':>22}  {'EI batch/scipy':>14}"
        + "".join(f"  {p + ' ms med/p90':>22}" for p in peers)
        + "".join(f"  {p + '/graspbo':>14}" for p in peers)
        + (f"  {'ubo ask ms med/p90':>22}  {'ubo/bo':>8}" if args.ubo else "")
    )
    print(header)
    for d in [int(v) for v in args.dims.split(",")]:
        objective = objectives[d]
        for n in [int(v) for v in args.sizes.split(",")]:
            ours, refit, ei_ours = bench_graspbo(objective, n, args.repeats, "batch")
            scipy_lat, _, ei_scipy = bench_graspbo(objective, n, args.repeats, "scipy")
            ratio_ei = (
                statistics.median(
                    a / b for a, b in zip(ei_ours, ei_scipy, strict=True) if a > 0 and b > 0
                )
                if any(a > 0 and b > 0 for a, b in zip(ei_ours, ei_scipy, strict=True))
                else float("nan")
            )
            results = {p: runners[p](objective, n, args.repeats) for p in peers}
            ubo = ""
            if args.ubo:
                ubo_lat, _, _ = bench_graspbo(objective, n, args.repeats, "batch", "ubo")
                ratio = statistics.median(ubo_lat) / statistics.median(ours)
                ubo = f"  {fmt(ubo_lat)}  {ratio:7.2f}x"
            ratios = []
            for p in peers:
                r = results[p]
                ratios.append(
                    f"  {statistics.median(r) / statistics.median(ours):13.1f}x"
                    if not isinstance(r, str)
                    else f"  {'-':>14}"
                )
            print(
                f"{d:>2} {n:>4}  {fmt(ours)}  {refit * 1e3:9.1f}  "
                f"{fmt(scipy_lat)}  {ratio_ei:14.3f}"
                + "".join(f"  {fmt(results[p])}" for p in peers)
                + "".join(ratios)
                + ubo,
                flush=True,
            )


if __name__ == "__main__":
    main()
