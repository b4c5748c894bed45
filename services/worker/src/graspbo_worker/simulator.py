"""One grasp trial of the paper (Section III.A) in PyBullet: place, close, measure.

``GraspSimulator.evaluate(object, params)`` puts the open hand at the commanded pose (see
:mod:`graspbo_worker.pose`), possibly disturbed by seeded execution noise, flags a start
pose that overlaps the object as a collision, closes the fingers (:mod:`graspbo_worker.closure`)
and rates the contacts with the wrench-space quality (:mod:`graspbo_worker.quality`):

    collision at the start pose  -> collision_quality(depth, rho)   (worst of all)
    no contact after closing     -> no_contact_quality(gap, rho)    gap = hand-object distance
    k >= 1 contacts              -> grasp_quality(points, normals, rho, mu)

Contacts: for every link within ``TOUCH_M`` of the object, its closest point on the object
(``positionOnB``) and the inward normal ``-contactNormalOnB`` (PyBullet's normal points from
the object towards the hand). All poses and contacts are in the object frame (= world frame:
the object sits at the origin, centre of mass there, +z up).

One simulator per process; the world is built once and only reset between trials.
"""

from __future__ import annotations

import contextlib
import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from graspbo_common.errors import GraspboError
from graspbo_common.objects import PARAMETER_NAMES, grasp_space
from numpy.typing import NDArray

from graspbo_worker import closure, hand
from graspbo_worker.assets_build import default_assets_dir
from graspbo_worker.pose import (
    DEFAULTS,
    PoseNoise,
    apply_noise,
    matrix_to_quaternion,
    palm_pose,
)
from graspbo_worker.quality import (
    DEFAULT_MU,
    collision_quality,
    grasp_quality,
    no_contact_quality,
)
from graspbo_worker.world import ObjectModel, World

__all__ = ["Contact", "EvaluationError", "GraspOutcome", "GraspSimulator", "PoseNoise"]

Vector = NDArray[np.float64]


class EvaluationError(GraspboError, RuntimeError):
    """The physics engine failed during one evaluation (the simulator stays usable)."""


@dataclass(frozen=True)
class Contact:
    link: str
    point_m: tuple[float, float, float]
    normal: tuple[float, float, float]  # inward unit normal
    gap_m: float

    def to_dict(self) -> dict[str, Any]:
        return {
            "link": self.link,
            "point_m": list(self.point_m),
            "normal": list(self.normal),
            "gap_m": self.gap_m,
        }


Pose = dict[str, list[float]]


@dataclass(frozen=True)
class GraspOutcome:
    """Everything one trial measured, as plain data (object frame, metres, radians)."""

    object_name: str
    params: dict[str, float]
    quality: float
    force_closure: bool
    collision: bool
    n_contacts: int
    contacts: tuple[Contact, ...]
    epsilon: float
    distance: float
    gap_m: float  # hand-object distance after closing (0 when touching, -depth in collision)
    commanded_pose: Pose
    executed_pose: Pose
    joint_angles_rad: dict[str, float]
    link_poses: dict[str, Pose]
    link_geometry: dict[str, dict[str, Any]] = field(repr=False)
    quality_noise_free: float | None
    seconds: float

    def to_dict(self) -> dict[str, Any]:
        return {
            "object": self.object_name,
            "params": dict(self.params),
            "quality": self.quality,
            "force_closure": self.force_closure,
            "collision": self.collision,
            "n_contacts": self.n_contacts,
            "contacts": [c.to_dict() for c in self.contacts],
            "epsilon": self.epsilon,
            "distance": self.distance,
            "gap_m": self.gap_m,
            "commanded_pose": self.commanded_pose,
            "executed_pose": self.executed_pose,
            "joint_angles_rad": dict(self.joint_angles_rad),
            "link_poses": self.link_poses,
            "link_geometry": self.link_geometry,
            "quality_noise_free": self.quality_noise_free,
            "seconds": self.seconds,
        }


@dataclass(frozen=True)
class _Trial:
    quality: float
    force_closure: bool
    collision: bool
    contacts: tuple[Contact, ...]
    epsilon: float
    distance: float
    gap_m: float
    joints: dict[str, float]


def _pose(centre: Vector, rotation: NDArray[np.float64]) -> Pose:
    return {
        "position": [float(x) for x in centre],
        "quaternion_xyzw": list(matrix_to_quaternion(rotation)),
    }


_LINK_GEOMETRY = {name: geom.to_dict() for name, geom in hand.LINK_GEOMETRY.items()}
_SPEEDS = closure.FingerSpeeds.of_hand()


class _LinkTrack:
    """What is known of one link's distance along a closing motion (joint angle ``q``).

    No point of the link moves faster than ``speed`` m/rad, so a distance ``d`` measured at
    ``q0`` bounds it at ``q`` by ``d - speed |q - q0|``; an empty query at radius R bounds
    it by R the same way. The last two exact distances extrapolate a guess for the query
    radius.
    """

    def __init__(self, link: int, speed: float) -> None:
        self.link = link
        self.speed = speed
        self.q = 0.0
        self.d = -math.inf  # unknown: no bound yet
        self.exact = False
        self._previous: tuple[float, float] | None = None

    def record(self, q: float, d: float, exact: bool) -> None:
        if self.exact and exact:
            self._previous = (self.q, self.d)
        elif not exact:
            self._previous = None
        self.q, self.d, self.exact = q, d, exact

    def start_from(self, other: _LinkTrack) -> None:
        """Start from another track of the same link (a different speed, same distances)."""
        self.q, self.d, self.exact = other.q, other.d, other.exact
        self._previous = None

    def lower_bound(self, q: float) -> float:
        return self.d - self.speed * abs(q - self.q)

    def safe_lower_bound(self, q: float, target: float) -> float:
        return (self.lower_bound(q) - target) / self.speed

    def safe(self, target: float) -> float:
        return (self.d - target) / self.speed

    def guess(self, q: float) -> float:
        if not self.exact:
            # Nothing answered last time: most likely nothing is near now either, and an
            # empty query at the full radius is cheap.
            return closure.QUERY_RADIUS_M if self.d > 0 else 0.0
        if self._previous is not None and self._previous[0] != self.q:
            q0, d0 = self._previous
            slope = (self.d - d0) / (self.q - q0)
            return max(self.d + slope * (q - self.q), self.lower_bound(q), 0.0)
        return max(self.d, 0.0)


class GraspSimulator:
    """A PyBullet (DIRECT) grasp simulator: one per process, many objects, many trials."""

    def __init__(self, assets_dir: Path | None = None, mu: float = DEFAULT_MU) -> None:
        self.assets_dir = Path(assets_dir) if assets_dir is not None else default_assets_dir()
        self.mu = float(mu)
        self._world: World | None = World(self.assets_dir)
        self._closest_approach = math.inf

    # -- public API -------------------------------------------------------------------------

    def evaluate(
        self,
        object_name: str,
        params: Mapping[str, float],
        noise: PoseNoise | None = None,
        seed: int | None = None,
    ) -> GraspOutcome:
        """Run one grasp trial; ``params`` is any subset of
        :data:`graspbo_common.objects.PARAMETER_NAMES` (the rest default to 0)."""
        import pybullet as pb

        start = time.perf_counter()
        names = [n for n in PARAMETER_NAMES if n in params]
        values = grasp_space(object_name, names + sorted(set(params) - set(names))).validate(params)
        world = self._ensure_world()
        try:
            obj = world.object(object_name)
            centre, rotation = palm_pose(values, obj.vertices)
            spread = values.get("spread_rad", DEFAULTS["spread_rad"])
            noisy = noise is not None and not noise.is_zero
            if noisy:
                assert noise is not None
                rng = np.random.default_rng(seed)
                exec_centre, exec_rotation, output_noise = apply_noise(centre, rotation, noise, rng)
                clean = self._trial(world, obj, centre, rotation, spread)
                trial = self._trial(world, obj, exec_centre, exec_rotation, spread)
                quality = trial.quality + output_noise
                quality_noise_free: float | None = clean.quality
            else:
                exec_centre, exec_rotation = centre, rotation
                trial = self._trial(world, obj, centre, rotation, spread)
                quality, quality_noise_free = trial.quality, None
            link_poses = self._link_poses(world)
        except pb.error as exc:
            self._recover()
            raise EvaluationError(
                f"PyBullet failed while evaluating {object_name} at {dict(values)} ({exc}); "
                "the simulator has been reset and accepts the next evaluation"
            ) from None
        return GraspOutcome(
            object_name=object_name,
            params=values,
            quality=float(quality),
            force_closure=trial.force_closure,
            collision=trial.collision,
            n_contacts=len(trial.contacts),
            contacts=trial.contacts,
            epsilon=trial.epsilon,
            distance=trial.distance,
            gap_m=trial.gap_m,
            commanded_pose=_pose(centre, rotation),
            executed_pose=_pose(exec_centre, exec_rotation),
            joint_angles_rad=trial.joints,
            link_poses=link_poses,
            link_geometry=_LINK_GEOMETRY,
            quality_noise_free=quality_noise_free,
            seconds=time.perf_counter() - start,
        )

    def close(self) -> None:
        if self._world is not None:
            self._world.close()
            self._world = None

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
        model: ObjectModel,
        centre: Vector,
        rotation: NDArray[np.float64],
        spread: float,
    ) -> _Trial:
        import pybullet as pb

        c = world.client
        obj, rho = model.body, model.rho_m
        body = world.hand.body
        joint = world.hand.joint_index
        link = world.hand.link_index
        pb.resetBasePositionAndOrientation(
            body, centre.tolist(), matrix_to_quaternion(rotation), physicsClientId=c
        )
        joints: dict[str, float] = {"f1_spread": spread, "f2_spread": spread}
        for f in hand.FINGERS:
            joints[f"{f}_proximal"] = 0.0
            joints[f"{f}_distal"] = 0.0
        for name, value in joints.items():
            pb.resetJointState(body, joint[name], value, physicsClientId=c)

        self._closest_approach = math.inf
        # Radius 0: only touching or overlapping triangles answer.
        start_points = pb.getClosestPoints(body, obj, 0.0, physicsClientId=c)
        depth = -min((p[8] for p in start_points), default=math.inf)
        if depth > closure.PENETRATION_M:
            return _Trial(
                quality=collision_quality(depth, rho),
                force_closure=False,
                collision=True,
                contacts=(),
                epsilon=0.0,
                distance=0.0,
                gap_m=-depth,
                joints=joints,
            )

        for f in hand.FINGERS:
            q_p, q_d = self._close_finger(
                c,
                body,
                obj,
                joint[f"{f}_proximal"],
                joint[f"{f}_distal"],
                link[f"{f}_proximal"],
                link[f"{f}_distal"],
            )
            joints[f"{f}_proximal"] = q_p
            joints[f"{f}_distal"] = q_d

        contacts = self._contacts(c, body, model, world.hand.link_index)
        if not contacts:
            gap = self._closest_approach
            if not math.isfinite(gap):  # never within QUERY_RADIUS_M: measure the open hand
                for name, index in joint.items():
                    pb.resetJointState(
                        body, index, 0.0 if "spread" not in name else spread, physicsClientId=c
                    )
                gap = self._gap(c, body, obj)
                for name, value in joints.items():
                    pb.resetJointState(body, joint[name], value, physicsClientId=c)
            gap = max(gap, 0.0)
            return _Trial(no_contact_quality(gap, rho), False, False, (), 0.0, 0.0, gap, joints)
        points = np.array([ct.point_m for ct in contacts])
        normals = np.array([ct.normal for ct in contacts])
        q = grasp_quality(points, normals, rho, mu=self.mu)
        return _Trial(
            q.quality, q.force_closure, False, contacts, q.epsilon, q.distance, 0.0, joints
        )

    def _link_distance(
        self, c: int, body: int, obj: int, link: int, guess: float
    ) -> tuple[float, bool]:
        """Closest distance of one link to the object, ``(d, exact)``.

        A concave mesh answers with one point per triangle within the query radius, and
        those points are what costs; so the radius starts just above ``guess`` (the link's
        expected distance) and grows by ``RADIUS_GROWTH`` while nothing answers, up to
        ``QUERY_RADIUS_M`` (then all we know is ``d >= QUERY_RADIUS_M``).
        """
        import pybullet as pb

        radius = min(max(1.15 * guess + 2e-4, closure.MIN_QUERY_RADIUS_M), closure.QUERY_RADIUS_M)
        while True:
            points = pb.getClosestPoints(body, obj, radius, linkIndexA=link, physicsClientId=c)
            if points:
                d = min(p[8] for p in points)
                self._closest_approach = min(self._closest_approach, d)
                return d, True
            if radius >= closure.QUERY_RADIUS_M:
                return closure.QUERY_RADIUS_M, False
            radius = min(closure.RADIUS_GROWTH * radius, closure.QUERY_RADIUS_M)

    def _close_finger(
        self,
        c: int,
        body: int,
        obj: int,
        j_prox: int,
        j_dist: int,
        l_prox: int,
        l_dist: int,
    ) -> tuple[float, float]:
        """Proximal closes with the distal coupled; then breakaway of the distal alone."""
        import pybullet as pb

        target = closure.TARGET_GAP_M
        prox = _LinkTrack(l_prox, _SPEEDS.proximal_coupled)
        dist = _LinkTrack(l_dist, _SPEEDS.distal_coupled)
        binding: dict[float, bool] = {}  # q -> the proximal link decided at q

        def measure(track: _LinkTrack, q: float) -> None:
            d, exact = self._link_distance(c, body, obj, track.link, track.guess(q))
            track.record(q, d, exact)

        def coupled(q: float) -> tuple[float, float, bool]:
            pb.resetJointState(body, j_prox, q, physicsClientId=c)
            pb.resetJointState(body, j_dist, closure.coupled_distal(q), physicsClientId=c)
            # Query the link nearer to contact (by its lower bound) first; the other only if
            # its lower bound could still be the nearer one (a lower bound keeps CA safe).
            first, second = sorted((prox, dist), key=lambda t: t.safe_lower_bound(q, target))
            measure(first, q)
            if second.safe_lower_bound(q, target) < first.safe(target):
                measure(second, q)
                nearer = min((first, second), key=lambda t: t.safe(target))
            else:
                nearer = first
            binding[q] = nearer is prox
            return nearer.safe(target), nearer.d - target, nearer.exact

        q_p, touched = closure.first_contact(coupled, 0.0, closure.PROXIMAL_MAX)
        pb.resetJointState(body, j_prox, q_p, physicsClientId=c)
        q_d = closure.coupled_distal(q_p)
        pb.resetJointState(body, j_dist, q_d, physicsClientId=c)
        if touched and not binding.get(q_p, True):
            return q_p, q_d  # the distal link touched: the whole finger stops

        alone_track = _LinkTrack(l_dist, _SPEEDS.distal_alone)
        alone_track.start_from(dist)

        def alone(qd: float) -> tuple[float, float, bool]:
            pb.resetJointState(body, j_dist, qd, physicsClientId=c)
            measure(alone_track, qd)
            return alone_track.safe(target), alone_track.d - target, alone_track.exact

        q_d, _ = closure.first_contact(alone, q_d, closure.DISTAL_MAX)
        pb.resetJointState(body, j_dist, q_d, physicsClientId=c)
        return q_p, q_d

    @staticmethod
    def _contacts(
        c: int, body: int, model: ObjectModel, link_index: dict[str, int]
    ) -> tuple[Contact, ...]:
        """The closest point of each link within TOUCH_M of the object, with the inward
        normal of the smooth surface there (of the contact itself on a crease)."""
        import pybullet as pb

        best: dict[int, Any] = {}
        for p in pb.getClosestPoints(body, model.body, closure.TOUCH_M, physicsClientId=c):
            link = p[3]
            if link not in best or p[8] < best[link][8]:
                best[link] = p
        names = {i: n for n, i in link_index.items()}
        contacts = []
        for link in sorted(best):
            p = best[link]
            outward = np.asarray(p[7], dtype=float)  # contactNormalOnB: object -> hand
            norm = float(np.linalg.norm(outward))
            if norm < 0.5:  # degenerate normal (deep overlap): no usable contact
                continue
            if model.normals is not None:
                outward = model.normals.normal_at(np.asarray(p[6], dtype=float), outward / norm)
                norm = float(np.linalg.norm(outward))
            normal = -outward
            contacts.append(
                Contact(
                    link=names.get(link, str(link)),
                    point_m=tuple(float(x) for x in p[6]),  # type: ignore[arg-type]
                    normal=tuple(float(x) for x in normal / norm),  # type: ignore[arg-type]
                    gap_m=float(p[8]),
                )
            )
        return tuple(contacts)

    @staticmethod
    def _gap(c: int, body: int, obj: int) -> float:
        """Smallest hand-object distance, with a query radius doubled until something answers."""
        import pybullet as pb

        radius = closure.QUERY_RADIUS_M
        for _ in range(10):
            points = pb.getClosestPoints(body, obj, radius, physicsClientId=c)
            if points:
                return max(0.0, min(p[8] for p in points))
            radius *= 2
        return radius

    @staticmethod
    def _link_poses(world: World) -> dict[str, Pose]:
        import pybullet as pb

        c = world.client
        body = world.hand.body
        out: dict[str, Pose] = {}
        position, orientation = pb.getBasePositionAndOrientation(body, physicsClientId=c)
        out["palm"] = {"position": list(position), "quaternion_xyzw": list(orientation)}
        indices = [i for n, i in world.hand.link_index.items() if n != "palm"]
        states = pb.getLinkStates(body, indices, computeForwardKinematics=True, physicsClientId=c)
        names = {i: n for n, i in world.hand.link_index.items()}
        for index, state in zip(indices, states, strict=True):
            out[names[index]] = {
                "position": list(state[4]),
                "quaternion_xyzw": list(state[5]),
            }
        return out
