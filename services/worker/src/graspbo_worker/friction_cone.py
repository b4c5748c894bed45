"""Linearised Coulomb friction cones at point contacts.

Notation (k contacts, m cone edges; object frame):

    normals : (k, 3)     inward unit contact normals n_i (pointing into the object)
    t1, t2  : (k, 3)     tangent basis, (t1_i, t2_i, n_i) orthonormal and right-handed
    mu      : float      Coulomb friction coefficient, >= 0
    edges   : (k, m, 3)  cone edges f_ij

The friction cone {f : |f_t| <= mu f_n} of contact i is replaced by the pyramid spanned by m
edges of unit normal component (GraspIt!, Dex-Net and Simox all use m = 8):

    f_ij = n_i + mu (t1_i cos(2 pi j / m) + t2_i sin(2 pi j / m)),    j = 0 .. m-1.

The edges' centroid is exactly n_i, since the cosines and sines of a full turn sum to zero;
`graspbo_worker.quality` relies on this for its lower bound on touching grasps.

Tangent basis: the minimal rotation carrying -z onto n_i, applied to (x, y) (Frisvad's basis,
mirrored). No basis chosen from n alone can be continuous on the whole sphere (hairy-ball
theorem); this one is smooth everywhere except at n = +z, an inward normal pointing straight
up, i.e. a contact on the underside of an upright object, which a hand grasping from above or
from the side seldom makes. Axis-picking bases ("cross with the least aligned axis") jump on
several great circles instead, and every jump rotates the 8-edge pyramid, which shows up as a
step in the grasp quality the GP has to model.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["DEFAULT_CONE_EDGES", "cross", "friction_cone_edges", "tangent_basis"]

DEFAULT_CONE_EDGES = 8


def tangent_basis(normals: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Return a deterministic orthonormal tangent basis (t1, t2), each (k, 3), for unit normals.

    With c = 1 / (1 - n_z):

        t1 = (1 - c n_x^2,  -c n_x n_y,  n_x),    t2 = n x t1.

    For n_z > 0 the factor is evaluated as c = (1 + n_z) / (n_x^2 + n_y^2), the same number
    without the cancellation in 1 - n_z near the pole; c n_x^2 and c n_x n_y stay below 2, and
    at the pole itself (n_x = n_y = 0) t1 = x.
    Precondition: `normals` is (k, 3) with unit rows (`quality.grasp_quality` checks this).
    """
    n = np.asarray(normals, dtype=np.float64)
    nx, ny, nz = n[:, 0], n[:, 1], n[:, 2]
    xy2 = nx * nx + ny * ny
    # The clamps only keep the branch np.where discards finite.
    c = np.where(nz > 0.0, (1.0 + nz) / np.maximum(xy2, 1e-300), 1.0 / np.maximum(1.0 - nz, 1.0))
    t1 = np.stack([1.0 - c * nx * nx, -c * nx * ny, nx], axis=1)
    # Re-orthonormalise against n so rounding in c never tilts the cone.
    t1 -= np.einsum("ij,ij->i", t1, n)[:, None] * n
    t1 /= np.sqrt(np.einsum("ij,ij->i", t1, t1))[:, None]
    return t1, cross(n, t1)


def cross(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """Return a x b over the last axis, broadcasting; several times faster than np.cross here."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def friction_cone_edges(
    normals: NDArray[np.float64], mu: float, cone_edges: int = DEFAULT_CONE_EDGES
) -> NDArray[np.float64]:
    """Return the (k, m, 3) edges f_ij = n_i + mu (t1_i cos(2 pi j/m) + t2_i sin(2 pi j/m)).

    Edge j = 0 points along n_i + mu t1_i. With mu = 0 all m edges equal n_i (a hard contact).
    Preconditions: unit normals, mu >= 0, cone_edges >= 3 (`quality.grasp_quality` checks).
    """
    n = np.asarray(normals, dtype=np.float64)
    t1, t2 = tangent_basis(n)
    angle_rad = 2.0 * np.pi * np.arange(cone_edges) / cone_edges
    cos_a = np.cos(angle_rad)[None, :, None]
    sin_a = np.sin(angle_rad)[None, :, None]
    return n[:, None, :] + mu * (t1[:, None, :] * cos_a + t2[:, None, :] * sin_a)
