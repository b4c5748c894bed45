"""Linearised Coulomb friction cones at point contacts.

Shared by the worker (the wrench-space quality is built on these edges) and the optimiser's
recording (which draws them), so that what the viewer shows is exactly what was scored.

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

Tangent basis: the first tangent is horizontal, t1 = (z x n) / |z x n|, t2 = n x t1 (for
n = +-z, where z x n vanishes, t1 = x). It turns with the contact, which is what makes the
quality respect the symmetries of the scene (z up; wrenches transform orthogonally, so Q is
unchanged whenever the edge set maps onto the mirrored or rotated contact's edge set):

- a rotation R about z maps (t1, t2) to (R t1, R t2): Q is invariant for every angle;
- a mirror in a horizontal plane (z -> -z, as +-offset_m of a grasp) maps t1 to M t1 and
  t2 to -M t2, so edge angles go to -angle: the same edges for every m;
- a mirror in a vertical plane (y -> -y) maps t1 to -M t1 and t2 to M t2, angles go to
  pi - angle: the same edges for even m (m = 8 here).

Except at n = +-z exactly, where t1 = x stays put: there a rotation about z keeps the edges
only through multiples of 2 pi / m, a vertical mirror only in planes at multiples of pi / m
from the x-z plane (the horizontal mirror still for every m).

A basis chosen by a rule on n alone that ignores the vertical (Frisvad's, used before, or
"cross with the least aligned axis") lacks this: with Frisvad's, the mirror images +-offset_m
of a grasp got differently turned 8-edge pyramids, and epsilon differed by 9 % (sphere,
distance 5 mm, offset +-10 mm: 0.0700 and 0.0643).

The price is at the two poles: no tangent field is continuous on the whole sphere (hairy-ball
theorem), and one that turns with rotations about z must wind around both n = +z and n = -z.
Near a pole the pyramid turns about n with the normal's azimuth. A turned edge stays on the
cone's circle, within mu (1 - cos(pi / m)) of the other pyramid, so (with |p| <= rho) each
wrench moves at most sqrt(2) mu (1 - cos(pi / m)) from the other hull (0.054 for mu = 0.5,
m = 8), and Q = min over unit u of the hull's support function moves no more than that.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["DEFAULT_CONE_EDGES", "cross", "friction_cone_edges", "tangent_basis"]

DEFAULT_CONE_EDGES = 8


def tangent_basis(normals: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Return the orthonormal tangent basis (t1, t2), each (k, 3), of unit normals n.

    With h = hypot(n_x, n_y) = |z x n|:

        t1 = (-n_y, n_x, 0) / h,    t2 = n x t1 = (-n_x n_z, -n_y n_z, h^2) / h,

    and t1 = x, t2 = n x x for h = 0 (n = +-z). t1 . n = (-n_y n_x + n_x n_y) / h is 0 in
    floating point too, and hypot does not underflow, so no re-orthonormalisation is needed.
    Precondition: `normals` is (k, 3) with unit rows (`quality.grasp_quality` checks this).
    """
    n = np.asarray(normals, dtype=np.float64)
    nx, ny = n[:, 0], n[:, 1]
    h = np.hypot(nx, ny)
    pole = h == 0.0
    safe_h = np.where(pole, 1.0, h)
    t1 = np.stack([np.where(pole, 1.0, -ny / safe_h), nx / safe_h, np.zeros_like(h)], axis=1)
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
