"""One grasp trial of the paper (Section III.A) in PyBullet: place, close, measure.

``GraspSimulator.evaluate(object, params)`` computes the commanded palm pose (see
:mod:`graspbo_worker.pose`), possibly disturbed by seeded execution noise, brings the open
hand there by the chosen procedure (``place`` or ``approach``, :mod:`graspbo_worker.grasper`),
closes the hand by its own rule (:mod:`graspbo_worker.hands`: the BarrettHand's fingers one
after the other, ``rigid`` or ``breakaway``; the parallel gripper's two jaws) and rates the
contacts with the wrench-space quality (:mod:`graspbo_worker.quality`):

    no contact after closing     -> no_contact_quality(gap, rho)    gap = closest approach
    k >= 1 contacts              -> grasp_quality(points, normals, rho, mu)

Contacts: every point of every hand link (palm and knuckles included) within ``touch_m`` of
the object, its point on the object (``positionOnB``) and inward normal
(``-contactNormalOnB``, smoothed on curved surfaces), merged and subsampled to at most 16
(:mod:`graspbo_worker.contacts`); with ``physics=dynamic`` only those of the links that
press on the object at rest (the engine's normal force above 0), with the engine's own
contact points on them (``_settled_touches``). All poses and contacts
are in the object frame (= world frame: the object sits at the origin, centre of mass
there, +z up).

One simulator per process; the world is built once and only reset between trials (each
hand's body is loaded on its first trial).
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
from graspbo_common.errors import GraspboError
from graspbo_common.grasping import (
    DEFAULT_CLOSURE,
    DEFAULT_PHYSICS,
    DEFAULT_PROCEDURE,
    DEFAULT_TOUCH_M,
    check_closure,
    check_lift,
    check_mass,
    check_physics,
    check_procedure,
    check_touch,
)
from graspbo_common.hands import DEFAULT_HAND
from graspbo_common.mesh_object import MeshObject, object_name
from graspbo_common.objects import validate_grasp
from numpy.typing import NDArray

from graspbo_worker._pybullet import (
    DISTANCE,
    LINK_FRAME_ORIENTATION,
    LINK_FRAME_POSITION,
    LINK_INDEX_A,
    NORMAL_ON_B,
    POSITION_ON_B,
)
from graspbo_worker.assets_build import default_assets_dir
from graspbo_worker.contacts import PATCH_TOLERANCE_M, select_contacts
from graspbo_worker.dynamics import SimulationError
from graspbo_worker.free_closing import FreeClosing, Rest
from graspbo_worker.grasper import APPROACH_START_M, Grasper, GraspFailedError, HandPlacement
from graspbo_worker.hands import HandModel, hand_model
from graspbo_worker.pose import (
    DEFAULTS,
    PoseNoise,
    apply_noise,
    matrix_to_quaternion,
    palm_pose,
)
from graspbo_worker.quality import DEFAULT_MU, grasp_quality, no_contact_quality
from graspbo_worker.world import HandBody, ObjectModel, World

__all__ = ["Contact", "EvaluationError", "GraspOutcome", "GraspSimulator", "PoseNoise"]

Vector = NDArray[np.float64]


class EvaluationError(GraspboError, RuntimeError):
    """One evaluation failed (physics engine, or a procedure that cannot complete); the
    simulator stays usable."""


@dataclass(frozen=True)
class Contact:
    link: str
    point_m: tuple[float, float, float]
    normal: tuple[float, float, float]  # inward unit normal
    gap_m: float
    normal_force_n: float | None = None  # dynamic physics: the force it presses with at rest

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "link": self.link,
            "point_m": list(self.point_m),
            "normal": list(self.normal),
            "gap_m": self.gap_m,
        }
        if self.normal_force_n is not None:
            out["normal_force_n"] = self.normal_force_n
        return out


Pose = dict[str, list[float]]


@dataclass(frozen=True)
class GraspOutcome:
    """Everything one trial measured, as plain data (object frame, metres, radians; a
    prismatic joint's value, the parallel gripper's jaw opening, in metres)."""

    object_name: str
    hand: str
    params: dict[str, float]
    quality: float
    force_closure: bool
    collision: bool  # the start pose overlapped the object (it was backed off by backoff_m)
    backoff_m: float
    n_contacts: int
    contacts: tuple[Contact, ...]
    epsilon: float
    distance: float
    gap_m: float  # closest hand-object approach when nothing touched, else 0
    closure: str
    procedure: str
    finger_stops: dict[str, str]  # finger (or jaw) -> "object", "hand" or "limit"
    commanded_pose: Pose
    executed_pose: Pose  # the palm where the fingers closed (noise, back-off, approach)
    joint_angles_rad: dict[str, float]
    link_poses: dict[str, Pose]
    link_geometry: dict[str, dict[str, Any]] = field(repr=False)
    quality_noise_free: float | None
    seconds: float
    physics: str = "kinematic"
    # Dynamic physics: how far the free object moved (and turned) while the hand closed, its
    # mass, the deepest hand-object overlap at rest (exact mesh), the lift-and-shake test.
    object_displacement_m: float = 0.0
    object_rotation_rad: float = 0.0
    object_mass_kg: float | None = None
    penetration_m: float = 0.0
    simulated_s: float = 0.0
    at_rest: bool | None = None  # dynamic: False when taken at the time limit, still creeping
    lift: dict[str, Any] | None = None

    @property
    def held(self) -> bool | None:
        return None if self.lift is None else bool(self.lift["held"])

    def to_dict(self) -> dict[str, Any]:
        return {
            "physics": self.physics,
            "object_displacement_m": self.object_displacement_m,
            "object_rotation_rad": self.object_rotation_rad,
            "object_mass_kg": self.object_mass_kg,
            "penetration_m": self.penetration_m,
            "simulated_s": self.simulated_s,
            "at_rest": self.at_rest,
            "lift": self.lift,
            "object": self.object_name,
            "hand": self.hand,
            "params": dict(self.params),
            "quality": self.quality,
            "force_closure": self.force_closure,
            "collision": self.collision,
            "backoff_m": self.backoff_m,
            "n_contacts": self.n_contacts,
            "contacts": [c.to_dict() for c in self.contacts],
            "epsilon": self.epsilon,
            "distance": self.distance,
            "gap_m": self.gap_m,
            "closure": self.closure,
            "procedure": self.procedure,
            "finger_stops": dict(self.finger_stops),
            "commanded_pose": self.commanded_pose,
            "executed_pose": self.executed_pose,
            "joint_angles_rad": dict(self.joint_angles_rad),
            "link_poses": self.link_poses,
            "link_geometry": self.link_geometry,
            "quality_noise_free": self.quality_noise_free,
            "seconds": self.seconds,
        }


@dataclass(frozen=True, kw_only=True)
class _Trial:
    """One closing of the hand and what it scored."""

    quality: float
    force_closure: bool
    placement: HandPlacement
    contacts: tuple[Contact, ...]
    epsilon: float
    distance: float
    gap_m: float
    joints: dict[str, float]
    finger_stops: dict[str, str]
    rest: Rest | None = None
    penetration_m: float = 0.0

    @classmethod
    def untouched(
        cls,
        rho_m: float,
        placement: HandPlacement,
        gap_m: float,
        joints: dict[str, float],
        finger_stops: dict[str, str],
        rest: Rest | None = None,
    ) -> _Trial:
        """A closing that touched nothing: scored by its gap, below every touching grasp."""
        return cls(
            quality=no_contact_quality(gap_m, rho_m),
            force_closure=False,
            placement=placement,
            contacts=(),
            epsilon=0.0,
            distance=0.0,
            gap_m=gap_m,
            joints=joints,
            finger_stops=finger_stops,
            rest=rest,
        )


class _Touch(NamedTuple):
    """One hand point near the object, as getClosestPoints answers it."""

    link: int
    point: NDArray[np.float64]  # on the object
    outward: NDArray[np.float64]  # the normal from the object towards the hand
    gap_m: float


@dataclass(frozen=True)
class RobustQuality:
    """A commanded grasp's quality over N executions with pose noise."""

    mean: float
    p10: float  # the 10th percentile: how bad the worse executions are
    sd: float
    noise_free: float  # the commanded grasp itself
    force_closure_share: float  # of all executions: one that did not settle holds nothing
    executions: int
    seed: int
    held_share: float | None = None  # with the lift-and-shake test
    # Dynamic closings that did not come to rest: not in the mean, the 10th percentile or
    # the sd (their quality is undefined), counted as neither force closure nor held.
    failed_executions: int = 0

    def to_dict(self) -> dict[str, Any]:
        return dict(vars(self))


def _pose(centre: Vector, rotation: NDArray[np.float64]) -> Pose:
    return {
        "position": [float(x) for x in centre],
        "quaternion_xyzw": list(matrix_to_quaternion(rotation)),
    }


def _checked(
    obj: str | MeshObject,
    params: Mapping[str, float],
    closure: str,
    procedure: str,
    touch_m: float,
    hand: str,
    physics: str = DEFAULT_PHYSICS,
    lift_test: bool = False,
    mass_kg: float | None = None,
) -> tuple[dict[str, float], HandModel]:
    """The grasp parameters, validated against the object's space for the hand, the settings
    checked, and the hand's model."""
    model = hand_model(hand)
    check_closure(closure, hand)
    check_procedure(procedure)
    check_touch(touch_m)
    check_physics(physics)
    check_lift(lift_test, physics)
    check_mass(mass_kg)
    return validate_grasp(obj, params, hand), model


@dataclass(frozen=True)
class _Mode:
    """How one grasp is closed: the hand, its grasp parameters (the hand's preshape reads
    its own, e.g. the Barrett's spread), the closure, the procedure and its standoff, and
    the touch tolerance."""

    model: HandModel
    params: Mapping[str, float]
    closure: str
    procedure: str
    standoff_m: float
    touch_m: float
    hand: str = DEFAULT_HAND
    physics: str = DEFAULT_PHYSICS
    lift_test: bool = False
    mass_kg: float | None = None


def _commanded(
    obj: ObjectModel,
    values: Mapping[str, float],
    model: HandModel,
    closure: str,
    procedure: str,
    touch_m: float,
) -> tuple[Vector, NDArray[np.float64], _Mode]:
    """The commanded palm pose and the closing mode of a grasp (``_trial``'s arguments)."""
    centre, rotation = palm_pose(values, obj.vertices)
    standoff = values.get("distance_m", DEFAULTS["distance_m"])
    return centre, rotation, _Mode(model, values, closure, procedure, standoff, touch_m)


def _grasper(world: World, body: HandBody, model: ObjectModel, hand: HandModel) -> Grasper:
    return Grasper(
        hand,
        world.client,
        body.body,
        body.link_index,
        body.joint_index,
        model.obstacle,
        model.box,
        model.bound,
        radii=model.radii,
    )


def _contact(touch: _Touch, model: ObjectModel, names: Mapping[int, str]) -> Contact:
    """A contact at an engine's point, with the inward normal of the smooth surface there."""
    link, point, outward, gap = touch
    outward = outward / float(np.linalg.norm(outward))
    if model.normals is not None:
        outward = model.normals.normal_at(point, outward)
    normal = -outward / float(np.linalg.norm(outward))
    return Contact(
        link=names.get(link, str(link)),
        point_m=(float(point[0]), float(point[1]), float(point[2])),
        normal=(float(normal[0]), float(normal[1]), float(normal[2])),
        gap_m=gap,
    )


def _dynamic_fields(trial: _Trial) -> dict[str, Any]:
    """What a dynamic closing adds to the outcome (kinematic: the defaults)."""
    rest = trial.rest
    if rest is None:
        return {}
    return {
        "object_displacement_m": rest.displacement_m,
        "object_rotation_rad": rest.rotation_rad,
        "object_mass_kg": rest.mass_kg,
        "penetration_m": trial.penetration_m,
        "simulated_s": rest.simulated_s,
        "at_rest": rest.at_rest,
        "lift": rest.lift.to_dict() if rest.lift else None,
    }


def _link_geometry(model: HandModel) -> dict[str, dict[str, Any]]:
    return {name: geom.to_dict() for name, geom in model.links.items()}


class GraspSimulator:
    """A PyBullet (DIRECT) grasp simulator: one per process, many objects, many trials."""

    def __init__(
        self,
        assets_dir: Path | None = None,
        mu: float = DEFAULT_MU,
        parts_cache: Path | None = None,
    ) -> None:
        self.parts_cache = parts_cache  # where a user mesh's convex parts are kept
        self.assets_dir = Path(assets_dir) if assets_dir is not None else default_assets_dir()
        self.mu = float(mu)
        self._world: World | None = World(self.assets_dir)
        self._free: FreeClosing | None = None  # the dynamic world, made on first use

    # -- public API -------------------------------------------------------------------------

    def evaluate(
        self,
        obj: str | MeshObject,
        params: Mapping[str, float],
        noise: PoseNoise | None = None,
        seed: int | None = None,
        closure: str = DEFAULT_CLOSURE,
        procedure: str = DEFAULT_PROCEDURE,
        touch_m: float = DEFAULT_TOUCH_M,
        hand: str = DEFAULT_HAND,
        physics: str = DEFAULT_PHYSICS,
        lift_test: bool = False,
        mass_kg: float | None = None,
    ) -> GraspOutcome:
        """Run one grasp trial with ``hand`` (:data:`graspbo_common.hands.HANDS`) on a
        catalogue object (its name) or a user's mesh; ``params`` is any subset of the hand's
        grasp parameters (the rest default to 0). ``physics``: :mod:`graspbo_common.grasping`;
        ``mass_kg``: the free object's; ``lift_test``: lift and shake it (dynamic only)."""
        start = time.perf_counter()
        values, model = _checked(
            obj, params, closure, procedure, touch_m, hand, physics, lift_test, mass_kg
        )
        world = self._ensure_world()
        name = object_name(obj)
        with self._failures(name, values):
            body = world.hand(hand)
            target = world.object(obj)
            centre, rotation, mode = _commanded(target, values, model, closure, procedure, touch_m)
            mode = replace(mode, hand=hand, physics=physics, lift_test=lift_test, mass_kg=mass_kg)
            trial, quality, quality_noise_free = self._executed(
                world, body, target, (centre, rotation), mode, noise, seed
            )
            link_poses = self._link_poses(world, body)
        placement = trial.placement
        return GraspOutcome(
            object_name=name,
            hand=hand,
            params=values,
            quality=float(quality),
            force_closure=trial.force_closure,
            collision=placement.start_collision,
            backoff_m=placement.backoff_m,
            n_contacts=len(trial.contacts),
            contacts=trial.contacts,
            epsilon=trial.epsilon,
            distance=trial.distance,
            gap_m=trial.gap_m,
            closure=closure,
            procedure=procedure,
            finger_stops=trial.finger_stops,
            commanded_pose=_pose(centre, rotation),
            executed_pose=_pose(placement.centre, placement.rotation),
            joint_angles_rad=trial.joints,
            link_poses=link_poses,
            link_geometry=_link_geometry(model),
            quality_noise_free=quality_noise_free,
            seconds=time.perf_counter() - start,
            physics=physics,
            **_dynamic_fields(trial),
        )

    def _executed(
        self,
        world: World,
        body: HandBody,
        target: ObjectModel,
        commanded: tuple[Vector, NDArray[np.float64]],
        mode: _Mode,
        noise: PoseNoise | None,
        seed: int | None,
    ) -> tuple[_Trial, float, float | None]:
        """The grasp executed once (with the pose noise, and then also commanded, when there
        is noise): the trial, its measured quality and the noise-free one (or None)."""
        centre, rotation = commanded
        if noise is None or noise.is_zero:
            trial = self._trial(world, body, target, centre, rotation, mode)
            return trial, trial.quality, None
        rng = np.random.default_rng(seed)
        exec_centre, exec_rotation, output_noise = apply_noise(centre, rotation, noise, rng)
        clean = self._trial(world, body, target, centre, rotation, mode)
        trial = self._trial(world, body, target, exec_centre, exec_rotation, mode)
        return trial, trial.quality + output_noise, clean.quality

    def robust_quality(
        self,
        obj: str | MeshObject,
        params: Mapping[str, float],
        noise: PoseNoise,
        executions: int,
        seed: int = 0,
        closure: str = DEFAULT_CLOSURE,
        procedure: str = DEFAULT_PROCEDURE,
        touch_m: float = DEFAULT_TOUCH_M,
        hand: str = DEFAULT_HAND,
        physics: str = DEFAULT_PHYSICS,
        lift_test: bool = False,
        mass_kg: float | None = None,
    ) -> RobustQuality:
        """The quality of a commanded grasp over ``executions`` executions with the pose
        noise (its output noise is not applied: this is what the executed grasp is worth).
        Execution j draws its pose error from ``(seed, j)`` alone, so grasps compared with
        one seed see the same N errors (common random numbers). A dynamic execution that does
        not come to rest is counted (``failed_executions``), not scored; only when every one
        fails is the robust quality an error."""
        if executions < 1:
            raise EvaluationError(f"robust quality needs at least 1 execution, got {executions}")
        values, model = _checked(
            obj, params, closure, procedure, touch_m, hand, physics, lift_test, mass_kg
        )
        world = self._ensure_world()
        pose_noise = PoseNoise(noise.position_sigma_m, noise.rotation_sigma_rad, 0.0)
        with self._failures(object_name(obj), values):
            body = world.hand(hand)
            target = world.object(obj)
            centre, rotation, mode = _commanded(target, values, model, closure, procedure, touch_m)
            mode = replace(mode, hand=hand, physics=physics, lift_test=lift_test, mass_kg=mass_kg)
            clean = self._trial(world, body, target, centre, rotation, mode)
            qualities, closures, held, failed = [], 0, 0, []
            for j in range(executions):
                rng = np.random.default_rng([seed, j])
                c, r, _ = apply_noise(centre, rotation, pose_noise, rng)
                try:
                    trial = self._trial(world, body, target, c, r, mode)
                except SimulationError as exc:
                    failed.append(exc)
                    continue
                qualities.append(trial.quality)
                closures += bool(trial.force_closure)
                held += bool(trial.rest and trial.rest.lift and trial.rest.lift.held)
            if not qualities:
                raise failed[-1]
        q = np.asarray(qualities)
        return RobustQuality(
            mean=float(q.mean()),
            p10=float(np.percentile(q, 10)),
            sd=float(q.std(ddof=1)) if q.size > 1 else 0.0,
            noise_free=float(clean.quality),
            force_closure_share=closures / executions,
            executions=executions,
            seed=seed,
            held_share=held / executions if lift_test else None,
            failed_executions=len(failed),
        )

    @contextlib.contextmanager
    def _failures(self, object_name: str, values: Mapping[str, float]) -> Iterator[None]:
        """A grasp that cannot be completed, or PyBullet failing, as an EvaluationError."""
        import pybullet as pb

        try:
            yield
        except GraspFailedError as exc:
            raise EvaluationError(
                f"grasp of {object_name} at {dict(values)} cannot be completed: {exc}"
            ) from None
        except SimulationError as exc:
            # The dynamic world is emptied before every closing: a blown-up one is reusable.
            raise EvaluationError(f"grasp of {object_name} at {dict(values)}: {exc}") from None
        except pb.error as exc:
            self._recover()
            raise EvaluationError(
                f"PyBullet failed while evaluating {object_name} at {dict(values)} ({exc}); "
                "the simulator has been reset and accepts the next evaluation"
            ) from None

    def close(self) -> None:
        if self._world is not None:
            self._world.close()
            self._world = None
        if self._free is not None:
            self._free.close_world()
            self._free = None

    def free_closing(self) -> FreeClosing:
        if self._free is None:
            self._free = FreeClosing(self.assets_dir, self.mu, self.parts_cache)
        return self._free

    def __enter__(self) -> GraspSimulator:
        return self

    def __exit__(self, *_: object) -> None:
        self.close()

    # -- world management --------------------------------------------------------------------

    def _ensure_world(self) -> World:
        if self._world is None or not self._world.is_connected():
            self._recover()
        assert self._world is not None
        return self._world

    def _recover(self) -> None:
        """Drop a dead or inconsistent physics server and build a fresh world."""
        if self._world is not None:
            with contextlib.suppress(Exception):  # the server may already be gone
                self._world.close()
        self._world = World(self.assets_dir)

    # -- one trial ---------------------------------------------------------------------------

    def _trial(
        self,
        world: World,
        body: HandBody,
        model: ObjectModel,
        centre: Vector,
        rotation: NDArray[np.float64],
        mode: _Mode,
    ) -> _Trial:
        hand = mode.model
        grasper = _grasper(world, body, model, hand)
        joints = hand.open(grasper, mode.params)
        if mode.procedure == "approach":
            placement, missed_by = _approach(grasper, model, centre, rotation, mode.standoff_m)
            if missed_by is not None:
                return _Trial.untouched(
                    model.rho_m, placement, missed_by, joints, {f: "limit" for f in hand.fingers}
                )
        else:
            placement = grasper.back_off(centre, rotation, limit_m=_DISTANCE_LIMIT_M)

        opened = dict(grasper.joints)
        joints, stops = hand.close(grasper, mode.closure)
        rest = None
        if mode.physics == "dynamic":
            rest = self._settle(world, model, grasper, placement, opened, (joints, stops), mode)
            joints, stops = dict(rest.joints), dict(rest.stops)
            placement = replace(placement, centre=rest.centre, rotation=rest.rotation)

        contacts = self._contacts(world, body, model, mode.touch_m, hand, rest)
        if not contacts:
            gap = grasper.closing_gap(mode.params)
            for name, value in joints.items():
                grasper.set_joint(name, value)
            return _Trial.untouched(model.rho_m, placement, gap, joints, stops, rest)
        points = np.array([ct.point_m for ct in contacts])
        normals = np.array([ct.normal for ct in contacts])
        q = grasp_quality(points, normals, model.rho_m, mu=self.mu)
        return _Trial(
            quality=q.quality,
            force_closure=q.force_closure,
            placement=placement,
            contacts=contacts,
            epsilon=q.epsilon,
            distance=q.distance,
            gap_m=0.0,
            joints=joints,
            finger_stops=stops,
            rest=rest,
            penetration_m=grasper.overlap() if rest is not None else 0.0,
        )

    def _settle(
        self,
        world: World,
        model: ObjectModel,
        grasper: Grasper,
        placement: HandPlacement,
        opened: dict[str, float],
        closed: tuple[dict[str, float], dict[str, str]],
        mode: _Mode,
    ) -> Rest:
        """The closing on the free object, and the grasper's hand where it came to rest
        (``closed``: the kinematic closing's joints and finger stops: each finger's first
        touch)."""
        free = self.free_closing()
        pose = (placement.centre, placement.rotation)
        if "object" in closed[1].values():
            rest = free.close(
                model, mode.hand, mode.model, world.hand_urdf(mode.hand), pose, opened,
                closed[0], mode.closure, mode.mass_kg, mode.lift_test,
            )  # fmt: skip
        else:
            rest = free.untouched(
                model, mode.model, pose, opened, closed, mode.closure, mode.mass_kg,
                mode.lift_test,
            )  # fmt: skip
        grasper.set_pose(rest.centre, rest.rotation)
        for name, value in rest.joints.items():
            grasper.set_joint(name, value)
        return rest

    @staticmethod
    def _contacts(
        world: World,
        body: HandBody,
        model: ObjectModel,
        touch_m: float,
        hand: HandModel,
        rest: Rest | None = None,
    ) -> tuple[Contact, ...]:
        """The grasp's contacts (:meth:`_touches`; at rest, :func:`_settled_touches` of
        them), merged and subsampled, with the inward normal of the smooth surface there (of
        the contact itself on a crease)."""
        found = GraspSimulator._touches(world, body, model, touch_m, hand)
        if rest is not None:
            found = _settled_touches(world, body, model, rest, found)
        # A degenerate normal (deep overlap) gives no usable contact.
        found = [f for f in found if float(np.linalg.norm(f.outward)) >= 0.5]
        if not found:
            return ()
        keep = select_contacts(
            np.array([f.point for f in found]), np.array([f.gap_m for f in found])
        )
        names = {i: n for n, i in body.link_index.items()}
        contacts = [_contact(found[int(k)], model, names) for k in keep]
        if rest is not None:
            return _with_forces(contacts, rest)
        return tuple(contacts)

    @staticmethod
    def _touches(
        world: World, body: HandBody, model: ObjectModel, touch_m: float, hand: HandModel
    ) -> list[_Touch]:
        """The kinematic grasper's contacts: every hand point within ``touch_m`` of the object.

        The engine answers one point per link and triangle, which samples a flat gripping
        surface (a pad on a face, or along a cylinder's side) at arbitrary places; so a
        touching link's :attr:`HandModel.contact_samples` add the closest object points of
        each sample of its surface that are as near as the link's nearest point (within
        ``PATCH_TOLERANCE_M``): the extent of a face or line contact.
        """
        import pybullet as pb

        raw = pb.getClosestPoints(body.body, model.body, touch_m, physicsClientId=world.client)
        found = [
            _Touch(
                p[LINK_INDEX_A],
                np.asarray(p[POSITION_ON_B], dtype=float),
                np.asarray(p[NORMAL_ON_B], dtype=float),
                float(p[DISTANCE]),
            )
            for p in raw
        ]
        for sampled, samples in hand.contact_samples.items():
            index = body.link_index[sampled]
            nearest = min((f.gap_m for f in found if f.link == index), default=None)
            if nearest is None:
                continue
            within = min(nearest + PATCH_TOLERANCE_M, touch_m)
            found += [
                _Touch(index, point, outward, gap)
                for point, outward, gap in world.surface_points(
                    body.body, index, samples, model.body, within
                )
            ]
        return found

    @staticmethod
    def _link_poses(world: World, hand: HandBody) -> dict[str, Pose]:
        import pybullet as pb

        c = world.client
        body = hand.body
        out: dict[str, Pose] = {}
        position, orientation = pb.getBasePositionAndOrientation(body, physicsClientId=c)
        out["palm"] = {"position": list(position), "quaternion_xyzw": list(orientation)}
        indices = [i for n, i in hand.link_index.items() if n != "palm"]
        states = pb.getLinkStates(body, indices, computeForwardKinematics=True, physicsClientId=c)
        names = {i: n for n, i in hand.link_index.items()}
        for index, state in zip(indices, states, strict=True):
            out[names[index]] = {
                "position": list(state[LINK_FRAME_POSITION]),
                "quaternion_xyzw": list(state[LINK_FRAME_ORIENTATION]),
            }
        return out


# A concave object moves as convex parts that bridge its concavities (decomposition.py): a
# point where a link presses on a part may stand this far off the mesh itself.
PARTS_SLACK_M = 0.003


def _settled_touches(
    world: World, body: HandBody, model: ObjectModel, rest: Rest, near: list[_Touch]
) -> list[_Touch]:
    """The dynamic closing's contacts: of every link that presses on the object at rest (the
    engine's normal force above 0), its points ``near`` the mesh (within the touch
    tolerance: the extent of a face contact) and the engine's own contact points, each
    moved to the nearest point of the exact mesh (a concave object's convex parts may stand
    proud of it), with the engine's normal (an object's edge on a flat link: the link's).

    A link that only lies within the tolerance carries nothing: the object settled against
    the others (counted, two such distal links on the sphere made a 0.03 grasp a 0.27 one).
    The mesh's closest point per triangle samples a long edge at one end only, where the
    engine presses at both: the star prism's tip along the palm was one contact, its grasp
    not force closure (-0.31); with both ends it is (0.11)."""
    pressing = [p for p in rest.forces if p.force_n > 0.0]
    loaded = {body.link_index[p.link] for p in pressing}
    out = [t for t in near if t.link in loaded]
    for p in pressing:
        nearest = world.nearest_surface_point(p.point, model.body, PARTS_SLACK_M)
        if nearest is not None:
            on_mesh, _, gap = nearest
            out.append(_Touch(body.link_index[p.link], on_mesh, p.outward, gap))
    return out


def _distance(a: tuple[float, float, float], b: Vector) -> float:
    return float(np.linalg.norm(np.subtract(a, b)))


def _with_forces(contacts: list[Contact], rest: Rest) -> tuple[Contact, ...]:
    """Each contact with the normal force of the engine's contacts on its link nearest it
    (a link's force goes to its contacts)."""
    forces = [0.0] * len(contacts)
    for pressing in rest.forces:
        mine = [k for k, c in enumerate(contacts) if c.link == pressing.link]
        if mine:
            k = min(mine, key=lambda i: _distance(contacts[i].point_m, pressing.point))
            forces[k] += pressing.force_n
    return tuple(replace(c, normal_force_n=f) for c, f in zip(contacts, forces, strict=True))


def _approach(
    grasper: Grasper,
    model: ObjectModel,
    centre: Vector,
    rotation: NDArray[np.float64],
    standoff_m: float,
) -> tuple[HandPlacement, float | None]:
    """OpenRAVE's guarded approach along the palm normal; with the gap by which the open
    hand passed beside the object when it touched nothing (else None)."""
    a = rotation[:, 2]
    # The commanded pose has the palm ``standoff_m`` from the bounding plane; the guarded
    # move starts APPROACH_START_M from it and may run past the far side.
    start = centre - (APPROACH_START_M - standoff_m) * a
    depth = float(np.ptp(model.vertices @ a))
    placement = grasper.approach(start, rotation, APPROACH_START_M + depth + 0.01, standoff_m)
    if placement.touched:
        return placement, None
    # How far beside the object the open hand passed: its gap with the palm level with the
    # centre of mass.
    level = start - float(a @ start) * a
    grasper.set_pose(level, rotation)
    gap = grasper.hand_gap()
    grasper.set_pose(placement.centre, rotation)
    return placement, gap


# A start pose is backed off at most this far before the grasp is given up as failed: past
# the far end of every object's distance_m range, where the open hand is free of it.
_DISTANCE_LIMIT_M = 0.3
