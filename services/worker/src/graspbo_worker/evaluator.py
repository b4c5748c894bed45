"""From a trial request to a measured value: the seam where a real robot replaces the simulator.

A worker evaluates whatever objective a request names:

* ``grasp`` — :class:`~graspbo_worker.simulator.GraspSimulator` (PyBullet), built once per
  process on first use and reused for every trial of every run and object; a user's mesh
  comes by its hash from :class:`~graspbo_worker.asset_cache.MeshCache`;
* a synthetic benchmark (``branin``, ...) or ``package.module:function`` — resolved once by
  :func:`graspbo_common.objective.load_objective` and cached, in the space the request
  carries (``objective.space``) if it carries one: a request never names a file to read.

A worker imports and calls a user function only when it was started with ``--allow
package.module:function``: a request is data from the network and must never name arbitrary
code for a worker to run. To put a real robot behind the same protocol, run its control code
as such a function (``graspbo worker --allow my_robot:grasp_quality``), or subclass
:class:`TrialEvaluator` and override :meth:`TrialEvaluator.evaluate_grasp`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from graspbo_common.errors import GraspboError
from graspbo_common.mesh_object import MeshObject
from graspbo_common.objective import Objective, load_objective
from graspbo_common.objective_types import objective_outcome
from graspbo_common.protocol import (
    MAX_EXECUTIONS,
    GraspData,
    ObjectiveSpec,
    ParameterSpec,
    TrialRequest,
)

from graspbo_worker.asset_cache import AssetError, MeshCache

__all__ = ["Evaluation", "RequestError", "TrialEvaluator"]


class RequestError(GraspboError, ValueError):
    """The request cannot be served as asked (unknown objective, bad parameters)."""


@dataclass(frozen=True)
class Evaluation:
    value: float
    seconds: float
    value_noise_free: float | None = None
    diagnostics: dict[str, Any] = field(default_factory=dict)
    grasp: GraspData | None = None
    feasible: bool = True


def _pose_list(pose: dict[str, list[float]]) -> list[float]:
    return [*pose["position"], *pose["quaternion_xyzw"]]


class TrialEvaluator:
    """Evaluates trial requests; stateless with respect to any optimisation."""

    def __init__(
        self,
        assets_dir: Path | None = None,
        mu: float | None = None,
        allowed: frozenset[str] = frozenset(),
        meshes: MeshCache | None = None,
    ) -> None:
        self.allowed = allowed
        self.meshes = meshes if meshes is not None else MeshCache()
        self.assets_dir = assets_dir
        self.mu = mu
        self._simulator: Any = None
        self._objectives: dict[tuple[str, tuple[ParameterSpec, ...] | None], Objective] = {}

    def serves(self) -> tuple[str, ...]:
        """The objectives this evaluator answers, as a worker announces them: the grasp
        simulator, the synthetic benchmarks and every ``--allow`` entry. A robot's subclass
        that serves ``grasp`` only can say so by overriding this."""
        from graspbo_common.synthetic import SYNTHETIC

        return ("grasp", *sorted(SYNTHETIC), *sorted(self.allowed))

    def evaluate(self, request: TrialRequest) -> Evaluation:
        spec = request.objective
        if request.executions:
            return self.evaluate_robustness(spec, request.params, request.executions,
                                            request.noise_seed)  # fmt: skip
        if spec.name == "grasp":
            return self.evaluate_grasp(spec, request.params, request.noise_seed)
        return self.evaluate_function(spec, request.params)

    def evaluate_function(self, spec: ObjectiveSpec, params: dict[str, float]) -> Evaluation:
        from graspbo_common.synthetic import SYNTHETIC

        if spec.name not in SYNTHETIC and spec.name not in self.allowed:
            raise RequestError(
                f"objective {spec.name!r} is not served by this worker: it serves grasp, "
                f"{', '.join(sorted(SYNTHETIC))}"
                + (f", {', '.join(sorted(self.allowed))}" if self.allowed else "")
                + f"; start it with --allow {spec.name} to serve it"
            )
        # Keyed by the space too: runs of one objective in different spaces share a worker.
        key = (spec.name, spec.space)
        objective = self._objectives.get(key)
        if objective is None:
            objective = load_objective(spec.name, spec.parameter_space())
            self._objectives[key] = objective
        values = objective.space.validate(params)
        started = time.perf_counter()
        outcome = objective_outcome(objective.function(values))
        return Evaluation(
            value=outcome.value,
            seconds=time.perf_counter() - started,
            feasible=outcome.feasible,
        )

    def simulator(self) -> Any:
        if self._simulator is None:
            from graspbo_worker.simulator import GraspSimulator

            kwargs: dict[str, Any] = {"assets_dir": self.assets_dir}
            if self.mu is not None:
                kwargs["mu"] = self.mu
            self._simulator = GraspSimulator(**kwargs)
        return self._simulator

    def evaluate_grasp(
        self, spec: ObjectiveSpec, params: dict[str, float], noise_seed: int | None
    ) -> Evaluation:
        from graspbo_worker.pose import PoseNoise
        from graspbo_worker.score import scored  # imports SciPy: not at the router's start

        _check_grasping(spec)
        noise = None
        if spec.noise is not None:
            noise = PoseNoise(
                position_sigma_m=spec.noise.position_sigma_m,
                rotation_sigma_rad=spec.noise.rotation_sigma_rad,
                output_sigma=spec.noise.output_sigma,
            )
        obj, sim = self._grasp_target(spec)
        outcome = sim.evaluate(obj, params, noise=noise, seed=noise_seed, **_grasping(spec))
        noise_free = outcome.quality_noise_free
        return Evaluation(
            value=scored(spec.score, outcome.quality, outcome.held),
            seconds=outcome.seconds,
            value_noise_free=None
            if noise_free is None
            else scored(spec.score, noise_free, outcome.held),
            diagnostics=_diagnostics(outcome),
            grasp=_grasp_data(outcome, float(sim.mu)),
        )

    def evaluate_robustness(
        self, spec: ObjectiveSpec, params: dict[str, float], executions: int, seed: int | None
    ) -> Evaluation:
        """A grasp's quality over ``executions`` executions under the objective's pose noise
        (the run's report of its chosen grasp; diagnostics ``robust``)."""
        if spec.name != "grasp":
            raise RequestError("executions apply to the grasp objective only")
        if not 1 <= executions <= MAX_EXECUTIONS or spec.noise is None:
            raise RequestError(
                f"executions {executions}: expected 1 to {MAX_EXECUTIONS}, with pose noise"
            )
        if seed is not None and seed < 0:
            raise RequestError(f"noise_seed {seed}: expected a number >= 0")
        from graspbo_worker.pose import PoseNoise

        _check_grasping(spec)
        started = time.perf_counter()
        obj, sim = self._grasp_target(spec)
        noise = PoseNoise(spec.noise.position_sigma_m, spec.noise.rotation_sigma_rad)
        robust = sim.robust_quality(
            obj, params, noise, executions, seed=seed or 0, **_grasping(spec)
        )
        return Evaluation(
            value=robust.mean,
            seconds=time.perf_counter() - started,
            value_noise_free=robust.noise_free,
            diagnostics={"robust": robust.to_dict()},
        )

    def _grasp_target(self, spec: ObjectiveSpec) -> tuple[str | MeshObject, Any]:
        if spec.object is None:
            raise RequestError("the grasp objective needs an object: set objective.object")
        obj: str | MeshObject = spec.object
        if spec.object_sha256 is not None:
            try:
                obj = self.meshes.mesh(spec.object_sha256, spec.object)
            except AssetError as exc:
                raise RequestError(str(exc)) from None
        return obj, self.simulator()

    def close(self) -> None:
        if self._simulator is not None:
            self._simulator.close()
            self._simulator = None


def _check_grasping(spec: ObjectiveSpec) -> None:
    """The grasp objective's settings, each a choice the worker has (else RequestError)."""
    from graspbo_common.grasping import (
        GraspModeError,
        check_closure,
        check_lift,
        check_mass,
        check_physics,
        check_procedure,
        check_score,
        check_touch,
    )
    from graspbo_common.hands import UnknownHandError

    try:
        check_closure(spec.closure, spec.hand)
        check_procedure(spec.procedure)
        check_touch(spec.touch_m)
        check_physics(spec.physics)
        check_lift(spec.lift_test, spec.physics)
        check_score(spec.score, spec.physics, spec.lift_test)
        check_mass(spec.object_mass_kg)
    except (GraspModeError, UnknownHandError) as exc:
        raise RequestError(str(exc)) from None


def _grasping(spec: ObjectiveSpec) -> dict[str, Any]:
    """How the objective's grasps are closed: the simulator's keyword arguments."""
    return {
        "closure": spec.closure,
        "procedure": spec.procedure,
        "touch_m": spec.touch_m,
        "hand": spec.hand,
        "physics": spec.physics,
        "lift_test": spec.lift_test,
        "mass_kg": spec.object_mass_kg,
    }


def _grasp_data(outcome: Any, mu: float) -> GraspData:
    """What a viewer needs to draw the grasp (the reply's ``grasp``)."""
    contacts = outcome.contacts
    return GraspData(
        contact_points=[list(c.point_m) for c in contacts],
        contact_normals=[list(c.normal) for c in contacts],
        contact_links=[c.link for c in contacts],
        link_poses={name: _pose_list(p) for name, p in outcome.link_poses.items()},
        joint_angles=dict(outcome.joint_angles_rad),
        commanded_pose=_pose_list(outcome.commanded_pose),
        executed_pose=_pose_list(outcome.executed_pose),
        mu=mu,
    )


def _diagnostics(outcome: Any) -> dict[str, Any]:
    """Why the grasp scored what it did (journaled with the trial)."""
    return {
        "force_closure": outcome.force_closure,
        "collision": outcome.collision,
        "backoff_m": outcome.backoff_m,
        "finger_stops": dict(outcome.finger_stops),
        "n_contacts": outcome.n_contacts,
        "epsilon": outcome.epsilon,
        "distance": outcome.distance,
        "gap_m": outcome.gap_m,
        **(
            {
                "physics": "dynamic",
                "object_displacement_m": outcome.object_displacement_m,
                "object_rotation_rad": outcome.object_rotation_rad,
                "penetration_m": outcome.penetration_m,
                "quality": outcome.quality,
                "lift": outcome.lift,
                "normal_forces_n": [c.normal_force_n for c in outcome.contacts],
            }
            if outcome.physics == "dynamic"
            else {}
        ),
    }
