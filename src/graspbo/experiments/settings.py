"""What each experiment runs, full and ``--quick``, in one place (the report quotes it).

Noise (Table I, BO vs random, peers): the executed palm pose is the commanded one moved by
N(0, 2 mm) per axis and turned by a rotation vector N(0, 0.02 rad) per axis, and the
measured quality gets N(0, 0.01) added (quality spans about -3 .. +0.35, force closure
0 .. +0.35). Trial k of seed s draws its noise from seed ``s * 1_000_003 + k``, as the
distributed service does, so every method sees the same noise sequence.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from graspbo_common.hands import DEFAULT_HAND
from graspbo_common.objects import OBJECT_NAMES

__all__ = ["FULL", "NOISE", "QUICK", "Noise", "Plan", "noise_seed", "plan_for"]


@dataclass(frozen=True)
class Noise:
    position_m: float = 0.002
    rotation_rad: float = 0.02
    output: float = 0.01


NOISE = Noise()


def noise_seed(seed: int, trial: int) -> int:
    """The noise seed of one trial: the distributed service's rule."""
    return seed * 1_000_003 + trial


@dataclass(frozen=True)
class Plan:
    """Sizes of every experiment."""

    truth_grid: int  # per axis of the 2-D noise-free scan
    scan1d_grid: int  # the 1-D noise-free reference curve
    scan1d_max_trials: int  # 1-D BO budget (the EI stop rule normally ends it first)
    table1_seeds: int
    table1_max_trials: int  # budget cap of a Table I run (the stop rule normally ends it)
    table1_workers: int  # worker processes per run (the brief: 2)
    table1_parallel_runs: int  # `graspbo run` processes at once
    curve_trials: int  # trials of every BO vs random / peer run (the paper: 60)
    random_seeds: int  # seeds of BO and of random search
    peer_seeds: tuple[tuple[str, int], ...]  # seeds of each peer (the GP peers are slow)
    processes: int  # in-process runs at once (one simulator each)
    robust_seeds: int  # seeds of each method in the robust experiment
    robust_trials: int  # trials of every robust-experiment run
    robust_executions: int  # executions that score a reported grasp's robust quality
    robust_map_grid: int  # per axis of the robust scan (each point costs N + 1 closings)
    robust_map_executions: int
    robust_3d_objects: tuple[str, ...]  # objects of the 3-D space
    # What truth and random run on (the paper's set-up unless --hand / --objects say so).
    hand: str = DEFAULT_HAND
    objects: tuple[str, ...] = OBJECT_NAMES

    def peer_seed_count(self, peer: str) -> int:
        return dict(self.peer_seeds)[peer]

    @property
    def paper_setup(self) -> bool:
        """The paper's hand on the paper's seven objects (what every experiment can run)."""
        return self.hand == DEFAULT_HAND and self.objects == OBJECT_NAMES


FULL = Plan(
    truth_grid=101,
    scan1d_grid=281,
    scan1d_max_trials=60,
    table1_seeds=10,
    table1_max_trials=600,
    table1_workers=2,
    table1_parallel_runs=2,
    curve_trials=60,
    random_seeds=20,
    peer_seeds=(("skopt_gp", 20), ("optuna_tpe", 20), ("optuna_gp", 20)),
    processes=2,
    robust_seeds=20,
    robust_trials=60,
    robust_executions=64,
    robust_map_grid=41,
    robust_map_executions=32,
    robust_3d_objects=("sphere", "mug", "star_prism"),
)

QUICK = Plan(
    truth_grid=21,
    scan1d_grid=71,
    scan1d_max_trials=12,
    table1_seeds=1,
    table1_max_trials=12,
    table1_workers=2,
    table1_parallel_runs=2,
    curve_trials=12,
    random_seeds=2,
    peer_seeds=(("skopt_gp", 1), ("optuna_tpe", 2), ("optuna_gp", 1)),
    processes=2,
    robust_seeds=2,
    robust_trials=12,
    robust_executions=8,
    robust_map_grid=9,
    robust_map_executions=4,
    robust_3d_objects=("sphere",),
)


def plan_for(
    quick: bool,
    seeds: int | None = None,
    hand: str = DEFAULT_HAND,
    objects: tuple[str, ...] = OBJECT_NAMES,
) -> Plan:
    """The full or quick plan; ``seeds`` replaces every seed count (peers included); ``hand``
    and ``objects`` what the ground truth and BO vs random run on."""
    plan = replace(QUICK if quick else FULL, hand=hand, objects=tuple(objects))
    if seeds is None:
        return plan
    return replace(
        plan,
        table1_seeds=seeds,
        random_seeds=seeds,
        robust_seeds=seeds,
        peer_seeds=tuple((name, seeds) for name, _ in plan.peer_seeds),
    )
