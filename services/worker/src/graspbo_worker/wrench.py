"""Primitive contact wrenches: cone edges and the torques they exert about the centre of mass.

Notation (k contacts, m cone edges, N = k m primitive wrenches; object frame, origin at the
object's centre of mass):

    points   : (k, 3)     contact points p_i
    edges    : (k, m, 3)  friction cone edges f_ij (`friction_cone.friction_cone_edges`)
    rho      : float      torque scale: the object's largest distance from its centre of mass
                          to a mesh vertex (GraspIt!'s "maxRadius"), metres
    wrenches : (N, 6)     primitive wrenches w_ij, row i m + j

    w_ij = [ f_ij ; (p_i x f_ij) / rho ].

Dividing the torque by rho makes it dimensionless like the force and bounded by it
(|p_i x f_ij| / rho <= |f_ij| while |p_i| <= rho), so the 6-D distances computed from these
wrenches do not depend on the object's size or on the unit of length.
"""

from __future__ import annotations

import numpy as np
from graspbo_common.friction_cone import cross
from numpy.typing import NDArray

__all__ = ["primitive_wrenches"]


def primitive_wrenches(
    points: NDArray[np.float64], edges: NDArray[np.float64], rho: float
) -> NDArray[np.float64]:
    """Return the (k m, 6) primitive wrenches w_ij = [f_ij ; (p_i x f_ij) / rho].

    Preconditions: `points` (k, 3), `edges` (k, m, 3), rho > 0 (`quality.grasp_quality`
    checks them for user input).
    """
    p = np.asarray(points, dtype=np.float64)
    f = np.asarray(edges, dtype=np.float64)
    torque = cross(p[:, None, :], f) / rho
    return np.concatenate([f, torque], axis=2).reshape(-1, 6)
