"""``physics=dynamic`` for one trial: the placed hand closes on the object as a free body.

:class:`FreeClosing` holds the dynamic world (:mod:`graspbo_worker.dynamics`) and the convex
parts of the concave meshes (:mod:`graspbo_worker.decomposition`). :meth:`FreeClosing.close`
takes the palm where the procedure placed it and each finger's first touch (from the
kinematic closing), lets the dynamics settle the grasp (and lift and shake it when asked),
and returns the grasp at rest in the object's own frame: the palm pose relative to the
object, the joints, the contact forces, and how far the object moved. The simulator then
measures the contacts on the exact mesh with the hand there.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from graspbo_worker.decomposition import ConvexParts
from graspbo_worker.dynamics import (
    DynamicWorld,
    LiftShake,
    Pressing,
    Settled,
    free_fall,
    lift_and_shake,
    settle,
)
from graspbo_worker.hands.base import HandModel
from graspbo_worker.world import ObjectModel

__all__ = ["FreeClosing", "Rest"]

Vector = NDArray[np.float64]


@dataclass(frozen=True)
class Rest:
    """A dynamic closing at rest, in the object's frame."""

    centre: Vector  # the palm relative to the object at rest
    rotation: NDArray[np.float64]
    joints: dict[str, float]
    stops: dict[str, str]
    forces: list[Pressing]  # the engine's contacts at rest
    displacement_m: float  # how far the object's centre of mass moved while closing
    rotation_rad: float  # and by how much it turned
    simulated_s: float
    mass_kg: float
    ejected: bool
    at_rest: bool  # False: taken at the closing's time limit while the object still crept
    lift: LiftShake | None


def _angle(rotation: NDArray[np.float64]) -> float:
    return math.acos(max(-1.0, min(1.0, (float(np.trace(rotation)) - 1.0) / 2.0)))


class FreeClosing:
    def __init__(self, assets_dir: Path, mu: float, cache_dir: Path | None = None) -> None:
        self.mu = mu
        self.parts = ConvexParts(assets_dir, cache_dir)
        self._world: DynamicWorld | None = None

    def world(self) -> DynamicWorld:
        if self._world is None or not self._world.is_connected():
            self._world = DynamicWorld()
        return self._world

    def close(
        self,
        obj: ObjectModel,
        hand_name: str,
        model: HandModel,
        urdf: Path,
        placement: tuple[Vector, NDArray[np.float64]],
        open_joints: Mapping[str, float],
        first_touch: Mapping[str, float],
        closure: str,
        mass_kg: float | None,
        lift_test: bool,
    ) -> Rest:
        world = self.world()
        world.reset()
        hand = world.hand(hand_name, str(urdf), model)
        parts = None
        if obj.sphere_radius_m is None and not obj.convex:
            assert obj.faces is not None
            parts = self.parts.get(obj.sha256, obj.vertices, obj.faces)
        assert obj.faces is not None
        free = world.free_object(
            f"{obj.sha256}:{obj.name}",
            sphere_radius_m=obj.sphere_radius_m,
            vertices=obj.vertices,
            faces=obj.faces,
            parts=parts,
            rho_m=obj.rho_m,
            mu=self.mu,
        )
        centre, rotation = placement
        settled: Settled = settle(
            world, hand, model, free, closure, centre, rotation, open_joints, first_touch,
            mass_kg,
        )  # fmt: skip
        lift = lift_and_shake(world, hand, free, rotation) if lift_test else None
        p, r = settled.object_position, settled.object_rotation
        return Rest(
            centre=r.T @ (centre - p),
            rotation=r.T @ rotation,
            joints=settled.joints,
            stops=settled.stops,
            forces=settled.forces,
            displacement_m=float(np.linalg.norm(p)),
            rotation_rad=_angle(r),
            simulated_s=settled.simulated_s,
            mass_kg=free.mass_kg if mass_kg is None else mass_kg,
            ejected=settled.ejected,
            at_rest=settled.at_rest,
            lift=lift,
        )

    def untouched(
        self,
        obj: ObjectModel,
        model: HandModel,
        placement: tuple[Vector, NDArray[np.float64]],
        open_joints: Mapping[str, float],
        closed: tuple[Mapping[str, float], Mapping[str, str]],
        closure: str,
        mass_kg: float | None,
        lift_test: bool,
    ) -> Rest:
        """The dynamic closing of a hand whose fingers sweep past the object without touching
        it (the kinematic closing stopped none of them on it): nothing pushes the object, so
        it does not move and the fingers end where the kinematic closing left them. Exact,
        and it skips the closing's few hundred steps."""
        assert obj.faces is not None
        mass = self.world().mass_properties(
            f"{obj.sha256}:{obj.name}", obj.vertices, obj.faces, obj.sphere_radius_m
        )[0]
        joints, stops = closed
        drives = model.drives(closure)
        simulated = max(
            (abs(joints[d.joint] - open_joints[d.joint]) / d.velocity for d in drives),
            default=0.0,
        )
        centre, rotation = placement
        return Rest(
            centre=centre,
            rotation=rotation,
            joints=dict(joints),
            stops=dict(stops),
            forces=[],
            displacement_m=0.0,
            rotation_rad=0.0,
            simulated_s=simulated,
            mass_kg=mass if mass_kg is None else mass_kg,
            ejected=False,
            at_rest=True,
            lift=free_fall(rotation) if lift_test else None,
        )

    def close_world(self) -> None:
        if self._world is not None:
            self._world.close()
            self._world = None
