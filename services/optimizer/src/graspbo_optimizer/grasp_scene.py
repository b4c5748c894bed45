"""What the recording draws of a grasp, as pure functions on arrays (no I/O, no Rerun).

Everything is in the object frame (metres; quaternions ``(x, y, z, w)``), as the worker
reports it in :class:`~graspbo_common.protocol.GraspData`.

Notation (shapes)::

    p: (3,) position     q: (4,) unit quaternion xyzw     R(q): (3, 3) rotation
    k contacts: points (k, 3), inward unit normals n (k, 3), Coulomb coefficient mu
    m cone edges per contact (8, as the worker's quality uses)

The hand is drawn from its URDF's ``<visual>`` primitives (box, capsule, cylinder) placed
at each link's pose after closing: a primitive with origin ``(o, R_o)`` in a link at
``(p, R)`` sits at ``p + R o`` with rotation ``R R_o``. The optimiser never imports the
worker, so it reads the same URDF the worker loads into PyBullet.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np
from graspbo_common.friction_cone import DEFAULT_CONE_EDGES, friction_cone_edges
from numpy.typing import NDArray

__all__ = [
    "CONE_EDGES",
    "HandPrimitive",
    "PlacedPrimitives",
    "friction_cone_edges",
    "hand_primitives",
    "parse_obj",
    "place_primitives",
    "pose_axes",
    "quaternion_multiply",
    "quaternion_to_matrix",
    "rpy_to_quaternion",
    "vertex_normals",
]

Array = NDArray[np.float64]
CONE_EDGES = DEFAULT_CONE_EDGES


@dataclass(frozen=True)
class HandPrimitive:
    """One ``<visual>`` of a URDF link: shape, size, origin in the link frame, colour.

    ``size_m`` is (x, y, z) for a box, (radius, length, 0) for a capsule (length between the
    cap centres, as URDF and PyBullet count it) or a cylinder.
    """

    link: str
    shape: str  # "box" | "capsule" | "cylinder"
    size_m: tuple[float, float, float]
    origin_m: tuple[float, float, float]
    origin_quaternion: tuple[float, float, float, float]
    rgba: tuple[float, float, float, float]


@dataclass(frozen=True)
class PlacedPrimitives:
    """One shape's primitives in the object frame, batched for drawing.

    ``centres`` are the shapes' centres; for capsules ``starts`` is the first cap's centre
    (Rerun draws a capsule from its start along local +z).
    """

    links: list[str]
    centres: Array  # (j, 3)
    starts: Array  # (j, 3)
    quaternions: Array  # (j, 4) xyzw
    sizes: Array  # (j, 3)
    colors: NDArray[np.uint8]  # (j, 4)


def _floats(text: str | None, n: int, default: float = 0.0) -> tuple[float, ...]:
    if not text:
        return (default,) * n
    values = tuple(float(v) for v in text.split())
    if len(values) != n:
        raise ValueError(f"expected {n} numbers, got {text!r}")
    return values


def rpy_to_quaternion(roll: float, pitch: float, yaw: float) -> tuple[float, float, float, float]:
    """URDF's fixed-axis roll-pitch-yaw, R = Rz(yaw) Ry(pitch) Rx(roll), as xyzw."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
        cr * cp * cy + sr * sp * sy,
    )


def hand_primitives(urdf_text: str) -> list[HandPrimitive]:
    """Every box, capsule and cylinder ``<visual>`` of a URDF, in document order."""
    root = ET.fromstring(urdf_text)
    materials = {
        m.get("name"): _floats(c.get("rgba"), 4, 1.0)
        for m in root.iter("material")
        if (c := m.find("color")) is not None
    }
    out: list[HandPrimitive] = []
    for link in root.iter("link"):
        for visual in link.findall("visual"):
            geometry = visual.find("geometry")
            if geometry is None or len(geometry) == 0:
                continue
            shape = geometry[0]
            if shape.tag == "box":
                size = _floats(shape.get("size"), 3)
            elif shape.tag in ("capsule", "cylinder"):
                size = (float(shape.get("radius", 0)), float(shape.get("length", 0)), 0.0)
            else:
                continue  # meshes: this hand has none
            origin = visual.find("origin")
            xyz = _floats(origin.get("xyz") if origin is not None else None, 3)
            rpy = _floats(origin.get("rpy") if origin is not None else None, 3)
            material = visual.find("material")
            rgba: tuple[float, ...] = (0.6, 0.6, 0.65, 1.0)
            if material is not None:
                colour = material.find("color")
                if colour is not None:
                    rgba = _floats(colour.get("rgba"), 4, 1.0)
                else:
                    rgba = materials.get(material.get("name"), rgba)
            out.append(
                HandPrimitive(
                    link=str(link.get("name")),
                    shape=shape.tag,
                    size_m=(size[0], size[1], size[2]),
                    origin_m=(xyz[0], xyz[1], xyz[2]),
                    origin_quaternion=rpy_to_quaternion(*rpy),
                    rgba=(rgba[0], rgba[1], rgba[2], rgba[3]),
                )
            )
    return out


def quaternion_to_matrix(q: Array) -> Array:
    """(..., 4) unit quaternions xyzw -> (..., 3, 3) rotation matrices."""
    q = np.asarray(q, dtype=float)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )


def quaternion_multiply(a: Array, b: Array) -> Array:
    """Hamilton product a b of (..., 4) xyzw quaternions: rotate by b, then by a."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    ax, ay, az, aw = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    bx, by, bz, bw = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    return np.stack(
        [
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ],
        -1,
    )


def place_primitives(
    primitives: list[HandPrimitive], link_poses: dict[str, list[float]], shape: str
) -> PlacedPrimitives:
    """The ``shape`` primitives of the links in ``link_poses`` ([x, y, z, qx, qy, qz, qw])."""
    chosen = [p for p in primitives if p.shape == shape and p.link in link_poses]
    if not chosen:
        empty = np.zeros((0, 3))
        return PlacedPrimitives([], empty, empty, np.zeros((0, 4)), empty, np.zeros((0, 4), "u1"))
    poses = np.array([link_poses[p.link] for p in chosen], dtype=float)
    R = quaternion_to_matrix(poses[:, 3:])
    offset = np.array([p.origin_m for p in chosen])
    centres = poses[:, :3] + np.einsum("kij,kj->ki", R, offset)
    quaternions = quaternion_multiply(poses[:, 3:], np.array([p.origin_quaternion for p in chosen]))
    sizes = np.array([p.size_m for p in chosen])
    half = np.zeros_like(centres)
    if shape == "capsule":
        half[:, 2] = sizes[:, 1] / 2
    starts = centres - np.einsum("kij,kj->ki", quaternion_to_matrix(quaternions), half)
    colors = np.clip(np.round(np.array([p.rgba for p in chosen]) * 255), 0, 255).astype(np.uint8)
    return PlacedPrimitives([p.link for p in chosen], centres, starts, quaternions, sizes, colors)


def pose_axes(pose: list[float], length_m: float) -> tuple[Array, Array]:
    """Origins (3, 3) and vectors (3, 3) of a pose's x, y, z axes, ``length_m`` long."""
    p = np.asarray(pose, dtype=float)
    R = quaternion_to_matrix(p[3:7])
    return np.repeat(p[None, :3], 3, axis=0), R.T * length_m


def parse_obj(text: str) -> tuple[Array, NDArray[np.int64]]:
    """Vertices (n, 3) and triangles (m, 3) of a Wavefront OBJ triangle mesh (``v``, ``f``)."""
    vertices: list[list[float]] = []
    faces: list[list[int]] = []
    for line in text.splitlines():
        fields = line.split()
        if not fields:
            continue
        if fields[0] == "v":
            vertices.append([float(v) for v in fields[1:4]])
        elif fields[0] == "f":
            corners = [int(v.split("/")[0]) - 1 for v in fields[1:]]
            # Fan-triangulate polygons; graspbo's meshes are triangles already.
            faces.extend(
                [corners[0], corners[i], corners[i + 1]] for i in range(1, len(corners) - 1)
            )
    return np.asarray(vertices, dtype=float).reshape(-1, 3), np.asarray(faces, np.int64).reshape(
        -1, 3
    )


def vertex_normals(vertices: Array, faces: NDArray[np.int64]) -> Array:
    """Area-weighted unit vertex normals (sum of the adjacent faces' cross products)."""
    a, b, c = vertices[faces[:, 0]], vertices[faces[:, 1]], vertices[faces[:, 2]]
    face = np.cross(b - a, c - a)
    normals = np.zeros_like(vertices)
    for k in range(3):
        np.add.at(normals, faces[:, k], face)
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    return normals / np.where(length > 0, length, 1.0)
