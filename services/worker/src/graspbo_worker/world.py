"""The PyBullet world of one worker process: the hands and the objects, built once.

Objects are static triangle meshes (``GEOM_FORCE_CONCAVE_TRIMESH``, mass 0), so the mug,
the wine glass and the star prism keep their concavity for collision; the sphere, being
one, collides as the exact primitive (its mesh still gives ρ and the support). Each body is
created on first use and cached, all at the origin (closest-point queries are pairwise, so
they never see each other; nor do the hands, each loaded from its URDF on first use). A hand
is a fixed-base multibody whose pose and joints are reset for every trial; nothing is
reloaded between trials.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from graspbo_common.errors import GraspboError
from graspbo_common.hands import DEFAULT_HAND
from graspbo_common.mesh_object import MeshObject
from graspbo_common.objects import OBJECT_NAMES, Sphere, get_object
from numpy.typing import NDArray

from graspbo_worker import closure
from graspbo_worker._pybullet import (
    DISTANCE,
    LINK_FRAME_ORIENTATION,
    LINK_FRAME_POSITION,
    NORMAL_ON_B,
    POSITION_ON_B,
)
from graspbo_worker._pybullet import pybullet as load_pybullet
from graspbo_worker.assets_build import MANIFEST
from graspbo_worker.hands import hand_model
from graspbo_worker.hands.base import SurfaceSamples
from graspbo_worker.normals import SmoothNormals
from graspbo_worker.pose import matrix_to_quaternion

__all__ = ["AssetError", "HandBody", "ObjectModel", "World", "load_manifest", "read_obj"]


class AssetError(GraspboError, ValueError):
    """An asset file (manifest, mesh, URDF) is missing or not what it must be."""


_REGENERATE = "regenerate the assets with `graspbo assets`"


def _z_along(direction: NDArray[np.float64]) -> tuple[float, float, float, float]:
    """A quaternion (xyzw) turning local z onto ``direction``."""
    z = direction / float(np.linalg.norm(direction))
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= float(np.linalg.norm(x))
    return matrix_to_quaternion(np.column_stack([x, np.cross(z, x), z]))


def read_obj(path: Path) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Vertices (n, 3) and triangles (m, 3) of a Wavefront OBJ triangle mesh, or AssetError."""
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise AssetError(f"mesh file {path} does not exist: {_REGENERATE}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise AssetError(f"mesh file {path} cannot be read as text ({exc})") from None
    vertices: list[list[float]] = []
    faces: list[list[int]] = []
    for number, line in enumerate(text.splitlines(), start=1):
        fields = line.split()
        if not fields or fields[0].startswith("#"):
            continue
        try:
            if fields[0] == "v" and len(fields) == 4:
                vertices.append([float(x) for x in fields[1:]])
                continue
            if fields[0] == "f" and len(fields) == 4:
                faces.append([int(x.split("/")[0]) - 1 for x in fields[1:]])
                continue
        except ValueError:
            pass
        raise AssetError(
            f"mesh file {path}, line {number}: {line[:60]!r} is not a vertex 'v x y z' or a "
            f"triangle 'f i j k': expected a triangle mesh in OBJ format ({_REGENERATE})"
        )
    v = np.asarray(vertices, dtype=float).reshape(-1, 3)
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    if len(v) < 4 or len(f) < 4:
        raise AssetError(
            f"mesh file {path} has {len(v)} vertices and {len(f)} triangles: expected a closed "
            f"triangle mesh (at least 4 of each; {_REGENERATE})"
        )
    if not np.all(np.isfinite(v)) or f.min() < 0 or f.max() >= len(v):
        raise AssetError(
            f"mesh file {path} has non-finite vertices or face indices outside 1..{len(v)}: "
            f"expected a valid triangle mesh ({_REGENERATE})"
        )
    return v, f


def load_manifest(assets_dir: Path) -> dict[str, Any]:
    path = assets_dir / MANIFEST
    try:
        manifest = json.loads(path.read_text())
    except FileNotFoundError:
        raise AssetError(f"asset manifest {path} does not exist: {_REGENERATE}") from None
    except json.JSONDecodeError as exc:
        raise AssetError(
            f"asset manifest {path} is not valid JSON ({exc}): {_REGENERATE}"
        ) from None
    missing = [n for n in OBJECT_NAMES if n not in manifest.get("objects", {})]
    if missing or "hand" not in manifest:
        raise AssetError(
            f"asset manifest {path} lacks {', '.join(missing) or 'the hand'}: {_REGENERATE}"
        )
    return manifest


@dataclass(frozen=True)
class ObjectModel:
    name: str
    body: int
    vertices: NDArray[np.float64]
    rho_m: float
    normals: SmoothNormals | None  # None: an exact primitive, whose normals are exact
    box: tuple[NDArray[np.float64], NDArray[np.float64]]  # vertices' bounds, (lo, hi)
    # The mesh's convex hull as a second body at the same place: one closest point per query
    # (GJK) instead of one per nearby triangle. Its distance equals the mesh's when the mesh
    # is convex and bounds it from below when not. None for an exact primitive. (Hulls of
    # horizontal slabs of a concave mesh bound it more tightly, but measured slower: more
    # queries than the mesh queries they save.)
    hull_body: int | None = None
    convex: bool = True
    # A dense mesh's hull has thousands of vertices and one GJK query on it costs ~0.2 ms: a
    # polytope of KDOP_DIRECTIONS faces round it (distances within ~1 mm of the hull's, never
    # above) then stands in as the cheap lower bound. None for the built-in objects.
    bound_body: int | None = None
    # How a mesh query chooses its radius (probes.py). A fine mesh answers a query with every
    # triangle within its radius: one query at 16 mm costs ~1000 points on a 20 000-triangle
    # ring, so there the probes look 4 mm at most (beyond, that lower bound is the safe step),
    # grow the radius by half, and start as close as 0.25 mm to the distance guessed.
    radii: closure.QueryRadii = closure.DEFAULT_RADII
    # What the dynamic closing needs to make the object a free body (graspbo_worker.dynamics):
    # its triangles (mass, inertia, convex parts), the hash its parts are kept by, and the
    # radius of an exact sphere.
    faces: NDArray[np.int64] | None = None
    sha256: str = ""
    sphere_radius_m: float | None = None

    @property
    def obstacle(self) -> int:
        """The body whose closest points are exact: a convex mesh's hull, else the mesh."""
        return self.hull_body if self.convex and self.hull_body is not None else self.body

    @property
    def bound(self) -> int | None:
        """A cheaper body whose distance bounds the obstacle's from below, or None."""
        if self.bound_body is not None:
            return self.bound_body
        return None if self.convex else self.hull_body


@dataclass(frozen=True)
class HandBody:
    """A hand loaded into the world."""

    body: int
    link_index: dict[str, int]  # link name -> PyBullet link index (palm = -1)
    joint_index: dict[str, int]  # joint name -> PyBullet joint index


# The built-in objects' hulls have at most 224 vertices (the wine glass) and keep their
# exact hull as the bound; a denser user mesh gets a bounding polytope.
MAX_HULL_VERTICES = 256
# The sphere that asks for the surface point nearest a point (nearest_surface_point).
POINT_PROBE_RADIUS_M = 1e-4
KDOP_DIRECTIONS = 128
# The built-in meshes have at most 1856 triangles (the wine glass).
FINE_MESH_FACES = 8000
FINE_RADII = closure.QueryRadii(max_m=0.004, min_m=0.00025, growth=1.5)


def _bounding_polytope(hull_points: NDArray[np.float64]) -> NDArray[np.float64]:
    """The vertices of the polytope of ``KDOP_DIRECTIONS`` half-spaces (directions spread
    evenly over the sphere) that touch the hull: it holds the mesh, so its distance to any
    point is at most the mesh's."""
    from scipy.spatial import ConvexHull, HalfspaceIntersection

    i = np.arange(KDOP_DIRECTIONS) + 0.5
    polar = np.arccos(1 - 2 * i / KDOP_DIRECTIONS)
    turn = math.pi * (1 + math.sqrt(5)) * i  # the golden angle: a Fibonacci sphere
    directions = np.column_stack(
        [np.cos(turn) * np.sin(polar), np.sin(turn) * np.sin(polar), np.cos(polar)]
    )
    support = (hull_points @ directions.T).max(axis=0)
    halfspaces = np.column_stack([directions, -support])  # n . x - h <= 0
    corners = HalfspaceIntersection(halfspaces, hull_points.mean(axis=0)).intersections
    return np.asarray(corners[ConvexHull(corners).vertices], dtype=float)


def _box(vertices: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    return vertices.min(axis=0), vertices.max(axis=0)


def _is_convex(vertices: NDArray[np.float64], faces: NDArray[np.int64], hull_volume: float) -> bool:
    """A closed mesh is convex when it fills its convex hull (volumes within 1e-6)."""
    tri = vertices[faces]
    volume = abs(float(np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum())) / 6
    return abs(hull_volume - volume) <= 1e-6 * hull_volume


class World:
    """One PyBullet DIRECT client with the hands and objects created on demand."""

    def __init__(self, assets_dir: Path) -> None:
        pb = load_pybullet()

        self.assets_dir = assets_dir
        self.manifest = load_manifest(assets_dir)
        self.client = pb.connect(pb.DIRECT)
        self._hands: dict[str, HandBody] = {}
        self._objects: dict[str, ObjectModel] = {}
        self._probes: dict[tuple[float, float], int] = {}  # surface probes by size

    def hand(self, name: str = DEFAULT_HAND) -> HandBody:
        """The hand's body, loaded from its URDF on first use (UnknownHandError for a bad
        name, AssetError for a missing or wrong URDF)."""
        cached = self._hands.get(name)
        if cached is not None:
            return cached
        import pybullet as pb

        model = hand_model(name)
        urdf = self.hand_urdf(name)
        try:
            body = pb.loadURDF(str(urdf), useFixedBase=True, physicsClientId=self.client)
        except pb.error as exc:
            raise AssetError(f"hand URDF {urdf} cannot be loaded ({exc}): {_REGENERATE}") from None
        joints: dict[str, int] = {}
        links: dict[str, int] = {"palm": -1}
        for j in range(pb.getNumJoints(body, physicsClientId=self.client)):
            info = pb.getJointInfo(body, j, physicsClientId=self.client)
            joints[info[1].decode()] = j
            links[info[12].decode()] = j
        expected = set(model.links)
        if not expected <= set(links):
            pb.removeBody(body, physicsClientId=self.client)
            raise AssetError(
                f"hand URDF {urdf} lacks links {', '.join(sorted(expected - set(links)))}: "
                f"{_REGENERATE}"
            )
        hand = HandBody(body, links, joints)
        self._hands[name] = hand
        return hand

    def hand_urdf(self, name: str) -> Path:
        """The hand's URDF file, as the manifest names it (AssetError when it is not there)."""
        relative = self.manifest.get("hands", {}).get(name)
        if relative is None and name == DEFAULT_HAND:
            relative = self.manifest["hand"]  # a manifest from before the hands map
        if relative is None:
            raise AssetError(
                f"asset manifest {self.assets_dir / MANIFEST} lists no URDF for the {name} "
                f"hand: {_REGENERATE}"
            )
        urdf = self.assets_dir / relative
        if not urdf.is_file():
            raise AssetError(f"hand URDF {urdf} does not exist: {_REGENERATE}")
        return urdf

    def object(self, obj: str | MeshObject) -> ObjectModel:
        """The object's body, created on first use: a catalogue name (UnknownObjectError for a
        bad one) or a user's mesh (cached by its hash)."""
        key = obj if isinstance(obj, str) else f"mesh:{obj.sha256}"
        cached = self._objects.get(key)
        if cached is not None:
            return cached
        model = self._catalogue_object(obj) if isinstance(obj, str) else self._mesh_object(obj)
        self._objects[key] = model
        return model

    def _catalogue_object(self, name: str) -> ObjectModel:
        import pybullet as pb

        spec = get_object(name)
        entry = self.manifest["objects"][name]
        path = self.assets_dir / entry["mesh"]
        vertices, faces = read_obj(path)
        digest = hashlib.sha256(path.read_bytes()).hexdigest()
        if digest != entry.get("sha256"):
            raise AssetError(
                f"mesh file {path} does not match the manifest's checksum: expected the mesh "
                f"that `graspbo assets` writes (regenerate, or update {MANIFEST})"
            )
        if not isinstance(spec, Sphere):
            shape = pb.createCollisionShape(
                pb.GEOM_MESH,
                fileName=str(path),
                flags=pb.GEOM_FORCE_CONCAVE_TRIMESH,
                physicsClientId=self.client,
            )
            return self._mesh_model(name, shape, vertices, faces, str(path), digest)
        # The exact primitive: one closest point per query and true normals.
        shape = pb.createCollisionShape(
            pb.GEOM_SPHERE, radius=spec.radius_m, physicsClientId=self.client
        )
        body = self._static_body(shape, str(path))
        rho = float(np.linalg.norm(vertices, axis=1).max())
        return ObjectModel(
            name, body, vertices, rho, None, _box(vertices),
            faces=faces, sha256=digest, sphere_radius_m=spec.radius_m,
        )  # fmt: skip

    def _mesh_object(self, mesh: MeshObject) -> ObjectModel:
        import pybullet as pb

        shape = pb.createCollisionShape(
            pb.GEOM_MESH,
            vertices=mesh.vertices.tolist(),
            indices=mesh.faces.reshape(-1).tolist(),
            flags=pb.GEOM_FORCE_CONCAVE_TRIMESH,
            physicsClientId=self.client,
        )
        model = self._mesh_model(
            mesh.name, shape, mesh.vertices, mesh.faces, f"mesh {mesh.name}", mesh.sha256
        )
        # A mesh made from vertices gets Bullet's default margin (1 mm), one read from a file
        # none: the reported contact points must lie on the surface, as the built-in objects'.
        pb.changeDynamics(model.body, -1, collisionMargin=0.0, physicsClientId=self.client)
        return model

    def _mesh_model(
        self,
        name: str,
        shape: int,
        vertices: NDArray[np.float64],
        faces: NDArray[np.int64],
        source: str,
        sha256: str,
    ) -> ObjectModel:
        from scipy.spatial import ConvexHull

        body = self._static_body(shape, source)
        hull = ConvexHull(vertices)
        dense = len(hull.vertices) > MAX_HULL_VERTICES
        fine = len(faces) > FINE_MESH_FACES
        return ObjectModel(
            name,
            body,
            vertices,
            float(np.linalg.norm(vertices, axis=1).max()),
            SmoothNormals.from_mesh(vertices, faces),
            _box(vertices),
            hull_body=self._hull_body(vertices),
            convex=_is_convex(vertices, faces, float(hull.volume)),
            bound_body=self._hull_body(_bounding_polytope(vertices[hull.vertices]))
            if dense
            else None,
            radii=FINE_RADII if fine else closure.DEFAULT_RADII,
            faces=faces,
            sha256=sha256,
        )

    def _static_body(self, shape: int, source: str) -> int:
        import pybullet as pb

        if shape < 0:
            raise AssetError(f"PyBullet cannot make a collision shape from {source}")
        return int(
            pb.createMultiBody(
                baseMass=0.0, baseCollisionShapeIndex=shape, physicsClientId=self.client
            )
        )

    def _hull_body(self, vertices: NDArray[np.float64]) -> int:
        import pybullet as pb

        shape = pb.createCollisionShape(
            pb.GEOM_MESH, vertices=vertices.tolist(), physicsClientId=self.client
        )
        body = pb.createMultiBody(
            baseMass=0.0, baseCollisionShapeIndex=shape, physicsClientId=self.client
        )
        # Bullet pads a convex hull by a collision margin (1 mm here); the distances must be
        # the mesh's own.
        pb.changeDynamics(body, -1, collisionMargin=0.0, physicsClientId=self.client)
        return body

    def surface_points(
        self, hand: int, link: int, samples: SurfaceSamples, obstacle: int, within_m: float
    ) -> list[tuple[NDArray[np.float64], NDArray[np.float64], float]]:
        """``(point on the obstacle, normal from it towards the hand, distance)`` of every
        object point within ``within_m`` of a hand link's surface samples, as the engine
        answers them: a capsule of the samples' radius along each segment (link frame), a
        sphere for a segment of length 0."""
        import pybullet as pb

        c = self.client
        if link == -1:
            position, orientation = pb.getBasePositionAndOrientation(hand, physicsClientId=c)
        else:
            state = pb.getLinkState(hand, link, computeForwardKinematics=True, physicsClientId=c)
            position, orientation = state[LINK_FRAME_POSITION], state[LINK_FRAME_ORIENTATION]
        rotation = np.array(pb.getMatrixFromQuaternion(orientation)).reshape(3, 3)
        origin = np.asarray(position, dtype=float)
        out = []
        for a, b in samples.segments:
            start, end = origin + rotation @ np.asarray(a), origin + rotation @ np.asarray(b)
            length = float(np.linalg.norm(end - start))
            probe = self._probe(length, samples.radius_m)
            turn = _z_along(end - start) if length > 0 else (0.0, 0.0, 0.0, 1.0)
            pb.resetBasePositionAndOrientation(
                probe, ((start + end) / 2).tolist(), turn, physicsClientId=c
            )
            for p in pb.getClosestPoints(probe, obstacle, within_m, physicsClientId=c):
                out.append(
                    (
                        np.asarray(p[POSITION_ON_B], dtype=float),
                        np.asarray(p[NORMAL_ON_B], dtype=float),
                        float(p[DISTANCE]),
                    )
                )
        return out

    def nearest_surface_point(
        self, point: NDArray[np.float64], obstacle: int, within_m: float
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], float] | None:
        """``(point on the obstacle, normal from it towards the point, distance)`` of the
        obstacle's surface point nearest ``point`` (negative: ``point`` is inside), if it is
        within ``within_m``; else None. Asked of a small sphere at ``point``."""
        import pybullet as pb

        c = self.client
        probe = self._probe(0.0, POINT_PROBE_RADIUS_M)
        pb.resetBasePositionAndOrientation(probe, point.tolist(), (0, 0, 0, 1), physicsClientId=c)
        found = pb.getClosestPoints(
            probe, obstacle, within_m + POINT_PROBE_RADIUS_M, physicsClientId=c
        )
        if not found:
            return None
        p = min(found, key=lambda q: q[DISTANCE])
        return (
            np.asarray(p[POSITION_ON_B], dtype=float),
            np.asarray(p[NORMAL_ON_B], dtype=float),
            float(p[DISTANCE]) + POINT_PROBE_RADIUS_M,
        )

    def _probe(self, length_m: float, radius_m: float) -> int:
        """A collision-only capsule body (``length_m`` between its cap centres; a sphere for
        0), cached by its size."""
        import pybullet as pb

        key = (round(length_m, 7), round(radius_m, 7))
        body = self._probes.get(key)
        if body is None:
            if key[0] > 0:
                shape = pb.createCollisionShape(
                    pb.GEOM_CAPSULE, radius=key[1], height=key[0], physicsClientId=self.client
                )
            else:
                shape = pb.createCollisionShape(
                    pb.GEOM_SPHERE, radius=key[1], physicsClientId=self.client
                )
            body = pb.createMultiBody(
                baseMass=0.0, baseCollisionShapeIndex=shape, physicsClientId=self.client
            )
            self._probes[key] = body
        return body

    def is_connected(self) -> bool:
        import pybullet as pb

        return bool(pb.isConnected(self.client))

    def close(self) -> None:
        import pybullet as pb

        if pb.isConnected(self.client):
            pb.disconnect(self.client)
