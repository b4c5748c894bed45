"""Simple regret of BO configurations side by side on the synthetic objectives.

Used to pick the defaults of BOConfig by measurement (docs/optimizer.md says which).

    uv run python bench/compare_configs.py --seeds 10 --trials 40
"""

from __future__ import annotations

import argparse
import statistics
import time

from graspbo_common.synthetic import SYNTHETIC
from graspbo_optimizer.loop import run_sequential
from graspbo_optimizer.optimizer import BOConfig, Optimizer

CONFIGS: dict[str, tuple[str, BOConfig]] = {
    "random": ("random", BOConfig()),
    "bo xi=paper": ("bo", BOConfig(xi_mode="paper", stop_ei=0.0)),
    "bo xi=per_point": ("bo", BOConfig(xi_mode="per_point", stop_ei=0.0)),
    "bo xi=0.01": ("bo", BOConfig(xi_mode="fixed", xi_fixed=0.01, stop_ei=0.0)),
    "bo xi=per_point sobol5": (
        "bo",
        BOConfig(xi_mode="per_point", stop_ei=0.0, n_initial=5, initial_design="sobol"),
    ),
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--trials", type=int, default=40)
    parser.add_argument("--objectives", default="branin,six_hump_camel,hartmann3,hartmann6")
    parser.add_argument("--configs", default=",".join(CONFIGS))
    args = parser.parse_args()
    names = args.configs.split(",")
    print(f"median simple regret after {args.trials} trials over {args.seeds} seeds")
    print(f"{'objective':16s}" + "".join(f"{n:>24s}" for n in names))
    for obj_name in args.objectives.split(","):
        objective = SYNTHETIC[obj_name]
        row = []
        for name in names:
            strategy, config = CONFIGS[name]
            regrets = []
            t = time.perf_counter()
            for seed in range(args.seeds):
                opt = Optimizer(objective.space, strategy, seed, config)  # type: ignore[arg-type]
                result = run_sequential(objective, opt, args.trials)
                assert result.best is not None and result.best.value is not None
                assert objective.optimum is not None
                regrets.append(objective.optimum - result.best.value)
            row.append(f"{statistics.median(regrets):.2e} ({time.perf_counter() - t:.0f}s)")
        print(f"{obj_name:16s}" + "".join(f"{c:>24s}" for c in row), flush=True)


if __name__ == "__main__":
    main()
