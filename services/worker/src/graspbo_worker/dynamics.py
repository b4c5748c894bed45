"""The hand closing on a free object in PyBullet's dynamics (``physics=dynamic``).

The paper's simulator (OpenRAVE's grasper) keeps the object still while each finger closes to
its first touch; nothing pulls a free object into the palm, so its best grasps are the
touch tolerance's artefacts. Here the object is a free rigid body (mass and inertia of the
solid mesh at ``DENSITY_KG_M3`` unless a mass is given; a concave mesh moves as its convex
parts, :mod:`graspbo_worker.decomposition`). The hand, its palm where the procedure placed
it (an arm holds it), closes every finger at once under torque-limited motors
(:mod:`graspbo_worker.hands.drives`), without gravity, until every finger stalls or reaches
its limit and the object is at rest; the contacts push the object as they would a real one.
:func:`settle` returns where the object came to rest, the joints and the contact forces;
the simulator then measures the contacts and the quality on the exact mesh, as it does for
the kinematic grasper.

The free flight of the fingers before any touches the object is not simulated step by step:
each finger closes at its constant speed until its first touch, which the kinematic
closing has already found (exactly: the object has not moved yet), so the dynamics start
``LEAD_S`` before the earliest first touch, from that state. A start state that overlaps
anything (the fingers' own paths may cross before their first touches) starts from open.

``lift_and_shake`` then tests the settled grasp: gravity on, the hand lifts and shakes the
object. The hand's base stays fixed in this world, so its motion enters as what it is in
the hand's frame, a uniform inertial force: gravity minus the hand's acceleration, set at
every step (exact for a hand that translates, as these motions do).
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from graspbo_common.errors import GraspboError
from numpy.typing import NDArray

from graspbo_worker._pybullet import pybullet as load_pybullet
from graspbo_worker.hands.base import HandModel
from graspbo_worker.hands.drives import FingerDrive
from graspbo_worker.pose import matrix_to_quaternion, quaternion_to_matrix

__all__ = [
    "DENSITY_KG_M3",
    "DynamicWorld",
    "FreeObject",
    "LiftShake",
    "Pressing",
    "Settled",
    "SimulationError",
    "lift_and_shake",
    "settle",
]

Vector = NDArray[np.float64]

STEP_S = 1.0 / 240.0  # PyBullet's default step
# Fewer iterations let the squeezed object sink millimetres into the palm (10: ~7 mm); the
# residual below ends most steps' iterations well before this.
SOLVER_ITERATIONS = 100
SOLVER_RESIDUAL = 1e-7  # PyBullet's default
# The share of a contact's penetration the solver removes per step. At Bullet's default (0.2)
# a squeezed object sinks millimetres into the fingers and stays there (the mug's convex parts:
# 4.7 mm, the wine glass's: 7.8 mm). With 0.95 (and 100 iterations) the deepest overlap at rest
# on 21 x 21 maps is at most 0.63 mm (the wine glass; 0.28 mm elsewhere), and fewer closings fail
# or creep (docs/physics.md).
CONTACT_ERP = 0.95
LEAD_S = 0.02
DENSITY_KG_M3 = 1000.0  # water: a filled container, a solid plastic part
# A closing not at rest this long after its first touch ends there: taken as it is if the
# fingers have stalled and the object only creeps (below CREEP_SPEED_M_S) in the hand, else
# a failed evaluation.
MAX_CLOSING_S = 1.5
CREEP_SPEED_M_S = 0.01
CHECK_EVERY = 4  # steps between rest checks
REST_WINDOW = 7  # checks: 6 x 4 steps = 0.1 s
REST_MOVE_M = 2e-4
REST_TURN_RAD = 5e-3
STALL_FRACTION = 0.02  # a motor below this share of its speed has stalled
LIMIT_TOLERANCE = 1e-3
BLOW_UP_SPEED_M_S = 20.0
EJECTED_MARGIN_M = 0.02
# A free object this much farther from the stalled hand than at the last check drifts away.
DRIFT_M = 1e-4
DRIFT_RANGE_M = 0.05
GEAR_MAX_FORCE = 100.0
GEAR_ERP = 0.8
FINGER_DAMPING = 0.0
HOLD_EFFORT = 50.0  # the spread's worm drive: does not give
HAND_FRICTION = 1.0  # Bullet multiplies the two bodies' coefficients: the object's is mu
# Torsional friction of a contact patch: a hard point contact lets a squeezed object spin
# about the contact normal for ever; a patch of radius a resists with (2/3) mu a N (a = 3 mm,
# mu = 0.5: 1 mm times the normal force).
SPINNING_FRICTION_M = 1e-3
# And it rolls against the patch's deformation: a point contact lets a squeezed sphere creep
# round in the hand for ever (solver drift, a few mm/s).
ROLLING_FRICTION_M = 1e-4
# PyBullet's default velocity damping of a body (the air, the engine's own losses).
OBJECT_DAMPING = 0.04


class SimulationError(GraspboError, RuntimeError):
    """The dynamics blew up (a non-finite pose, an absurd speed) or did not come to rest."""


@dataclass
class FreeObject:
    """An object as a free body of one dynamic world: its shape, kept, and its body, made
    anew for every closing (Bullet keeps contact points and solver impulses between steps
    for each pair of bodies, which would make a closing depend on the one before)."""

    shape: int
    mu: float
    mass_kg: float
    inertia_diagonal: tuple[float, float, float]  # at DENSITY_KG_M3's mass
    rho_m: float
    # The principal axes (columns, object frame). PyBullet's base pose is its inertial
    # frame's: the object's pose is that pose turned back by these axes.
    axes: NDArray[np.float64] = field(default_factory=lambda: np.eye(3))
    body: int = -1


@dataclass(frozen=True)
class DynamicHand:
    body: int
    joint_index: dict[str, int]
    link_index: dict[str, int]  # link name -> index (palm -1)
    gears: dict[str, int]  # coupled joint -> its gear constraint


class Pressing(NamedTuple):
    """One of the engine's contact points at rest, in the object's frame at the start."""

    link: str
    point: Vector  # on the object
    outward: Vector  # the contact normal, from the object towards the link
    force_n: float  # the normal force it presses with


@dataclass(frozen=True)
class Settled:
    """Where the closing came to rest (object frame at the start = this world's frame)."""

    object_position: Vector
    object_rotation: NDArray[np.float64]
    joints: dict[str, float]
    stops: dict[str, str]
    forces: list[Pressing]
    simulated_s: float
    steps: int
    ejected: bool  # pushed out of the hand's reach before coming to rest
    at_rest: bool = True  # False: taken at MAX_CLOSING_S while it still crept


@dataclass(frozen=True)
class LiftShake:
    """What the lift-and-shake test did to a settled grasp."""

    held: bool
    slip_m: float  # the object's displacement relative to the palm, start to end
    survived: tuple[str, ...]  # the phases after which the object was still in the hand
    phases: tuple[str, ...]
    steps: int

    def to_dict(self) -> dict[str, object]:
        return {
            "held": self.held,
            "slip_m": self.slip_m,
            "survived": list(self.survived),
            "phases": list(self.phases),
        }


def _quat(rotation: NDArray[np.float64]) -> tuple[float, float, float, float]:
    return matrix_to_quaternion(rotation)


class DynamicWorld:
    """One PyBullet client for the dynamics (the kinematic world's static meshes would
    collide with a free copy of themselves): the hands and the free objects."""

    def __init__(self) -> None:
        pb = load_pybullet()
        self.client = pb.connect(pb.DIRECT)
        self._hands: dict[str, DynamicHand] = {}
        self._objects: dict[str, FreeObject] = {}
        self._mass_properties: dict[
            str, tuple[float, tuple[float, float, float], NDArray[np.float64]]
        ] = {}
        # Kept across resets, as the mass properties: an object's parts as one OBJ text (the
        # hulls' faces, which take longer to write out than the engine takes to read them).
        self._compound_obj: dict[str, str] = {}
        self.reset()

    def reset(self) -> None:
        """An empty world. Bullet keeps contact points and their impulses between steps for
        every pair of touching bodies (the hand's own links too), which would make a closing
        depend on the ones before it: every closing starts from an empty world, so that the
        same request gives the same outcome bit for bit whatever came before."""
        import pybullet as pb

        pb.resetSimulation(physicsClientId=self.client)
        pb.setGravity(0, 0, 0, physicsClientId=self.client)
        pb.setPhysicsEngineParameter(
            fixedTimeStep=STEP_S,
            numSolverIterations=SOLVER_ITERATIONS,
            deterministicOverlappingPairs=1,
            solverResidualThreshold=SOLVER_RESIDUAL,
            contactERP=CONTACT_ERP,
            physicsClientId=self.client,
        )
        self._hands.clear()
        self._objects.clear()

    def hand(self, name: str, urdf: str, model: HandModel) -> DynamicHand:
        cached = self._hands.get(name)
        if cached is not None:
            return cached
        import pybullet as pb

        c = self.client
        body = pb.loadURDF(
            urdf, useFixedBase=True, flags=pb.URDF_USE_SELF_COLLISION, physicsClientId=c
        )
        joints: dict[str, int] = {}
        links: dict[str, int] = {"palm": -1}
        for j in range(pb.getNumJoints(body, physicsClientId=c)):
            info = pb.getJointInfo(body, j, physicsClientId=c)
            joints[info[1].decode()] = j
            links[info[12].decode()] = j
        for link in links.values():
            pb.changeDynamics(
                body, link, lateralFriction=HAND_FRICTION, restitution=0.0,
                linearDamping=0.0, angularDamping=0.0, jointDamping=FINGER_DAMPING,
                physicsClientId=c,
            )  # fmt: skip
        for pair in model.self_collision_exempt:
            a, b = sorted(pair)
            pb.setCollisionFilterPair(body, body, links[a], links[b], 0, physicsClientId=c)
        gears: dict[str, int] = {}
        for drive in model.drives("rigid"):
            pb.setJointMotorControl2(
                body, joints[drive.joint], pb.VELOCITY_CONTROL, force=0, physicsClientId=c
            )
            if drive.coupled is None:
                continue
            coupled = drive.coupled
            pb.setJointMotorControl2(
                body, joints[coupled.joint], pb.VELOCITY_CONTROL, force=0, physicsClientId=c
            )
            gear = pb.createConstraint(
                body, joints[drive.joint], body, joints[coupled.joint], pb.JOINT_GEAR,
                [1, 0, 0], [0, 0, 0], [0, 0, 0], physicsClientId=c,
            )  # fmt: skip
            # Bullet's gear: q_a + ratio q_b = target, so q_b = q_a / 3 + bend needs
            # ratio -3 and target -3 bend.
            pb.changeConstraint(
                gear, gearRatio=-1.0 / coupled.ratio, erp=GEAR_ERP, maxForce=GEAR_MAX_FORCE,
                relativePositionTarget=-coupled.offset / coupled.ratio, physicsClientId=c,
            )  # fmt: skip
            gears[coupled.joint] = gear
        hand = DynamicHand(body, joints, links, gears)
        self._hands[name] = hand
        return hand

    def free_object(
        self,
        key: str,
        *,
        sphere_radius_m: float | None,
        vertices: NDArray[np.float64],
        faces: NDArray[np.int64],
        parts: Sequence[NDArray[np.float64]] | None,
        rho_m: float,
        mu: float,
    ) -> FreeObject:
        """The object's free body, made on first use: the exact sphere, the mesh's hull
        (``parts`` None: a convex mesh) or its convex parts."""
        cached = self._objects.get(key)
        if cached is not None:
            return cached
        import pybullet as pb

        c = self.client
        mass, inertia, axes = self.mass_properties(key, vertices, faces, sphere_radius_m)
        if sphere_radius_m is not None:
            shape = pb.createCollisionShape(
                pb.GEOM_SPHERE, radius=sphere_radius_m, physicsClientId=c
            )
        elif parts is None:
            shape = pb.createCollisionShape(
                pb.GEOM_MESH, vertices=vertices.tolist(), physicsClientId=c
            )
        else:
            text = self._compound_obj.get(key)
            if text is None:
                text = self._compound_obj[key] = _compound_obj(parts)
            shape = _compound_shape(c, text)
        obj = FreeObject(shape, mu, mass, inertia, rho_m, axes)
        self._objects[key] = obj
        return obj

    def mass_properties(
        self,
        key: str,
        vertices: NDArray[np.float64],
        faces: NDArray[np.int64],
        sphere_radius_m: float | None,
    ) -> tuple[float, tuple[float, float, float], NDArray[np.float64]]:
        """The object's mass at DENSITY_KG_M3, principal moments and axes (kept across
        resets: the same mesh's)."""
        known = self._mass_properties.get(key)
        if known is None:
            known = _mass_properties(vertices, faces, sphere_radius_m)
            self._mass_properties[key] = known
        return known

    def fresh_body(self, obj: FreeObject, mass_kg: float | None) -> None:
        """Replace the object's body by a new one at rest at the origin (mass ``mass_kg``,
        else its mesh's; the inertia scales with it)."""
        import pybullet as pb

        c = self.client
        if obj.body >= 0:
            pb.removeBody(obj.body, physicsClientId=c)
        mass = obj.mass_kg if mass_kg is None else mass_kg
        scale = mass / obj.mass_kg
        obj.body = pb.createMultiBody(
            baseMass=mass,
            baseCollisionShapeIndex=obj.shape,
            baseInertialFrameOrientation=_quat(obj.axes),
            physicsClientId=c,
        )
        pb.changeDynamics(
            obj.body, -1, lateralFriction=obj.mu, spinningFriction=SPINNING_FRICTION_M,
            rollingFriction=ROLLING_FRICTION_M, restitution=0.0, linearDamping=OBJECT_DAMPING,
            angularDamping=OBJECT_DAMPING, collisionMargin=0.0,
            localInertiaDiagonal=[m * scale for m in obj.inertia_diagonal],
            physicsClientId=c,
        )  # fmt: skip

    def is_connected(self) -> bool:
        import pybullet as pb

        return bool(pb.isConnected(self.client))

    def close(self) -> None:
        import pybullet as pb

        if pb.isConnected(self.client):
            pb.disconnect(self.client)


def _compound_obj(parts: Sequence[NDArray[np.float64]]) -> str:
    """The convex parts as one OBJ text of several objects, each its hull's faces."""
    from scipy.spatial import ConvexHull

    lines, base = [], 1
    for k, part in enumerate(parts):
        hull = ConvexHull(part)
        points = part[hull.vertices]
        renumber = {int(v): i for i, v in enumerate(hull.vertices)}
        lines.append(f"o part{k}")
        lines += [f"v {x!r} {y!r} {z!r}" for x, y, z in points.tolist()]
        lines += [
            "f " + " ".join(str(base + renumber[int(v)]) for v in simplex)
            for simplex in hull.simplices
        ]
        base += len(points)
    return "\n".join(lines) + "\n"


def _compound_shape(client: int, obj_text: str) -> int:
    """One compound shape of convex hulls: PyBullet makes one from an OBJ file of several
    objects (and from nothing else without links that would each need a mass)."""
    import os
    import tempfile

    import pybullet as pb

    handle, path = tempfile.mkstemp(suffix=".obj", prefix="graspbo-parts-")
    try:
        with os.fdopen(handle, "w") as out:
            out.write(obj_text)
        return int(pb.createCollisionShape(pb.GEOM_MESH, fileName=path, physicsClientId=client))
    finally:
        os.unlink(path)


def _mass_properties(
    vertices: NDArray[np.float64], faces: NDArray[np.int64], sphere_radius_m: float | None
) -> tuple[float, tuple[float, float, float], NDArray[np.float64]]:
    """Mass at DENSITY_KG_M3, principal moments and axes (columns) of the solid (the convex
    hull's for a mesh that does not enclose a volume)."""
    if sphere_radius_m is not None:
        mass = DENSITY_KG_M3 * 4.0 / 3.0 * math.pi * sphere_radius_m**3
        moment = 0.4 * mass * sphere_radius_m**2
        return mass, (moment, moment, moment), np.eye(3)
    import trimesh

    mesh = trimesh.Trimesh(vertices, faces, process=False)
    if not mesh.is_volume:
        mesh = mesh.convex_hull
    mesh.density = DENSITY_KG_M3
    moments = np.asarray(mesh.principal_inertia_components, dtype=float)
    axes = np.array(mesh.principal_inertia_vectors, dtype=float).T  # rows -> columns
    if np.linalg.det(axes) < 0:
        axes[:, 2] = -axes[:, 2]
    return float(mesh.mass), (float(moments[0]), float(moments[1]), float(moments[2])), axes


@dataclass
class _Motors:
    """The fingers' motors during one closing, and which have let their gear go."""

    hand: DynamicHand
    drives: tuple[FingerDrive, ...]
    client: int
    released: set[str] = field(default_factory=set)

    def start(self, held: Mapping[str, float]) -> None:
        import pybullet as pb

        h, c = self.hand, self.client
        for name, value in held.items():
            pb.setJointMotorControl2(
                h.body, h.joint_index[name], pb.POSITION_CONTROL, targetPosition=value,
                force=HOLD_EFFORT, physicsClientId=c,
            )  # fmt: skip
        for d in self.drives:
            pb.setJointMotorControl2(
                h.body, h.joint_index[d.joint], pb.VELOCITY_CONTROL,
                targetVelocity=d.direction * d.velocity, force=d.effort, physicsClientId=c,
            )  # fmt: skip
            if d.coupled is not None:
                pb.setJointMotorControl2(
                    h.body, h.joint_index[d.coupled.joint], pb.VELOCITY_CONTROL, force=0,
                    physicsClientId=c,
                )  # fmt: skip
                pb.changeConstraint(
                    h.gears[d.coupled.joint], maxForce=GEAR_MAX_FORCE, physicsClientId=c
                )

    def joint_states(self) -> dict[str, tuple[float, float]]:
        import pybullet as pb

        h = self.hand
        names = list(h.joint_index)
        states = pb.getJointStates(
            h.body, [h.joint_index[n] for n in names], physicsClientId=self.client
        )
        return {n: (s[0], s[1]) for n, s in zip(names, states, strict=True)}

    def stalled(self, states: Mapping[str, tuple[float, float]]) -> bool:
        """Whether every finger has stopped (its motor joint, and a released coupled joint)."""
        quiet = True
        for d in self.drives:
            q, v = states[d.joint]
            moving = d.direction * v > STALL_FRACTION * d.velocity
            at_limit = abs(q - d.limit) <= LIMIT_TOLERANCE
            if moving and not at_limit:
                quiet = False
                continue
            c = d.coupled
            if c is None:
                continue
            if d.breakaway and c.joint not in self.released:
                self._release(d)
                quiet = False
                continue
            if c.joint in self.released:
                qc, vc = states[c.joint]
                if vc > STALL_FRACTION * c.velocity and abs(qc - c.limit) > LIMIT_TOLERANCE:
                    quiet = False
        return quiet

    def _release(self, drive: FingerDrive) -> None:
        """The TorqueSwitch: the gear lets go and the distal closes alone."""
        import pybullet as pb

        assert drive.coupled is not None
        h, c = self.hand, self.client
        pb.changeConstraint(h.gears[drive.coupled.joint], maxForce=0.0, physicsClientId=c)
        pb.setJointMotorControl2(
            h.body, h.joint_index[drive.coupled.joint], pb.VELOCITY_CONTROL,
            targetVelocity=drive.coupled.velocity, force=drive.coupled.effort,
            physicsClientId=c,
        )  # fmt: skip
        self.released.add(drive.coupled.joint)


def start_state(
    drives: Sequence[FingerDrive],
    open_joints: Mapping[str, float],
    first_touch: Mapping[str, float],
) -> tuple[dict[str, float], dict[str, float], float]:
    """Joint values and velocities ``LEAD_S`` before the earliest first touch, and that time:
    every finger at its constant closing speed from open (``first_touch``: each finger's motor
    joint where it first touches, as the kinematic closing found it)."""
    times = [abs(first_touch[d.joint] - open_joints[d.joint]) / d.velocity for d in drives]
    t0 = max(0.0, min(times, default=0.0) - LEAD_S)
    values, speeds = dict(open_joints), {}
    for d in drives:
        q = open_joints[d.joint] + d.direction * d.velocity * t0
        values[d.joint] = q
        speeds[d.joint] = d.direction * d.velocity
        if d.coupled is not None:
            values[d.coupled.joint] = d.coupled.ratio * q + d.coupled.offset
            speeds[d.coupled.joint] = d.coupled.ratio * speeds[d.joint]
    return values, speeds, t0


def _place(
    world: DynamicWorld,
    hand: DynamicHand,
    obj: FreeObject,
    centre: Vector,
    rotation: NDArray[np.float64],
    values: Mapping[str, float],
    speeds: Mapping[str, float],
) -> None:
    import pybullet as pb

    c = world.client
    pb.resetBasePositionAndOrientation(
        hand.body, centre.tolist(), _quat(rotation), physicsClientId=c
    )
    for name, value in values.items():
        pb.resetJointState(
            hand.body, hand.joint_index[name], value, speeds.get(name, 0.0), physicsClientId=c
        )
    pb.resetBasePositionAndOrientation(obj.body, [0, 0, 0], _quat(obj.axes), physicsClientId=c)
    pb.resetBaseVelocity(obj.body, [0, 0, 0], [0, 0, 0], physicsClientId=c)


def _overlaps(world: DynamicWorld, hand: DynamicHand, obj: FreeObject, model: HandModel) -> bool:
    """Whether the hand overlaps the object, or two links that may collide overlap."""
    import pybullet as pb

    c = world.client
    if any(p[8] < -1e-4 for p in pb.getClosestPoints(hand.body, obj.body, 0.0, physicsClientId=c)):
        return True
    exempt = {frozenset({hand.link_index[a] for a in pair}) for pair in model.self_collision_exempt}
    for p in pb.getClosestPoints(hand.body, hand.body, 0.0, physicsClientId=c):
        if p[3] != p[4] and frozenset({p[3], p[4]}) not in exempt and p[8] < -1e-4:
            return True
    return False


def settle(
    world: DynamicWorld,
    hand: DynamicHand,
    model: HandModel,
    obj: FreeObject,
    closure: str,
    centre: Vector,
    rotation: NDArray[np.float64],
    open_joints: Mapping[str, float],
    first_touch: Mapping[str, float],
    mass_kg: float | None = None,
) -> Settled:
    """Close ``model``'s fingers on the free object with the palm at ``(centre, rotation)``
    (object frame) until everything is at rest (module docstring)."""
    import pybullet as pb

    c = world.client
    world.fresh_body(obj, mass_kg)
    drives = model.drives(closure)
    values, speeds, t0 = start_state(drives, open_joints, first_touch)
    _place(world, hand, obj, centre, rotation, values, speeds)
    if t0 > 0 and _overlaps(world, hand, obj, model):
        values, speeds, t0 = start_state(drives, open_joints, open_joints)
        _place(world, hand, obj, centre, rotation, values, speeds)
    driven = {d.joint for d in drives} | {d.coupled.joint for d in drives if d.coupled}
    motors = _Motors(hand, drives, c)
    motors.start({n: v for n, v in open_joints.items() if n not in driven})
    pb.setGravity(0, 0, 0, physicsClientId=c)
    # Past the fingertips' reach from the palm the hand can no longer touch the object.
    reach = model.spec.reach_m + obj.rho_m + EJECTED_MARGIN_M
    steps, ejected, at_rest = _close_until_rest(world, hand, obj, motors, centre, reach)
    return _settled(world, hand, obj, motors, t0 + steps * STEP_S, steps, ejected, at_rest)


def _close_until_rest(
    world: DynamicWorld,
    hand: DynamicHand,
    obj: FreeObject,
    motors: _Motors,
    centre: Vector,
    reach: float,
) -> tuple[int, bool, bool]:
    """Step until the closing is at rest: the steps, whether the object was pushed out of
    reach, and whether it came to rest (else it is taken creeping at the time limit)."""
    import pybullet as pb

    c = world.client
    steps, ejected = 0, False
    last_gap: float | None = None
    recent: list[Vector] = []  # the object's positions at the last REST_WINDOW checks
    limit = int(MAX_CLOSING_S / STEP_S)
    window: list[tuple[Vector, NDArray[np.float64]] | None] = []
    while True:
        for _ in range(CHECK_EVERY):
            pb.stepSimulation(physicsClientId=c)
        steps += CHECK_EVERY
        position, speed, _ = _object_motion(world, obj)
        if float(np.linalg.norm(position - centre)) > reach:
            ejected = True
            break
        stalled = motors.stalled(motors.joint_states())
        # Thrown off: the hand has stopped, and the object, touching nothing, drifts away
        # from it (without gravity it keeps going: nothing will touch it again).
        gap = _gap(world, hand, obj) if stalled else None
        if gap is not None and last_gap is not None and gap > last_gap + DRIFT_M:
            ejected = True
            break
        last_gap = gap
        # At rest: every finger stalled, and the object has stayed within REST_MOVE_M and
        # REST_TURN_RAD of where it was REST_WINDOW checks ago (a window, not a speed: a
        # contact that chatters on a hull's edge never has a speed of zero).
        window.append(object_pose(world, obj) if stalled else None)
        window = window[-REST_WINDOW:]
        if len(window) == REST_WINDOW and all(w is not None for w in window):
            first, last = window[0], window[-1]
            assert first is not None and last is not None
            moved = float(np.linalg.norm(last[0] - first[0]))
            turned = _angle_between(first[1], last[1])
            if moved < REST_MOVE_M and turned < REST_TURN_RAD:
                break
        recent = [*recent[-(REST_WINDOW - 1) :], position]
        if steps >= limit:
            _take_creeping(world, hand, obj, recent, speed)
            break
    return steps, ejected, steps < limit or ejected


def _take_creeping(
    world: DynamicWorld, hand: DynamicHand, obj: FreeObject, recent: list[Vector], speed: float
) -> None:
    """At the time limit: like a real hand's close command, which ends when its motors have
    stalled, a held object that still creeps round in the hand is taken where it is; else
    SimulationError. Its speed is taken over the last window (``recent``): a contact
    chattering on a hull's edge has an instantaneous speed of centimetres a second while the
    object stays put."""
    span = max(1, len(recent) - 1) * CHECK_EVERY * STEP_S
    creep = float(np.linalg.norm(recent[-1] - recent[0])) / span
    if len(recent) == REST_WINDOW and creep < CREEP_SPEED_M_S and _touching(world, hand, obj):
        return
    raise SimulationError(
        f"the closing did not come to rest within {MAX_CLOSING_S:g} s of simulated time "
        f"(object speed {creep * 1e3:.1f} mm/s over the last {span:.2f} s, "
        f"{speed * 1e3:.1f} mm/s at the end)"
    )


def _gap(world: DynamicWorld, hand: DynamicHand, obj: FreeObject) -> float | None:
    """The hand-object distance when they do not touch (None when they do), up to
    ``DRIFT_RANGE_M``."""
    import pybullet as pb

    c = world.client
    if pb.getContactPoints(hand.body, obj.body, physicsClientId=c):
        return None
    points = pb.getClosestPoints(hand.body, obj.body, DRIFT_RANGE_M, physicsClientId=c)
    gap = min((float(p[8]) for p in points), default=DRIFT_RANGE_M)
    return gap if gap > 0.0 else None


def _touching(world: DynamicWorld, hand: DynamicHand, obj: FreeObject) -> bool:
    import pybullet as pb

    return bool(pb.getContactPoints(hand.body, obj.body, physicsClientId=world.client))


def _angle_between(a: NDArray[np.float64], b: NDArray[np.float64]) -> float:
    cosine = (float(np.trace(a.T @ b)) - 1.0) / 2.0
    return math.acos(max(-1.0, min(1.0, cosine)))


def _object_motion(world: DynamicWorld, obj: FreeObject) -> tuple[Vector, float, float]:
    """The object's position, speed and spin, or SimulationError when they are not finite
    or absurd."""
    import pybullet as pb

    c = world.client
    position, orientation = pb.getBasePositionAndOrientation(obj.body, physicsClientId=c)
    linear, angular = pb.getBaseVelocity(obj.body, physicsClientId=c)
    p = np.asarray(position, dtype=float)
    speed, spin = float(np.linalg.norm(linear)), float(np.linalg.norm(angular))
    if not (np.all(np.isfinite(p)) and np.all(np.isfinite(orientation))) or not (
        speed < BLOW_UP_SPEED_M_S and math.isfinite(spin)
    ):
        raise SimulationError(
            "the dynamics blew up (the object's pose or speed is not finite or above "
            f"{BLOW_UP_SPEED_M_S:g} m/s)"
        )
    return p, speed, spin


def object_pose(world: DynamicWorld, obj: FreeObject) -> tuple[Vector, NDArray[np.float64]]:
    import pybullet as pb

    position, orientation = pb.getBasePositionAndOrientation(obj.body, physicsClientId=world.client)
    inertial = quaternion_to_matrix(tuple(orientation))
    return np.asarray(position, dtype=float), inertial @ obj.axes.T


def _settled(
    world: DynamicWorld,
    hand: DynamicHand,
    obj: FreeObject,
    motors: _Motors,
    simulated_s: float,
    steps: int,
    ejected: bool,
    at_rest: bool = True,
) -> Settled:
    import pybullet as pb

    c = world.client
    position, rotation = object_pose(world, obj)
    states = motors.joint_states()
    joints = {n: s[0] for n, s in states.items()}
    names = {i: n for n, i in hand.link_index.items()}
    forces = []
    touching: set[int] = set()
    for p in pb.getContactPoints(hand.body, obj.body, physicsClientId=c):
        link = int(p[3])
        touching.add(link)
        # The point on the object and the normal, in its frame at the start (the hand's
        # frame is fixed); Bullet's normal on B points from the object (B) to the hand.
        on_object = rotation.T @ (np.asarray(p[6], dtype=float) - position)
        outward = rotation.T @ np.asarray(p[7], dtype=float)
        forces.append(Pressing(names.get(link, str(link)), on_object, outward, float(p[9])))
    self_touching: set[int] = set()
    for p in pb.getContactPoints(hand.body, hand.body, physicsClientId=c):
        self_touching |= {int(p[3]), int(p[4])}
    stops = {}
    for d in motors.drives:
        links = _finger_links(c, hand, d)
        q = joints[d.joint]
        if links & touching:
            stops[d.finger] = "object"
        elif links & self_touching:
            stops[d.finger] = "hand"
        else:
            stops[d.finger] = "limit" if abs(q - d.limit) <= 10 * LIMIT_TOLERANCE else "object"
    return Settled(position, rotation, joints, stops, forces, simulated_s, steps, ejected, at_rest)


def _finger_links(client: int, hand: DynamicHand, drive: FingerDrive) -> set[int]:
    """The links a finger's joints move: its motor joint's child and the coupled joint's."""
    links = {hand.joint_index[drive.joint]}
    if drive.coupled is not None:
        links.add(hand.joint_index[drive.coupled.joint])
    # Links fixed to those (the parallel gripper's pads) move with them.
    import pybullet as pb

    extra = set()
    for _, index in hand.link_index.items():
        if index < 0:
            continue
        parent = pb.getJointInfo(hand.body, index, physicsClientId=client)[16]
        if parent in links:
            extra.add(index)
    return links | extra


# -- lift and shake -------------------------------------------------------------------------

GRAVITY_M_S2 = 9.81
LIFT_ACCELERATION_M_S2 = 2.0  # up to 0.2 m/s in 0.1 s, then 0.2 s at that speed
LIFT_S = (0.1, 0.2)
SHAKE_AMPLITUDE_M = 0.01
SHAKE_FREQUENCY_HZ = 4.0
SHAKE_CYCLES = 2
# The shaking directions in the hand's frame: along the approach axis (pulling the object
# out of the hand and pushing it in) and across the closing plane (hand x: up at zero roll).
SHAKE_AXES: dict[str, tuple[float, float, float]] = {
    "shake_approach": (0.0, 0.0, 1.0),
    "shake_across": (1.0, 0.0, 0.0),
}
HELD_SLIP_M = 0.02  # an object that slid more than this has not been held


def _accelerations(rotation: NDArray[np.float64]) -> Iterator[tuple[str, Vector]]:
    """(phase, the hand's acceleration in the world) for every step of the test."""
    up = np.array([0.0, 0.0, 1.0])
    accelerate, hold = (round(t / STEP_S) for t in LIFT_S)
    for k in range(accelerate + hold):
        yield "lift", (LIFT_ACCELERATION_M_S2 * up if k < accelerate else np.zeros(3))
    omega = 2.0 * math.pi * SHAKE_FREQUENCY_HZ
    steps = round(SHAKE_CYCLES / SHAKE_FREQUENCY_HZ / STEP_S)
    for phase, axis in SHAKE_AXES.items():
        direction = rotation @ np.asarray(axis)
        for k in range(steps):
            # x(t) = A sin(w t): a(t) = -A w^2 sin(w t), starting and ending at rest.
            yield phase, -SHAKE_AMPLITUDE_M * omega**2 * math.sin(omega * k * STEP_S) * direction


def lift_and_shake(
    world: DynamicWorld,
    hand: DynamicHand,
    obj: FreeObject,
    rotation: NDArray[np.float64],
) -> LiftShake:
    """Lift the settled grasp against gravity, then shake it along ``SHAKE_AXES``; the
    fingers' motors keep squeezing as they closed."""
    import pybullet as pb

    c = world.client
    start, _ = object_pose(world, obj)
    phases: list[str] = []
    survived: list[str] = []
    steps = 0
    held = True
    current = None
    for phase, acceleration in _accelerations(rotation):
        if phase != current:
            if current is not None and held:
                held = _in_hand(world, hand, obj, start)
                if held:
                    survived.append(current)
            current = phase
            phases.append(phase)
        effective = np.array([0.0, 0.0, -GRAVITY_M_S2]) - acceleration
        pb.setGravity(*effective.tolist(), physicsClientId=c)
        pb.stepSimulation(physicsClientId=c)
        steps += 1
        _object_motion(world, obj)
    if held and current is not None:
        held = _in_hand(world, hand, obj, start)
        if held:
            survived.append(current)
    pb.setGravity(0, 0, 0, physicsClientId=c)
    end, _ = object_pose(world, obj)
    slip = float(np.linalg.norm(end - start))
    return LiftShake(held, slip, tuple(survived), tuple(phases), steps)


def free_fall(rotation: NDArray[np.float64]) -> LiftShake:
    """The lift-and-shake test of an object the hand never touched: it stays where it floats
    while the hand moves off, so relative to the palm it moves as the inertial force drives
    it, stepped as the engine steps a free body (semi-implicit Euler, the body's damping)."""
    velocity, position = np.zeros(3), np.zeros(3)
    keep = (1.0 - OBJECT_DAMPING) ** STEP_S
    phases: list[str] = []
    steps = 0
    for phase, acceleration in _accelerations(rotation):
        if not phases or phases[-1] != phase:
            phases.append(phase)
        velocity = (velocity + (np.array([0.0, 0.0, -GRAVITY_M_S2]) - acceleration) * STEP_S) * keep
        position = position + velocity * STEP_S
        steps += 1
    return LiftShake(False, float(np.linalg.norm(position)), (), tuple(phases), steps)


def _in_hand(world: DynamicWorld, hand: DynamicHand, obj: FreeObject, start: Vector) -> bool:
    import pybullet as pb

    position, _ = object_pose(world, obj)
    if float(np.linalg.norm(position - start)) > HELD_SLIP_M:
        return False
    return bool(pb.getContactPoints(hand.body, obj.body, physicsClientId=world.client))
