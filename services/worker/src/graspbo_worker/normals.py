"""Contact normals of a tessellated surface: smooth where the surface is, sharp at creases.

A triangle mesh of a curved object has piecewise constant face normals, so a finger sliding
over it would see its contact normal jump by the facet angle at every edge and the grasp
quality would show the tessellation as noise. The smooth surface the mesh stands for has
the interpolated (Phong) normal

    n(p) = normalise(b0 N0 + b1 N1 + b2 N2),    p = b0 v0 + b1 v1 + b2 v2 (barycentric),

where N_k is the corner normal: the area-weighted mean of the normals of the faces around
the vertex that lie within ``crease_rad`` of this face's normal (so a cube's corner keeps
three different normals). On a crease itself (a point on an edge whose faces differ by more
than ``crease_rad``, or on a vertex of one) the true normal is not defined by the surface but
by the contact: the direction between the closest points, which is what the physics engine
reports, so :meth:`SmoothNormals.normal_at` returns the caller's fallback there.

Notation: ``V`` (n, 3) vertices, ``F`` (m, 3) triangles, ``N`` (m, 3, 3) corner normals.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = ["DEFAULT_CREASE_RAD", "SmoothNormals"]

DEFAULT_CREASE_RAD = math.radians(40.0)
_ON_EDGE_M = 2e-6  # a contact this close to a crease edge is on it
_ON_SURFACE_M = 1e-6  # a contact point is on the face it is this close to


_CELL_M = 0.004  # grid cell of the face lookup
_NO_FACES = np.zeros(0, dtype=np.int64)


def _grid(tri: NDArray[np.float64]) -> dict[tuple[int, int, int], NDArray[np.int64]]:
    """Each face registered in every grid cell its (slightly grown) bounding box meets."""
    lo = np.floor((tri.min(axis=1) - _ON_SURFACE_M) / _CELL_M).astype(int)
    hi = np.floor((tri.max(axis=1) + _ON_SURFACE_M) / _CELL_M).astype(int)
    cells: dict[tuple[int, int, int], list[int]] = {}
    for face, (a, b) in enumerate(zip(lo.tolist(), hi.tolist(), strict=True)):
        for i in range(a[0], b[0] + 1):
            for j in range(a[1], b[1] + 1):
                for k in range(a[2], b[2] + 1):
                    cells.setdefault((i, j, k), []).append(face)
    return {key: np.array(faces, dtype=np.int64) for key, faces in cells.items()}


def _unit(x: NDArray[np.float64]) -> NDArray[np.float64]:
    return x / np.linalg.norm(x, axis=-1, keepdims=True)


@dataclass(frozen=True)
class SmoothNormals:
    vertices: NDArray[np.float64]
    faces: NDArray[np.int64]
    corner_normals: NDArray[np.float64]  # (m, 3, 3)
    crease_edge: NDArray[np.bool_]  # (m, 3): edge opposite corner k is a crease
    crease_vertex: NDArray[np.bool_]  # (n,): vertex on a crease edge
    face_normals: NDArray[np.float64]  # (m, 3) unit
    origins: NDArray[np.float64]  # (m, 3) first corner of each face
    cells: dict[tuple[int, int, int], NDArray[np.int64]]  # grid cell -> faces whose box meets it
    triangles: list[tuple[tuple[float, float, float], ...]]  # corner coordinates, as floats
    heights: list[tuple[float, float, float]]  # distance from corner j to the opposite edge

    @classmethod
    def from_mesh(
        cls,
        vertices: NDArray[np.float64],
        faces: NDArray[np.int64],
        crease_rad: float = DEFAULT_CREASE_RAD,
    ) -> SmoothNormals:
        V = np.asarray(vertices, dtype=float)
        F = np.asarray(faces, dtype=np.int64)
        cross = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
        area2 = np.linalg.norm(cross, axis=1)
        face_normal = cross / np.maximum(area2, 1e-300)[:, None]
        cos_crease = math.cos(crease_rad)

        corner_normals = _corner_normals(V, F, face_normal, area2, cos_crease)
        crease_edge, crease_vertex = _creases(V, F, face_normal, cos_crease)
        tri = V[F]
        triangles = [tuple(tuple(c) for c in t) for t in tri.tolist()]
        opposite = np.linalg.norm(np.roll(tri, -1, axis=1) - np.roll(tri, -2, axis=1), axis=2)
        heights = [tuple(h) for h in (area2[:, None] / np.maximum(opposite, 1e-300)).tolist()]
        return cls(
            V,
            F,
            corner_normals,
            crease_edge,
            crease_vertex,
            face_normal,
            tri[:, 0].copy(),
            _grid(tri),
            triangles,
            heights,
        )

    def normal_at(
        self, point: NDArray[np.float64], fallback: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """Outward smooth normal at a surface ``point``, or ``fallback`` on a crease."""
        p = np.asarray(point, dtype=float)
        # p lies on the mesh, so its face's bounding box holds it (to rounding): the faces
        # registered in p's grid cell.
        cell = tuple(math.floor(float(x) / _CELL_M) for x in p)
        candidates = self.cells.get(cell, _NO_FACES)  # type: ignore[arg-type]
        # ... and its face's plane passes through it.
        offset = np.einsum("ij,ij->i", self.face_normals[candidates], p - self.origins[candidates])
        candidates = candidates[np.abs(offset) <= _ON_SURFACE_M]
        if len(candidates) == 0:
            candidates = np.arange(len(self.faces))
        px, py, pz = (float(x) for x in p)
        best_gap, best, b = math.inf, -1, (1.0, 0.0, 0.0)
        for face in candidates.tolist():
            gap, weights = _closest_on_triangle(px, py, pz, self.triangles[face])
            if gap < best_gap:
                best_gap, best, b = gap, face, weights
        # On a crease edge or a crease vertex the surface has no normal: use the contact's.
        # b_j h_j is the distance from the point to the edge opposite corner j.
        on_edge = [b[j] * self.heights[best][j] < _ON_EDGE_M for j in range(3)]
        crease = self.crease_edge[best]
        corners = self.faces[best]
        for j in range(3):
            if on_edge[j] and crease[j]:
                return np.asarray(fallback, dtype=float)
            at_vertex = on_edge[(j + 1) % 3] and on_edge[(j + 2) % 3]
            if at_vertex and self.crease_vertex[corners[j]]:
                return np.asarray(fallback, dtype=float)
        n = b[0] * self.corner_normals[best, 0] + b[1] * self.corner_normals[best, 1]
        n = n + b[2] * self.corner_normals[best, 2]
        return n / np.linalg.norm(n)


def _closest_on_triangle(
    px: float, py: float, pz: float, tri: tuple[tuple[float, float, float], ...]
) -> tuple[float, tuple[float, float, float]]:
    """Distance from p to a triangle and the barycentric weights of the closest point
    (Ericson, Real-Time Collision Detection, 5.1.5), in plain floats: a contact tests only
    a handful of triangles, where NumPy's per-call overhead would dominate."""
    (ax, ay, az), (bx, by, bz), (cx, cy, cz) = tri
    abx, aby, abz = bx - ax, by - ay, bz - az
    acx, acy, acz = cx - ax, cy - ay, cz - az
    apx, apy, apz = px - ax, py - ay, pz - az
    d1 = abx * apx + aby * apy + abz * apz
    d2 = acx * apx + acy * apy + acz * apz
    if d1 <= 0 and d2 <= 0:
        w = (1.0, 0.0, 0.0)
    else:
        bpx, bpy, bpz = px - bx, py - by, pz - bz
        d3 = abx * bpx + aby * bpy + abz * bpz
        d4 = acx * bpx + acy * bpy + acz * bpz
        cpx, cpy, cpz = px - cx, py - cy, pz - cz
        d5 = abx * cpx + aby * cpy + abz * cpz
        d6 = acx * cpx + acy * cpy + acz * cpz
        vc = d1 * d4 - d3 * d2
        vb = d5 * d2 - d1 * d6
        va = d3 * d6 - d5 * d4
        if d3 >= 0 and d4 <= d3:
            w = (0.0, 1.0, 0.0)
        elif vc <= 0 and d1 >= 0 and d3 <= 0:
            t = d1 / (d1 - d3)
            w = (1 - t, t, 0.0)
        elif d6 >= 0 and d5 <= d6:
            w = (0.0, 0.0, 1.0)
        elif vb <= 0 and d2 >= 0 and d6 <= 0:
            t = d2 / (d2 - d6)
            w = (1 - t, 0.0, t)
        elif va <= 0 and (d4 - d3) >= 0 and (d5 - d6) >= 0:
            t = (d4 - d3) / ((d4 - d3) + (d5 - d6))
            w = (0.0, 1 - t, t)
        else:
            denom = 1.0 / (va + vb + vc)
            v, u = vb * denom, vc * denom
            w = (1 - v - u, v, u)
    qx = w[0] * ax + w[1] * bx + w[2] * cx
    qy = w[0] * ay + w[1] * by + w[2] * cy
    qz = w[0] * az + w[1] * bz + w[2] * cz
    return math.sqrt((px - qx) ** 2 + (py - qy) ** 2 + (pz - qz) ** 2), w


def _corner_normals(
    V: NDArray[np.float64],
    F: NDArray[np.int64],
    face_normal: NDArray[np.float64],
    area2: NDArray[np.float64],
    cos_crease: float,
) -> NDArray[np.float64]:
    """Each corner's normal (m, 3, 3): the area-weighted normals of the faces round its
    vertex within the crease angle of its own face."""
    # For every (corner, face around the corner's vertex) pair, keep the faces within the
    # crease angle and sum their area-weighted normals.
    m = len(F)
    corner_vertex = F.reshape(-1)  # corner c = 3 f + k
    corner_face = np.repeat(np.arange(m), 3)
    order = np.argsort(corner_vertex, kind="stable")
    sorted_vertex = corner_vertex[order]
    starts = np.searchsorted(sorted_vertex, np.arange(len(V)))
    counts = np.bincount(corner_vertex, minlength=len(V))
    # Pairs (c, g): corner c and every face g incident to c's vertex.
    pair_corner = np.repeat(np.arange(3 * m), counts[corner_vertex])
    offsets = np.arange(len(pair_corner)) - np.repeat(
        np.cumsum(counts[corner_vertex]) - counts[corner_vertex], counts[corner_vertex]
    )
    pair_face = corner_face[order[starts[corner_vertex[pair_corner]] + offsets]]
    own = face_normal[corner_face[pair_corner]]
    other = face_normal[pair_face]
    keep = np.einsum("ij,ij->i", own, other) >= cos_crease
    summed = np.zeros((3 * m, 3))
    np.add.at(summed, pair_corner[keep], (other * area2[pair_face][:, None])[keep])
    return _unit(summed).reshape(m, 3, 3)


def _creases(
    V: NDArray[np.float64],
    F: NDArray[np.int64],
    face_normal: NDArray[np.float64],
    cos_crease: float,
) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
    """Which face edges (m, 3; edge k opposite corner k) and which vertices lie on a crease
    or an open border."""
    m = len(F)
    # A crease: the two faces sharing an edge differ by more than the crease angle.
    edges = np.stack([F[:, [1, 2]], F[:, [2, 0]], F[:, [0, 1]]], axis=1)  # opposite k
    key = np.sort(edges, axis=2).reshape(-1, 2)
    _, inverse, edge_count = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    inverse = inverse.reshape(-1)
    first = np.full(len(edge_count), -1)
    second = np.full(len(edge_count), -1)
    half_edge_face = np.repeat(np.arange(m), 3)
    for idx, e in enumerate(inverse):  # m * 3 half edges: once per object and process
        if first[e] < 0:
            first[e] = half_edge_face[idx]
        else:
            second[e] = half_edge_face[idx]
    paired = second >= 0
    dots = np.ones(len(edge_count))
    dots[paired] = np.einsum("ij,ij->i", face_normal[first[paired]], face_normal[second[paired]])
    crease = (dots < cos_crease) | ~paired  # an unpaired edge is an open border
    crease_edge = crease[inverse].reshape(m, 3)
    crease_vertex = np.zeros(len(V), dtype=bool)
    crease_vertex[edges[crease_edge].reshape(-1)] = True
    return crease_edge, crease_vertex
