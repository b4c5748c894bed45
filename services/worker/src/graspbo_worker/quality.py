"""Grasp quality in wrench space: a signed distance of the origin to the grasp wrench space.

Notation (k contacts, m cone edges, N = k m; object frame, origin at the centre of mass):

    points  : (k, 3)   contact points p_i, metres
    normals : (k, 3)   inward unit contact normals n_i
    rho     : float    the object's largest distance from its centre of mass to a mesh vertex
    W       : (N, 6)   primitive wrenches w_ij = [f_ij ; (p_i x f_ij) / rho] as rows
                       (`friction_cone`, `wrench`)
    P       :          conv{w_ij}, the L1 grasp wrench space
    lam     : (N,)     convex weights, lam >= 0, sum(lam) = 1; a point of P is W^T lam

Quality (the value the optimiser maximises):

    Q = +epsilon    if the origin is strictly inside P (force closure), where
                    epsilon = max{r : ball(0, r) in P} = min over facets (u, b) of P of -b,
                    facets written u . x + b <= 0 with |u| = 1 (Ferrari and Canny 1992);
    Q = -distance   otherwise, distance = min ||W^T lam|| over convex weights lam,
                    the Euclidean distance from the origin to P (Roa and Suarez 2009 ask for
                    a value that says how far a grasp is from force closure).

Q is continuous through the force-closure boundary (both branches vanish there), invariant
under rotations about the centre of mass (they act on a wrench as the orthogonal map
diag(R, R)), and monotone: a larger mu or an extra contact only enlarges P, so Q never drops.

Lower bound of touching grasps: the centroid of contact i's cone edges is n_i, so
[n_i ; p_i x n_i / rho] lies in P and, with |p_i| <= rho,

    distance <= sqrt(1 + |p_i x n_i|^2 / rho^2) <= sqrt(2) = TOUCH_BOUND,

hence Q >= -TOUCH_BOUND for every grasp with at least one contact. Grasps that do not touch
are ranked below that, with a slope so that the GP sees which way to go instead of a
plateau (a start pose in collision is backed off before closing, see
graspbo_worker.grasper, so it has no value of its own):

    no contact:       Q = -(TOUCH_BOUND + min(gap_m / rho, 1))         in [-2.414, -1.414]

Algorithms, chosen for N <= ~100 wrenches in about a millisecond:

- distance: the min-norm-point problem is an NNLS problem (Lawson and Hanson's active set,
  also for flat hulls and single points, where Qhull cannot build a 6-D hull at all). With
  A = [W^T ; 1^T] (7 x N) and e = (0, .., 0, 1), write u = t lam:

      ||A u - e||^2 = t^2 ||W^T lam||^2 + (t - 1)^2,   minimised over t at t = 1 / (1 + d^2)
                    = d^2 / (1 + d^2),                  d = ||W^T lam||,

  which increases with d, so min over u >= 0 gives the min-norm point: lam = u / sum(u).
  The answer is then certified: for x = W^T lam and any wrench set, the hyperplane
  {y : y . x = min_j w_j . x} has all of P on one side, so

      min_j (w_j . x) / |x|  <=  distance  <=  |x|,

  and lam is accepted when the two bounds agree within _MNP_TOL (relative to max_j |w_j|) or
  |x| itself is below it. Otherwise Wolfe's (1976) min-norm-point iterations continue from
  lam: add the wrench minimising w_j . x to the corral, move to the corral's affine
  minimiser, drop the weights that line search drives to zero, until the bounds agree.
  The check is needed: A is rank deficient whenever P is flat (rank 3 for one contact,
  whose m wrenches lie in a plane), and at the optimum the duals A^T (e - A u) of the
  wrenches in that plane are rounding noise; SciPy's Lawson-Hanson (1.15-1.17) then tries
  such a wrench, rejects it as dependent but leaves its column overwritten by the Householder
  vector, later accepts the corrupted column, and returns a non-optimal lam with a residual
  it does not have. A torque-free contact (normal through the centre of mass, every contact
  on a sphere) hits this in about 1 of 60 cases: distance 1.156 instead of 1.
- epsilon: a full hull is wasteful (48 wrenches of 6 contacts have ~2 500 facets and Qhull
  needs ~10 ms), so an expanding polytope (EPA, as Zheng 2013 does for this measure) builds
  only the facets near the origin. It starts from a 6-simplex through the min-norm point's
  support (whose hull already holds the origin) and keeps an inner polytope Q_t of wrenches,
  Q_t in P. Take the facet (u, b) of Q_t nearest the origin, d = -b = epsilon(Q_t) <= epsilon.
  If max_j u . w_j <= d, u supports P there, P lies in {u . x <= d}, so epsilon <= d and
  epsilon = d exactly. Otherwise the maximising wrench joins Q_t (beneath-beyond update of
  the facets it sees); each wrench joins at most once. The result equals
  min(-ConvexHull(W).equations[:, -1]); Qhull stays as the fall-back if a solve fails.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from graspbo_common.errors import GraspboError
from graspbo_common.friction_cone import DEFAULT_CONE_EDGES, friction_cone_edges
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import nnls
from scipy.spatial import ConvexHull, QhullError

from graspbo_worker.wrench import primitive_wrenches

__all__ = [
    "DEFAULT_MU",
    "TOUCH_BOUND",
    "GraspQuality",
    "QualityInputError",
    "grasp_quality",
    "hull_distance",
    "no_contact_quality",
    "wrench_space_quality",
]

TOUCH_BOUND: float = math.sqrt(2.0)
DEFAULT_MU = 0.5  # Dex-Net's default

# Wrenches are O(1) (|force| = sqrt(1 + mu^2), torque no larger), so absolute tolerances work.
_DISTANCE_TOL = 1e-9  # origin is outside P when its distance exceeds this
_MNP_TOL = 1e-12  # min-norm point: certified distance bounds this close, times max |w_j|
_MAX_WOLFE_STEPS = 500  # major cycles; each adds one wrench and lowers |x| strictly
_EPSILON_TOL = 1e-9  # force closure needs a ball at least this large
_SUPPORT_TOL = 1e-10  # EPA: a wrench this close to a facet's plane is on it, not beyond it
_FLAT_TOL = 1e-9  # P is flat when no wrench is farther than this from a 5-D affine hull
_SEED_TOL = 1e-4  # min-norm support rows this close to the seeds' affine hull are skipped
_UNIT_TOL = 1e-3  # normals this close to unit length are accepted (and renormalised)
# Contact points may sit a little outside rho (collision margins); farther means a wrong frame.
_POINT_RADIUS_SLACK = 0.5

_DIM = 6
# Row k lists the simplex vertices other than k.
_SIMPLEX_FACETS = np.array([[j for j in range(_DIM + 1) if j != k] for k in range(_DIM + 1)])
# Row k lists the facet positions other than k: the facet's ridges.
_FACET_RIDGES = np.array([[j for j in range(_DIM) if j != k] for k in range(_DIM)])
_MAX_EPA_WRENCHES = 6000  # ridge keys are 5 base-N digits; N^5 must fit in int64


class QualityInputError(GraspboError, ValueError):
    """Contacts or parameters handed to the grasp quality that it cannot interpret."""


@dataclass(frozen=True)
class GraspQuality:
    """The wrench-space quality of one contact set (see the module docstring)."""

    quality: float  # the signed value the optimiser maximises
    force_closure: bool
    epsilon: float  # Ferrari-Canny radius (0.0 when not force closure)
    distance: float  # distance from the origin to the hull (0.0 when force closure)
    n_contacts: int


def grasp_quality(
    points: ArrayLike,
    normals: ArrayLike,
    rho: float,
    mu: float = DEFAULT_MU,
    cone_edges: int = DEFAULT_CONE_EDGES,
) -> GraspQuality:
    """Return the signed wrench-space quality of contacts (points, inward normals).

    Q = +epsilon under force closure, else -distance(0, conv{w_ij}); Q >= -TOUCH_BOUND.
    `points` (k, 3) are in the object frame with origin at the centre of mass, metres;
    `normals` (k, 3) are inward unit normals; rho is the object's maxRadius, metres.

    >>> p = [[1, 0, 0], [-1, 0, 0]]
    >>> grasp_quality(p, [[-1, 0, 0], [1, 0, 0]], rho=1.0).force_closure
    False
    """
    p, n = _validated_contacts(points, normals, rho)
    mu = _validated_mu(mu)
    cone_edges = _validated_cone_edges(cone_edges)
    wrenches = primitive_wrenches(p, friction_cone_edges(n, mu, cone_edges), rho)
    result = wrench_space_quality(wrenches, n_contacts=len(p))
    # Only points beyond rho (collision margin) could break the bound; keep the ranking.
    return replace(result, quality=max(result.quality, -TOUCH_BOUND))


def wrench_space_quality(wrenches: ArrayLike, n_contacts: int) -> GraspQuality:
    """Return +epsilon or -distance of the origin to conv(wrenches), wrenches (N, 6)."""
    W = _validated_wrenches(wrenches)
    distance, weights = _min_norm_point(W)
    if distance > _DISTANCE_TOL:
        return GraspQuality(-distance, False, 0.0, distance, n_contacts)
    epsilon = _ferrari_canny_epsilon(W, seed_rows=np.flatnonzero(weights > 0.0))
    if epsilon > _EPSILON_TOL:
        return GraspQuality(epsilon, True, epsilon, 0.0, n_contacts)
    # The origin lies on the boundary of P (e.g. in a flat hull): no ball, no gap.
    return GraspQuality(-distance, False, 0.0, distance, n_contacts)


def hull_distance(wrenches: ArrayLike) -> float:
    """Return min ||W^T lam|| over lam >= 0, sum(lam) = 1: the distance from 0 to conv(W)."""
    return _min_norm_point(_validated_wrenches(wrenches))[0]


def no_contact_quality(gap_m: float, rho: float) -> float:
    """Return -(TOUCH_BOUND + min(gap_m / rho, 1)): below every touching grasp, worse with gap.

    gap_m is the smallest distance between the hand and the object after closing, metres.
    """
    gap_m = _validated_length("gap_m", gap_m, "the hand-object gap after closing")
    rho = _validated_rho(rho)
    return -(TOUCH_BOUND + min(gap_m / rho, 1.0))


# --- distance: min-norm point by NNLS -------------------------------------------------------


def _min_norm_point(W: NDArray[np.float64]) -> tuple[float, NDArray[np.float64]]:
    """Return (d, lam): d = ||W^T lam|| minimal over convex weights lam (module docstring).

    NNLS gives lam; unless |x| <= tol or the certificate gap |x| - min_j (w_j . x) / |x| is,
    Wolfe's iterations polish it (x = W^T lam, tol = _MNP_TOL max_j |w_j|).
    """
    tol = _MNP_TOL * float(np.sqrt(np.max(np.einsum("ij,ij->i", W, W))))
    weights = _nnls_weights(W)
    x = W.T @ weights
    length = float(np.linalg.norm(x))
    if length <= tol or length - float(np.min(W @ x)) / length <= tol:
        return length, weights
    return _wolfe_min_norm_point(W, weights, tol)


def _nnls_weights(W: NDArray[np.float64]) -> NDArray[np.float64]:
    """Return lam = u / sum(u), u = argmin_{u >= 0} ||[W^T ; 1^T] u - e|| (module docstring)."""
    n_wrenches = W.shape[0]
    A = np.vstack([W.T, np.ones(n_wrenches)])
    e = np.zeros(_DIM + 1)
    e[-1] = 1.0
    try:
        u, _ = nnls(A, e, maxiter=50 * n_wrenches)
    except RuntimeError:  # iteration limit: Wolfe starts from the shortest wrench instead
        u = np.zeros(n_wrenches)
    total = u.sum()
    if not total > 0.0:  # u = 0 has residual 1 > d^2 / (1 + d^2), so only a failed solve
        u = np.zeros(n_wrenches)
        u[np.argmin(np.einsum("ij,ij->i", W, W))] = 1.0
        total = 1.0
    return u / total


def _wolfe_min_norm_point(
    W: NDArray[np.float64], weights: NDArray[np.float64], tol: float
) -> tuple[float, NDArray[np.float64]]:
    """Return (d, lam) by Wolfe's min-norm-point algorithm, started from convex weights.

    Corral C (rows of W with lam_i > 0). Minor cycle: a = affine minimiser of C; if some
    a_i <= 0, step lam <- lam + theta (a - lam) with the largest theta keeping lam >= 0 and
    drop the wrenches whose weight reached 0; repeat until a > 0, then lam = a. Major cycle:
    stop when |x| <= tol or |x| - min_j (w_j . x) / |x| <= tol, else add argmin_j w_j . x.
    Each major cycle lowers |x|, so no corral repeats; the step limit only guards rounding.
    """
    corral = np.flatnonzero(weights > 0.0)
    lam = weights[corral] / weights[corral].sum()
    best_length, best = math.inf, (corral, lam)
    for _ in range(_MAX_WOLFE_STEPS):
        while True:
            a = _affine_minimiser_weights(W[corral])
            negative = np.flatnonzero(a <= 0.0)
            if negative.size == 0:
                lam = a
                break
            ratio = lam[negative] / (lam[negative] - a[negative])
            leaving = int(np.argmin(ratio))
            lam = lam + ratio[leaving] * (a - lam)
            keep = lam > 0.0
            keep[negative[leaving]] = False
            corral, lam = corral[keep], lam[keep] / lam[keep].sum()
        x = lam @ W[corral]
        length = float(np.linalg.norm(x))
        if length >= best_length:
            break  # no progress: rounding has the last word
        best_length, best = length, (corral, lam)
        if length <= tol:
            break
        support = W @ x
        entering = int(np.argmin(support))
        if length - support[entering] / length <= tol or entering in corral:
            break
        corral = np.append(corral, entering)
        lam = np.append(lam, 0.0)
    corral, lam = best
    result = np.zeros(W.shape[0])
    result[corral] = lam
    return best_length, result


def _affine_minimiser_weights(S: NDArray[np.float64]) -> NDArray[np.float64]:
    """Return a with sum(a) = 1 minimising ||S^T a|| over the affine hull of the rows of S.

    a = (1 - sum(c), c) with c the least-squares (minimum-norm if S is affinely dependent)
    solution of (S[1:] - S[0])^T c = -S[0]; differences keep it well posed when the hull
    passes through the origin, where the Gram matrix S S^T is singular.
    """
    if len(S) == 1:
        return np.ones(1)
    c = np.linalg.lstsq((S[1:] - S[0]).T, -S[0], rcond=None)[0]
    return np.concatenate([[1.0 - c.sum()], c])


# --- epsilon: expanding polytope ------------------------------------------------------------


class _EpaFailureError(Exception):
    """The expanding polytope could not be kept consistent; Qhull decides instead."""


def _ferrari_canny_epsilon(W: NDArray[np.float64], seed_rows: NDArray[np.intp]) -> float:
    """Return epsilon(conv W) when the origin is in conv W, <= 0 on its boundary, 0 when flat."""
    simplex = _initial_simplex(W, seed_rows)
    if simplex is None:
        return 0.0
    if W.shape[0] <= _MAX_EPA_WRENCHES:
        try:
            return _expanding_polytope_epsilon(W, simplex)
        except (np.linalg.LinAlgError, _EpaFailureError):
            pass
    return _qhull_epsilon(W)


def _initial_simplex(
    W: NDArray[np.float64], seed_rows: NDArray[np.intp]
) -> NDArray[np.intp] | None:
    """Return 7 affinely independent rows of W, seeds first, or None if conv W is flat.

    Greedy Gram-Schmidt: after the seeds, each new vertex is the wrench farthest from the
    affine hull of those chosen, which keeps the simplex fat and its centroid well inside.
    """
    order = [int(r) for r in seed_rows] or [int(np.argmax(np.linalg.norm(W, axis=1)))]
    base = W[order[0]]
    chosen = [order[0]]
    basis = np.empty((0, _DIM))

    def residual(v: NDArray[np.float64]) -> NDArray[np.float64]:
        for _ in range(2):  # twice is enough for Gram-Schmidt to stay orthogonal
            v = v - (v @ basis.T) @ basis
        return v

    for row in order[1:]:
        v = residual(W[row] - base)
        length = float(np.linalg.norm(v))
        if length > _SEED_TOL:  # a thin seed simplex would only slow the expansion down
            chosen.append(row)
            basis = np.vstack([basis, v / length])
    while len(chosen) < _DIM + 1:
        R = residual(W - base)
        lengths = np.linalg.norm(R, axis=1)
        row = int(np.argmax(lengths))
        if lengths[row] <= _FLAT_TOL:
            return None
        chosen.append(row)
        basis = np.vstack([basis, R[row] / lengths[row]])
    return np.array(chosen, dtype=np.intp)


def _facet_planes(
    X: NDArray[np.float64], facets: NDArray[np.intp]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Return outward unit normals u (f, 6) and heights h (f,) of facets (f, 6) of wrench rows.

    X holds the wrenches relative to an interior point c. A facet's hyperplane is
    a . (x - c) = 1, so one batched 6 x 6 solve gives it, already oriented outward; then
    u = a / |a| and h = 1 / |a| is its distance from c. The caller forms the Qhull-style
    offset b = -(u . c + h), so that u . x + b <= 0 inside.
    """
    a = np.linalg.solve(X[facets], np.ones((*facets.shape, 1)))[..., 0]
    length = np.sqrt(np.einsum("ij,ij->i", a, a))
    return a / length[:, None], 1.0 / length


def _expanding_polytope_epsilon(W: NDArray[np.float64], simplex: NDArray[np.intp]) -> float:
    """Return epsilon(conv W) by growing conv(simplex) towards the facet nearest the origin.

    Beneath-beyond update for a new vertex q: the facets that see q (u . q + b > tol) retire;
    each horizon ridge (a ridge of exactly one retired facet) spans a new facet with q.
    Facets are sorted 6-tuples of wrench rows in preallocated arrays (rows [0, used)); a
    retired facet gets offset -inf, which keeps it from being nearest or visible again.
    Ridges are keyed as 5-digit base-N integers, so finding the horizon is one sort.
    """
    n_wrenches = W.shape[0]
    radix = n_wrenches ** np.arange(_DIM - 2, -1, -1, dtype=np.int64)
    interior = W[simplex].mean(axis=0)
    X = W - interior
    capacity = 512
    facets = np.empty((capacity, _DIM), dtype=np.intp)
    normals = np.empty((capacity, _DIM))
    offsets = np.full(capacity, -np.inf)
    used = _DIM + 1
    facets[:used] = simplex[_SIMPLEX_FACETS]
    facets[:used].sort(axis=1)
    normals[:used], height = _facet_planes(X, facets[:used])
    offsets[:used] = -(normals[:used] @ interior + height)
    for _ in range(n_wrenches - _DIM):
        nearest = int(np.argmax(offsets[:used]))  # max b = min signed distance -b
        support = W @ normals[nearest]
        new_vertex = int(np.argmax(support))
        if support[new_vertex] + offsets[nearest] <= _SUPPORT_TOL:
            return float(-offsets[nearest])
        visible = np.flatnonzero(normals[:used] @ W[new_vertex] + offsets[:used] > _SUPPORT_TOL)
        # Horizon: ridges of visible facets that no other visible facet shares.
        ridges = facets[visible][:, _FACET_RIDGES].reshape(-1, _DIM - 1)
        key = ridges @ radix
        order = np.argsort(key)
        sorted_key = key[order]
        once = np.ones(len(key) + 1, dtype=bool)
        np.not_equal(sorted_key[1:], sorted_key[:-1], out=once[1:-1])
        horizon = ridges[order[once[1:] & once[:-1]]]
        n_new = len(horizon)
        if n_new < _DIM:
            raise _EpaFailureError
        if used + n_new > capacity:
            capacity = 2 * (used + n_new)
            facets = np.resize(facets, (capacity, _DIM))
            normals = np.resize(normals, (capacity, _DIM))
            offsets = np.concatenate([offsets[:used], np.full(capacity - used, -np.inf)])
        rows = slice(used, used + n_new)
        facets[rows, :-1] = horizon
        facets[rows, -1] = new_vertex
        facets[rows].sort(axis=1)
        normals[rows], height = _facet_planes(X, facets[rows])
        offsets[rows] = -(normals[rows] @ interior + height)
        offsets[visible] = -np.inf
        used += n_new
    raise _EpaFailureError


def _qhull_epsilon(W: NDArray[np.float64]) -> float:
    """Return min over Qhull facets of -b, or 0.0 when Qhull finds the hull flat."""
    try:
        hull = ConvexHull(W)
    except QhullError:
        return 0.0
    return float(np.min(-hull.equations[:, -1]))


# --- input validation -----------------------------------------------------------------------


def _validated_contacts(
    points: ArrayLike, normals: ArrayLike, rho: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    rho = _validated_rho(rho)
    p = _as_rows("points", points, "object-frame contact positions in metres")
    n = _as_rows("normals", normals, "inward unit contact normals")
    if len(p) != len(n):
        raise QualityInputError(
            f"points and normals must pair up, got {len(p)} points and {len(n)} normals"
        )
    if len(p) == 0:
        raise QualityInputError(
            "grasp_quality needs at least one contact; for a grasp that touches nothing use "
            "no_contact_quality(gap_m, rho)"
        )
    length = np.linalg.norm(n, axis=1)
    bad = np.flatnonzero(np.abs(length - 1.0) > _UNIT_TOL)
    if bad.size:
        i = int(bad[0])
        raise QualityInputError(
            f"normal {i} {n[i].tolist()} has length {length[i]:.6g}; expected an inward unit "
            f"normal (length 1 within {_UNIT_TOL:g})"
        )
    radius_m = np.linalg.norm(p, axis=1)
    limit_m = (1.0 + _POINT_RADIUS_SLACK) * rho
    far = np.flatnonzero(radius_m > limit_m)
    if far.size:
        i = int(far[0])
        raise QualityInputError(
            f"contact point {i} {p[i].tolist()} is {radius_m[i]:.6g} m from the centre of mass, "
            f"beyond {1.0 + _POINT_RADIUS_SLACK:g} rho = {limit_m:.6g} m; points must be in the "
            "object frame with origin at the centre of mass"
        )
    return p, n / length[:, None]


def _as_rows(name: str, value: ArrayLike, meaning: str) -> NDArray[np.float64]:
    try:
        rows = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise QualityInputError(f"{name} must be a (k, 3) array of {meaning}: {error}") from None
    if rows.ndim != 2 or rows.shape[1] != 3:
        raise QualityInputError(
            f"{name} must be a (k, 3) array of {meaning}, got shape {rows.shape}"
        )
    not_finite = np.flatnonzero(~np.isfinite(rows).all(axis=1))
    if not_finite.size:
        i = int(not_finite[0])
        raise QualityInputError(f"{name} row {i} is not finite: {rows[i].tolist()}")
    return rows


def _validated_wrenches(wrenches: ArrayLike) -> NDArray[np.float64]:
    try:
        W = np.asarray(wrenches, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise QualityInputError(f"wrenches must be an (N, 6) array: {error}") from None
    if W.ndim != 2 or W.shape[1] != _DIM or W.shape[0] == 0:
        raise QualityInputError(f"wrenches must be an (N, 6) array with N >= 1, got {W.shape}")
    if not np.isfinite(W).all():
        raise QualityInputError("wrenches must be finite")
    return W


def _validated_rho(rho: float) -> float:
    value = _as_float("rho", rho)
    if not value > 0.0:
        raise QualityInputError(
            f"rho must be a positive length in metres (the object's largest distance from its "
            f"centre of mass to a mesh vertex), got {rho!r}"
        )
    return value


def _validated_mu(mu: float) -> float:
    value = _as_float("mu", mu)
    if not value >= 0.0:
        raise QualityInputError(f"mu must be a friction coefficient >= 0, got {mu!r}")
    return value


def _validated_cone_edges(cone_edges: int) -> int:
    if isinstance(cone_edges, bool) or not isinstance(cone_edges, int | np.integer):
        raise QualityInputError(f"cone_edges must be an integer >= 3, got {cone_edges!r}")
    if cone_edges < 3:
        raise QualityInputError(
            f"cone_edges must be >= 3 (fewer edges span no cone), got {cone_edges}"
        )
    return int(cone_edges)


def _validated_length(name: str, value: float, meaning: str) -> float:
    length = _as_float(name, value)
    if not length >= 0.0:
        raise QualityInputError(f"{name} ({meaning}) must be >= 0 metres, got {value!r}")
    return length


def _as_float(name: str, value: float) -> float:
    if isinstance(value, bool):
        raise QualityInputError(f"{name} must be a finite number, got {value!r}")
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise QualityInputError(f"{name} must be a finite number, got {value!r}") from None
    if not math.isfinite(number):
        raise QualityInputError(f"{name} must be a finite number, got {value!r}")
    return number
