"""What each experiment runs, full and ``--quick``, in one place (the report quotes it).

Noise (Table I, BO vs random, peers): the executed palm pose is the commanded one moved by
N(0, 2 mm) per axis and turned by a rotation vector N(0, 0.02 rad) per axis, and the
measured quality gets N(0, 0.01) added (quality spans about -3 .. +0.35, force closure
0 .. +0.35). Trial k of seed s draws its noise from seed ``s * 1_000_003 + k``, as the
distributed service does, so every method sees the same noise sequence.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from graspbo_common.grasping import DEFAULT_PHYSICS
from graspbo_common.hands import DEFAULT_HAND
from graspbo_common.mesh_object import MeshObject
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
    """Sizes of every experiment; the defaults are the full runs (``FULL``)."""

    truth_grid: int = 101  # per axis of the 2-D noise-free scan
    scan1d_grid: int = 281  # the 1-D noise-free reference curve
    scan1d_max_trials: int = 60  # 1-D BO budget (the EI stop rule normally ends it first)
    table1_seeds: int = 10
    table1_max_trials: int = 600  # budget cap of a Table I run (the stop rule normally ends it)
    table1_workers: int = 2  # worker processes per run (the brief: 2)
    table1_parallel_runs: int = 2  # `graspbo run` processes at once
    curve_trials: int = 60  # trials of every BO vs random / peer run (the paper: 60)
    random_seeds: int = 20  # seeds of BO and of random search
    # Seeds of each peer (the GP peers are slow).
    peer_seeds: tuple[tuple[str, int], ...] = (
        ("skopt_gp", 20),
        ("optuna_tpe", 20),
        ("optuna_gp", 20),
    )
    processes: int = 2  # in-process runs at once (one simulator each)
    robust_seeds: int = 20  # seeds of each method in the robust experiment
    robust_trials: int = 60  # trials of every robust-experiment run
    robust_executions: int = 64  # executions that score a reported grasp's robust quality
    robust_map_grid: int = 41  # per axis of the robust scan (each point costs N + 1 closings)
    robust_map_executions: int = 32
    holding_grid: int = 41  # per axis of the holding maps (experiment holding)
    holding_executions: int = 8  # of the kinematic robust quality there
    robust_3d_objects: tuple[str, ...] = ("sphere", "mug", "star_prism")  # of the 3-D space
    highdim_seeds: int = 20  # seeds of BO and of random search in the 4-D and 6-D spaces
    highdim_trials: int = 100
    # Objects with no symmetry that would make roll, spread or elevation redundant.
    highdim_objects: tuple[str, ...] = ("mug", "cuboid", "star_prism")
    # name -> parameters of each space highdim searches (--dims: one space of the user's).
    highdim_spaces: tuple[tuple[str, tuple[str, ...]], ...] = (
        ("4d", ("distance_m", "offset_m", "roll_rad", "spread_rad")),
        ("6d", ("distance_m", "offset_m", "lateral_m", "elevation_rad", "roll_rad", "spread_rad")),
    )
    # What truth and random run on (the paper's set-up unless --hand / --objects say so).
    hand: str = DEFAULT_HAND
    objects: tuple[str, ...] = OBJECT_NAMES
    # A user's mesh (--object-file) among the objects, by name, with the flags that load it.
    meshes: tuple[tuple[MeshObject, str], ...] = field(default=(), compare=False)
    # The grasper every experiment closes with (--physics): the hand closing on a free object,
    # or the paper's kinematic one, the control (docs/physics.md).
    physics: str = DEFAULT_PHYSICS

    def peer_seed_count(self, peer: str) -> int:
        return dict(self.peer_seeds)[peer]

    def target(self, name: str) -> str | MeshObject:
        """What the simulator grasps for object ``name``: a catalogue name or a user's mesh."""
        return next((mesh for mesh, _ in self.meshes if mesh.name == name), name)

    def object_flags(self, name: str) -> str:
        """The command-line options that name object ``name``."""
        return next((flags for mesh, flags in self.meshes if mesh.name == name), f"--object {name}")

    @property
    def paper_setup(self) -> bool:
        """The paper's hand on the paper's seven objects, with either grasper (what every
        experiment can run)."""
        return self.hand == DEFAULT_HAND and self.objects == OBJECT_NAMES


FULL = Plan()

QUICK = replace(
    FULL,
    truth_grid=11,  # the dynamic closing: 847 closings, not 3087
    scan1d_grid=71,
    scan1d_max_trials=12,
    table1_seeds=1,
    table1_max_trials=12,
    curve_trials=12,
    random_seeds=2,
    peer_seeds=(("skopt_gp", 1), ("optuna_tpe", 2), ("optuna_gp", 1)),
    robust_seeds=1,  # the dynamic closing: 15 runs, not 30
    robust_trials=12,
    robust_executions=4,
    robust_map_grid=5,
    robust_map_executions=2,
    holding_grid=5,
    holding_executions=2,
    robust_3d_objects=("sphere",),
    highdim_seeds=2,
    highdim_trials=12,
    highdim_objects=("mug",),
)


def plan_for(
    quick: bool,
    seeds: int | None = None,
    hand: str = DEFAULT_HAND,
    objects: tuple[str, ...] = OBJECT_NAMES,
    meshes: tuple[tuple[MeshObject, str], ...] = (),
    physics: str = DEFAULT_PHYSICS,
) -> Plan:
    """The full or quick plan; ``seeds`` replaces every seed count (peers included); ``hand``
    and ``objects`` what the ground truth and BO vs random run on (``meshes``: a user's mesh
    among them, with the flags that load it; ``physics`` the grasper they close with)."""
    plan = replace(
        QUICK if quick else FULL,
        hand=hand,
        objects=tuple(objects),
        meshes=meshes,
        physics=physics,
    )
    if seeds is None:
        return plan
    return replace(
        plan,
        table1_seeds=seeds,
        random_seeds=seeds,
        robust_seeds=seeds,
        highdim_seeds=seeds,
        peer_seeds=tuple((name, seeds) for name, _ in plan.peer_seeds),
    )
