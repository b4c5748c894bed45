"""Wrench-space grasp quality on analytic contact sets, against independent computations.

References used here and nowhere in the code under test: Qhull's facet offsets, a brute-force
facet enumeration, SLSQP solutions of the min-norm-point QP, and distance bounds certified by
points from an LP and BVLS.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from graspbo_common.errors import GraspboError
from graspbo_common.friction_cone import cross, friction_cone_edges, tangent_basis
from graspbo_worker.quality import (
    TOUCH_BOUND,
    GraspQuality,
    QualityInputError,
    grasp_quality,
    hull_distance,
    no_contact_quality,
    wrench_space_quality,
)
from graspbo_worker.wrench import primitive_wrenches
from numpy.typing import NDArray
from scipy.optimize import linprog, lsq_linear, minimize
from scipy.spatial import ConvexHull
from scipy.spatial.transform import Rotation

Array = NDArray[np.float64]

TETRAHEDRON = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]]) / math.sqrt(3.0)
OCTAHEDRON = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1.0]])


def equator(k: int) -> Array:
    angle_rad = 2.0 * np.pi * np.arange(k) / k
    return np.stack([np.cos(angle_rad), np.sin(angle_rad), np.zeros(k)], axis=1)


def unit_rows(v: Array) -> Array:
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def random_contacts(rng: np.random.Generator, k: int, rho: float = 1.0) -> tuple[Array, Array]:
    """k contacts inside the ball of radius rho, inward normals roughly towards the centre."""
    direction = unit_rows(rng.normal(size=(k, 3)))
    points = direction * rho * rng.uniform(0.3, 1.0, size=(k, 1))
    normals = unit_rows(-direction + 0.4 * rng.normal(size=(k, 3)))
    return points, normals


def wrenches_of(points: Array, normals: Array, mu: float, rho: float = 1.0, m: int = 8) -> Array:
    return primitive_wrenches(points, friction_cone_edges(normals, mu, m), rho)


def qhull_epsilon(W: Array) -> float:
    return float(np.min(-ConvexHull(W).equations[:, -1]))


def qp_distance(W: Array, starts: int = 4, seed: int = 0) -> float:
    """min ||W^T lam|| over the simplex by SLSQP from several starts (an upper bound)."""
    rng = np.random.default_rng(seed)
    n = len(W)
    best = math.inf
    for start in range(starts):
        lam0 = np.full(n, 1.0 / n) if start == 0 else rng.dirichlet(np.ones(n))
        result = minimize(
            lambda lam: float(np.sum((W.T @ lam) ** 2)),
            lam0,
            jac=lambda lam: 2.0 * W @ (W.T @ lam),
            method="SLSQP",
            bounds=[(0.0, 1.0)] * n,
            constraints=[{"type": "eq", "fun": lambda lam: np.sum(lam) - 1.0}],
            options={"ftol": 1e-15, "maxiter": 500},
        )
        lam = np.clip(result.x, 0.0, None)
        best = min(best, float(np.linalg.norm(W.T @ (lam / lam.sum()))))
    return best


def certified_distance_bounds(W: Array) -> tuple[float, float]:
    """(lower, upper) bounds on the distance from 0 to conv(W), proven by their own points.

    Any convex combination x = W^T lam gives upper = |x|, and all wrenches lie beyond the
    plane y . x = min_j w_j . x, so min_j w_j . x / |x| is a lower bound. The points come from
    solvers that share no code with the one under test: an L-infinity LP (HiGHS; it reaches
    x = 0 when the origin is inside) and BVLS on [W^T ; 1^T] u = e, u >= 0, each then
    polished to the exact affine minimiser of its support (smallest weights dropped until
    all are positive), which makes the bounds meet.
    """
    n = len(W)
    cost = np.zeros(n + 1)
    cost[-1] = 1.0  # min t subject to -t <= W^T lam <= t, lam in the simplex
    lp = linprog(
        cost,
        A_ub=np.block([[W.T, -np.ones((6, 1))], [-W.T, -np.ones((6, 1))]]),
        b_ub=np.zeros(12),
        A_eq=np.concatenate([np.ones(n), [0.0]])[None, :],
        b_eq=[1.0],
        bounds=[(0.0, None)] * (n + 1),
        method="highs",
    )
    A = np.vstack([W.T, np.ones(n)])
    e = np.zeros(7)
    e[-1] = 1.0
    bvls = lsq_linear(A, e, bounds=(0.0, np.inf), method="bvls", tol=1e-15).x
    candidates = [np.clip(lam, 0.0, None) for lam in (lp.x[:n], bvls)]
    for lam in list(candidates):
        support = list(np.flatnonzero(lam > 1e-9 * lam.max()))
        while support:
            S = W[support]
            c = np.linalg.lstsq((S[1:] - S[0]).T, -S[0], rcond=None)[0]
            a = np.concatenate([[1.0 - c.sum()], c])
            if a.min() >= 0.0:
                candidates.append(np.zeros(n))
                candidates[-1][support] = a
                break
            support.pop(int(np.argmin(a)))
    lower, upper = 0.0, math.inf
    for lam in candidates:
        x = W.T @ (lam / lam.sum())
        length = float(np.linalg.norm(x))
        upper = min(upper, length)
        if length > 0.0:
            lower = max(lower, float(np.min(W @ x)) / length)
    return lower, upper


def brute_force_epsilon(W: Array) -> float:
    """min over all supporting hyperplanes through 6 wrenches of the origin's distance."""
    best = math.inf
    for subset in itertools.combinations(range(len(W)), 6):
        S = np.hstack([W[list(subset)], np.ones((6, 1))])
        _, sv, vt = np.linalg.svd(S)
        if sv[-1] < 1e-9:
            continue  # affinely dependent: no unique hyperplane
        plane = vt[-1]
        u, b = plane[:6], plane[6]
        scale = np.linalg.norm(u)
        side = (W @ u + b) / scale
        if np.all(side <= 1e-9):
            best = min(best, -b / scale)
        elif np.all(side >= -1e-9):
            best = min(best, b / scale)
    return best


def block_rotation(R: Array) -> Array:
    out = np.zeros((6, 6))
    out[:3, :3] = R
    out[3:, 3:] = R
    return out


# --- force closure on analytic contact sets -------------------------------------------------


def test_two_antipodal_hard_contacts_are_not_force_closure() -> None:
    q = grasp_quality([[1, 0, 0], [-1, 0, 0]], [[-1, 0, 0], [1, 0, 0]], rho=1.0, mu=0.0)
    assert not q.force_closure
    assert q.quality <= 0.0
    # The two wrenches are opposite, so the origin is their midpoint: on the hull, Q = 0.
    assert q.quality == pytest.approx(0.0, abs=1e-9)
    assert q.epsilon == 0.0


@pytest.mark.parametrize("mu", [0.1, 0.5, 1.0, 3.0])
def test_two_antipodal_frictional_contacts_are_not_force_closure(mu: float) -> None:
    rng = np.random.default_rng(7)
    for _ in range(5):
        axis = unit_rows(rng.normal(size=(1, 3)))[0]
        radius_m = rng.uniform(0.02, 0.1)
        points = np.array([axis, -axis]) * radius_m
        q = grasp_quality(points, -points / radius_m, rho=0.1, mu=mu)
        # No wrench has torque about the joining line, so the hull is flat.
        assert not q.force_closure
        assert q.quality <= 0.0
        assert q.quality == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize(
    "points",
    [equator(3), TETRAHEDRON, equator(4), OCTAHEDRON],
    ids=["three-on-equator", "tetrahedron", "four-on-equator", "octahedron"],
)
def test_well_spread_frictional_contacts_on_a_sphere_are_force_closure(points: Array) -> None:
    rho = 0.05
    q = grasp_quality(points * rho, -points, rho=rho, mu=0.5)
    assert q.force_closure
    assert q.quality > 0.0
    assert q.quality == q.epsilon
    assert q.distance == 0.0
    assert q.n_contacts == len(points)


@pytest.mark.parametrize(
    "points", [equator(3), TETRAHEDRON, OCTAHEDRON], ids=["equator", "tetrahedron", "octahedron"]
)
@pytest.mark.parametrize("cone_edges", [4, 8])
def test_epsilon_of_symmetric_sets_matches_qhull_facets(points: Array, cone_edges: int) -> None:
    # Symmetric sets have many coplanar wrenches: the hard case for an incremental hull.
    for mu in (0.2, 0.5, 1.0):
        q = grasp_quality(points, -points, rho=1.0, mu=mu, cone_edges=cone_edges)
        W = wrenches_of(points, -points, mu, m=cone_edges)
        assert q.epsilon == pytest.approx(qhull_epsilon(W), abs=1e-9)


def test_epsilon_matches_qhull_facets_on_random_force_closure_sets() -> None:
    rng = np.random.default_rng(11)
    checked = 0
    for k in (3, 4, 6, 8):
        for _ in range(12):
            points, normals = random_contacts(rng, k)
            mu = float(rng.uniform(0.2, 1.0))
            q = grasp_quality(points, normals, rho=1.0, mu=mu)
            W = wrenches_of(points, normals, mu)
            reference = qhull_epsilon(W)
            assert q.force_closure == (reference > 1e-9)
            if q.force_closure:
                checked += 1
                assert q.epsilon == pytest.approx(reference, abs=1e-9)
    assert checked > 20


def test_epsilon_matches_brute_force_facet_enumeration() -> None:
    rng = np.random.default_rng(3)
    checked = 0
    while checked < 6:
        points, normals = random_contacts(rng, 3)
        q = grasp_quality(points, normals, rho=1.0, mu=0.8, cone_edges=3)
        if q.force_closure:
            checked += 1
            W = wrenches_of(points, normals, 0.8, m=3)
            assert q.epsilon == pytest.approx(brute_force_epsilon(W), abs=1e-9)


# --- monotonicity and invariance ------------------------------------------------------------


def test_quality_grows_with_friction() -> None:
    rng = np.random.default_rng(5)
    mus = np.linspace(0.0, 1.2, 13)
    sets = [(equator(3), -equator(3)), (TETRAHEDRON, -TETRAHEDRON)]
    sets += [random_contacts(rng, k) for k in (1, 2, 3, 3, 4, 5)]
    for points, normals in sets:
        values = [grasp_quality(points, normals, rho=1.0, mu=mu).quality for mu in mus]
        assert np.all(np.diff(values) >= -1e-9), values
    # Not just flat: friction is what closes the three-contact equator grasp.
    low = grasp_quality(equator(3), -equator(3), rho=1.0, mu=0.0).quality
    high = grasp_quality(equator(3), -equator(3), rho=1.0, mu=0.5).quality
    assert high > low + 0.1


def test_quality_is_lipschitz_in_friction_through_the_closure_boundary() -> None:
    # Each wrench moves by at most sqrt(2) d_mu, and so does the signed distance: no jump
    # where force closure starts (mu ~ 0 for the equator grasp).
    mus = np.linspace(0.0, 0.2, 81)
    values = [grasp_quality(equator(3), -equator(3), rho=1.0, mu=mu).quality for mu in mus]
    assert values[0] <= 0.0 < values[-1]
    assert np.max(np.abs(np.diff(values))) <= math.sqrt(2.0) * (mus[1] - mus[0]) + 1e-12


def test_wrench_space_quality_is_invariant_under_rotation_about_the_centre_of_mass() -> None:
    rng = np.random.default_rng(13)
    for k in (1, 2, 3, 4, 6):
        points, normals = random_contacts(rng, k)
        W = wrenches_of(points, normals, mu=0.6)
        q = wrench_space_quality(W, n_contacts=k)
        for R in Rotation.random(3, random_state=int(rng.integers(1 << 30))).as_matrix():
            rotated = wrench_space_quality(W @ block_rotation(R).T, n_contacts=k)
            assert rotated.force_closure == q.force_closure
            assert rotated.quality == pytest.approx(q.quality, abs=1e-9)


def test_hard_contact_quality_is_invariant_under_any_rotation() -> None:
    rng = np.random.default_rng(17)
    for k in (2, 3, 7):
        points, normals = random_contacts(rng, k)
        q = grasp_quality(points, normals, rho=1.0, mu=0.0)
        for R in Rotation.random(3, random_state=int(rng.integers(1 << 30))).as_matrix():
            rotated = grasp_quality(points @ R.T, normals @ R.T, rho=1.0, mu=0.0)
            assert rotated.quality == pytest.approx(q.quality, abs=1e-9)


def test_frictional_quality_is_invariant_under_any_rotation_about_the_vertical() -> None:
    # t1 = z x n / |z x n| turns with the contact, so the cone edges do too, for any m.
    rng = np.random.default_rng(19)
    for k in (1, 2, 3, 4, 6):
        points, normals = random_contacts(rng, k)
        for cone_edges in (3, 8):
            q = grasp_quality(points, normals, rho=1.0, mu=0.5, cone_edges=cone_edges)
            for angle_rad in rng.uniform(-np.pi, np.pi, size=4):
                R = Rotation.from_rotvec([0.0, 0.0, angle_rad]).as_matrix()
                rotated = grasp_quality(points @ R.T, normals @ R.T, 1.0, 0.5, cone_edges)
                assert rotated.force_closure == q.force_closure
                assert rotated.quality == pytest.approx(q.quality, abs=1e-9)


def test_vertical_normals_keep_their_cone_only_through_multiples_of_the_edge_angle() -> None:
    # At n = +-z the basis falls back to t1 = x, which does not turn: a contact on top of the
    # object (n = -z) keeps its pyramid under turns by 2 pi / m, and only those.
    points = np.array([[0.6, 0.0, 0.5], [-0.5, 0.2, -0.6]])
    normals = unit_rows(np.array([[0.0, 0.0, -1.0], [0.5, -0.2, 0.8]]))
    q = grasp_quality(points, normals, rho=1.0, mu=0.5)

    def turned(angle_rad: float) -> float:
        R = Rotation.from_rotvec([0.0, 0.0, angle_rad]).as_matrix()
        return grasp_quality(points @ R.T, normals @ R.T, rho=1.0, mu=0.5).quality

    eighths = np.arange(1, 8) * np.pi / 4
    assert np.allclose([turned(a) for a in eighths], q.quality, atol=1e-9)
    between = [turned(a) for a in eighths + np.pi / 8]
    assert np.min(np.abs(np.array(between) - q.quality)) > 1e-4  # the pole is an exception


def test_mirror_images_in_a_horizontal_plane_have_the_same_quality_for_any_cone() -> None:
    # z -> -z is the +-offset_m symmetry of a grasp; it maps t1 to M t1 and t2 to -M t2.
    rng = np.random.default_rng(53)
    M = np.diag([1.0, 1.0, -1.0])
    for k in (1, 2, 3, 4, 6):
        for _ in range(4):
            points, normals = random_contacts(rng, k)
            mu = float(rng.uniform(0.1, 1.0))
            for cone_edges in (3, 4, 5, 8):
                q = grasp_quality(points, normals, 1.0, mu, cone_edges)
                mirrored = grasp_quality(points @ M, normals @ M, 1.0, mu, cone_edges)
                assert mirrored.force_closure == q.force_closure
                assert mirrored.quality == pytest.approx(q.quality, abs=1e-9)


def test_mirror_images_in_vertical_planes_have_the_same_quality_for_even_cones() -> None:
    # A vertical mirror maps t1 to -M t1 and t2 to M t2: edge angle a goes to pi - a, which
    # is again an edge angle when m is even.
    rng = np.random.default_rng(59)
    for k in (1, 2, 3, 4, 6):
        for _ in range(4):
            points, normals = random_contacts(rng, k)
            mu = float(rng.uniform(0.1, 1.0))
            for angle_rad in (np.pi / 2, float(rng.uniform(0.0, np.pi))):  # y -> -y, any plane
                u = np.array([np.cos(angle_rad), np.sin(angle_rad), 0.0])
                M = np.eye(3) - 2.0 * np.outer(u, u)
                for cone_edges in (4, 8):
                    q = grasp_quality(points, normals, 1.0, mu, cone_edges)
                    mirrored = grasp_quality(points @ M, normals @ M, 1.0, mu, cone_edges)
                    assert mirrored.force_closure == q.force_closure
                    assert mirrored.quality == pytest.approx(q.quality, abs=1e-9)


def test_adding_a_contact_never_lowers_quality() -> None:
    rng = np.random.default_rng(23)
    for _ in range(8):
        points, normals = random_contacts(rng, 8)
        mu = float(rng.uniform(0.0, 1.0))
        values = [grasp_quality(points[:k], normals[:k], 1.0, mu).quality for k in range(1, 9)]
        assert np.all(np.diff(values) >= -1e-9), values
    # Repeating a contact changes nothing.
    points, normals = random_contacts(rng, 4)
    once = grasp_quality(points, normals, 1.0, 0.5).quality
    twice = grasp_quality(np.vstack([points, points[:1]]), np.vstack([normals, normals[:1]]), 1.0)
    assert twice.quality == pytest.approx(once, abs=1e-9)


# --- distance outside force closure ---------------------------------------------------------


def test_contact_whose_normal_passes_through_the_centre_has_quality_minus_one() -> None:
    # Every cone edge has unit force along n, so no point of the hull is nearer than the
    # centroid [n ; 0]: distance exactly 1.
    for mu in (0.0, 0.5, 2.0):
        q = grasp_quality([[0.0, 0.03, 0.0]], [[0.0, -1.0, 0.0]], rho=0.05, mu=mu)
        assert q.quality == pytest.approx(-1.0, abs=1e-12)
        assert q.distance == pytest.approx(1.0, abs=1e-12)
        assert not q.force_closure


def test_one_contact_gives_exactly_the_distance_of_its_cone_hull() -> None:
    rng = np.random.default_rng(29)
    for _ in range(10):
        points, normals = random_contacts(rng, 1)
        normals = unit_rows(normals + rng.normal(size=(1, 3)))  # also oblique contacts
        mu = float(rng.uniform(0.0, 1.5))
        q = grasp_quality(points, normals, rho=1.0, mu=mu)
        reference = qp_distance(wrenches_of(points, normals, mu))
        assert q.distance <= reference + 1e-9  # exact minimum: below any feasible point
        assert q.distance == pytest.approx(reference, abs=1e-6)
        assert q.quality == -q.distance


def test_torque_free_contact_found_by_the_simulator_has_distance_exactly_one() -> None:
    # A sphere contact the simulator reported: p x n ~ 3e-17, so every wrench is
    # [n + mu t ; mu p x t / rho] and the centroid [n ; 0] is the min-norm point. SciPy's
    # NNLS answered 1.156 here (and 1.0 for the same numbers rounded to 8 digits).
    hex_floats = np.vectorize(float.fromhex)
    points = hex_floats([["0x1.a4b291eea0722p-8", "0x1.4b96eab997382p-8", "0x1.d8ecdc98a5020p-6"]])
    normals = hex_floats(
        [["-0x1.b63a02ade7219p-3", "-0x1.5967df2bfd852p-3", "-0x1.eca165c9abe22p-1"]]
    )
    q = grasp_quality(points, normals, rho=float.fromhex("0x1.eb87f36f13880p-6"))
    assert q.quality == pytest.approx(-1.0, abs=1e-12)


def test_every_torque_free_single_contact_has_distance_exactly_one() -> None:
    # Normal through the centre of mass: all edges have unit force along n, the centroid
    # [n ; 0] is in the hull, so the distance is exactly 1 for any mu, rho, m and direction.
    rng = np.random.default_rng(61)
    distances = []
    for _ in range(1500):
        direction = unit_rows(rng.normal(size=(1, 3)))
        rho = float(10.0 ** rng.uniform(-4, 2))
        points = direction * rho * rng.uniform(0.05, 1.0)
        mu = float(rng.choice([0.0, 1e-9, rng.uniform(0.05, 2.0)]))
        cone_edges = int(rng.choice([3, 4, 8]))
        distances.append(grasp_quality(points, -direction, rho, mu, cone_edges).distance)
    assert np.max(np.abs(np.array(distances) - 1.0)) <= 1e-12


def degenerate_contact_sets(rng: np.random.Generator) -> list[tuple[Array, Array, float, float]]:
    """(points, normals, rho, mu) of 1-3 contacts that make flat or nearly flat hulls."""
    sets = []
    for _ in range(25):
        k = int(rng.integers(1, 4))
        # Generic contacts at a tiny and a huge scale (rho 0.1 mm and 100 m).
        for rho in (1e-4, 1e2):
            points, normals = random_contacts(rng, k, rho=rho)
            sets.append((points, normals, rho, float(rng.uniform(0.0, 1.5))))
        # Torque-free contacts: normals through the centre of mass.
        points, normals = random_contacts(rng, k)
        sets.append((points, -unit_rows(points), 1.0, float(rng.uniform(0.1, 1.0))))
        # Near-parallel normals (within 1e-7 rad), points spread out.
        normal = unit_rows(rng.normal(size=(1, 3)))
        normals = unit_rows(normal + 1e-7 * rng.normal(size=(k, 3)))
        sets.append((random_contacts(rng, k)[0], normals, 1.0, float(rng.uniform(0.1, 1.0))))
        # Contacts very close to the centre of mass: torques 1e-4 of the forces.
        points, normals = random_contacts(rng, k)
        sets.append((points * 1e-4, normals, 1.0, float(rng.uniform(0.1, 1.0))))
        # Hard and nearly hard contacts: duplicate and near-duplicate edges.
        points, normals = random_contacts(rng, k)
        sets.append((points, normals, 1.0, float(rng.choice([0.0, 1e-9, 5.0]))))
    return sets


def test_distance_lies_within_certified_bounds_of_an_independent_qp() -> None:
    rng = np.random.default_rng(31)
    sets = [(*random_contacts(rng, k), 1.0, float(rng.uniform(0.0, 0.8))) for k in (1, 2, 3) * 20]
    sets += degenerate_contact_sets(rng)
    for index, (points, normals, rho, mu) in enumerate(sets):
        W = wrenches_of(points, normals, mu, rho=rho)
        lower, upper = certified_distance_bounds(W)
        assert upper - lower <= 1e-9, (index, lower, upper)  # the reference is exact
        distance = hull_distance(W)
        assert lower - 1e-12 <= distance <= upper + 1e-12, (index, distance, lower, upper)


def test_a_wrong_nnls_answer_is_polished_to_the_same_quality(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # SciPy's NNLS can return feasible but non-optimal weights; stand in for it with ones
    # that put all the weight on one random wrench (or give up), and the certificate check
    # must send every set, force closure or not, through Wolfe's iterations to the same Q.
    rng = np.random.default_rng(67)
    sets = [(*random_contacts(rng, k), float(rng.uniform(0.1, 1.0))) for k in (1, 2, 3, 4, 6) * 8]
    expected = [grasp_quality(p, n, 1.0, mu) for p, n, mu in sets]
    assert 5 < sum(q.force_closure for q in expected) < len(sets) - 5

    def wrong_nnls(A: Array, b: Array, maxiter: int) -> tuple[Array, float]:
        if rng.random() < 0.2:
            raise RuntimeError("Maximum number of iterations reached.")
        u = np.zeros(A.shape[1])
        u[rng.integers(A.shape[1])] = rng.uniform(0.1, 1.0)
        return u, 0.0

    monkeypatch.setattr("graspbo_worker.quality.nnls", wrong_nnls)
    for (points, normals, mu), reference in zip(sets, expected, strict=True):
        q = grasp_quality(points, normals, 1.0, mu)
        assert q.force_closure == reference.force_closure
        assert q.quality == pytest.approx(reference.quality, abs=1e-12)


def test_distance_is_exact_for_flat_hulls_qhull_cannot_build() -> None:
    # Two hard contacts: the hull is a segment between two wrenches.
    a = np.array([1.0, 0.0, 0.0, 0.0, 0.5, 0.0])
    b = np.array([0.0, 1.0, 0.0, 0.0, 0.0, 0.5])
    t = np.clip(-(a @ (b - a)) / ((b - a) @ (b - a)), 0.0, 1.0)
    assert hull_distance(np.array([a, b])) == pytest.approx(np.linalg.norm(a + t * (b - a)))
    assert hull_distance(np.array([a])) == pytest.approx(np.linalg.norm(a))


def test_touching_grasps_never_rank_below_the_touch_bound() -> None:
    rng = np.random.default_rng(37)
    worst = 0.0
    for _ in range(200):
        # Tangential normals at the rim are the worst case of the bound.
        direction = unit_rows(rng.normal(size=(1, 3)))
        normal = unit_rows(cross(direction, rng.normal(size=(1, 3))))
        points = direction * rng.uniform(0.9, 1.0)
        q = grasp_quality(points * 0.05, normal, rho=0.05, mu=float(rng.uniform(0.0, 1.0)))
        worst = min(worst, q.quality)
    assert -TOUCH_BOUND <= worst < -1.0


# --- no contact ---------------------------------------------------------------------------


def test_no_contact_values_are_below_every_touching_grasp_and_fall_with_the_gap() -> None:
    rho = 0.06
    gaps_m = np.linspace(0.0, 2.0 * rho, 41)
    values = np.array([no_contact_quality(gap_m, rho) for gap_m in gaps_m])
    assert values[0] == pytest.approx(-TOUCH_BOUND)
    assert np.all(values[1:] < -TOUCH_BOUND)
    within = gaps_m <= rho
    assert np.all(np.diff(values[within]) < 0.0)  # the GP sees a slope, not a plateau
    assert np.all(values[~within] == pytest.approx(-(TOUCH_BOUND + 1.0)))
    # Scale-free: the same gap relative to the object gives the same value.
    assert no_contact_quality(0.01, 0.05) == pytest.approx(no_contact_quality(0.02, 0.1))


# --- building blocks ------------------------------------------------------------------------


def test_tangent_basis_is_orthonormal_and_right_handed_everywhere() -> None:
    rng = np.random.default_rng(41)
    normals = np.vstack(
        [
            unit_rows(rng.normal(size=(200, 3))),
            [[0, 0, 1.0], [0, 0, -1.0], [1.0, 0, 0]],
            unit_rows(np.array([[1e-9, -2e-9, 1.0], [1e-170, 0.0, 1.0], [3e-9, 1e-9, -1.0]])),
        ]
    )
    t1, t2 = tangent_basis(normals)
    frame = np.stack([t1, t2, normals], axis=2)
    assert np.allclose(np.einsum("kji,kjl->kil", frame, frame), np.eye(3), atol=1e-12)
    assert np.allclose(np.linalg.det(frame), 1.0)


def test_tangent_basis_is_horizontal_and_turns_with_rotations_about_the_vertical() -> None:
    rng = np.random.default_rng(42)
    normals = unit_rows(rng.normal(size=(100, 3)))
    t1, t2 = tangent_basis(normals)
    assert np.all(t1[:, 2] == 0.0)
    for angle_rad in rng.uniform(-np.pi, np.pi, size=3):
        R = Rotation.from_rotvec([0.0, 0.0, angle_rad]).as_matrix()
        r1, r2 = tangent_basis(normals @ R.T)
        assert np.allclose(r1, t1 @ R.T, atol=1e-12)
        assert np.allclose(r2, t2 @ R.T, atol=1e-12)


def test_tangent_basis_is_continuous_away_from_the_poles() -> None:
    rng = np.random.default_rng(43)
    normals = unit_rows(rng.normal(size=(500, 3)))
    normals = normals[np.abs(normals[:, 2]) < 0.9]
    nudged = unit_rows(normals + 1e-6 * rng.normal(size=normals.shape))
    t1, _ = tangent_basis(normals)
    t1_nudged, _ = tangent_basis(nudged)
    assert np.max(np.linalg.norm(t1 - t1_nudged, axis=1)) < 1e-4


def test_cone_edges_have_unit_normal_force_and_average_to_the_normal() -> None:
    rng = np.random.default_rng(47)
    normals = unit_rows(rng.normal(size=(5, 3)))
    edges = friction_cone_edges(normals, mu=0.7, cone_edges=8)
    assert edges.shape == (5, 8, 3)
    assert np.allclose(np.einsum("kmi,ki->km", edges, normals), 1.0)
    tangential = edges - normals[:, None, :]
    assert np.allclose(np.linalg.norm(tangential, axis=2), 0.7)
    assert np.allclose(edges.mean(axis=1), normals)  # the centroid behind TOUCH_BOUND


def test_primitive_wrench_torque_is_the_moment_about_the_centre_of_mass_over_rho() -> None:
    points = np.array([[0.1, 0.0, 0.0], [0.0, 0.0, 0.2]])
    normals = np.array([[-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    edges = friction_cone_edges(normals, mu=0.4, cone_edges=5)
    W = primitive_wrenches(points, edges, rho=0.2)
    assert W.shape == (10, 6)
    assert np.allclose(W[:5, :3], edges[0])
    assert np.allclose(W[7, 3:], np.cross(points[1], edges[1, 2]) / 0.2)


# --- bad input ------------------------------------------------------------------------------

GOOD_POINTS = [[0.05, 0.0, 0.0], [-0.05, 0.0, 0.0]]
GOOD_NORMALS = [[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0]]


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"points": [0.05, 0.0, 0.0]}, r"points must be a \(k, 3\) array.*got shape \(3,\)"),
        ({"normals": [[1.0, 0.0], [1.0, 0.0]]}, r"normals must be a \(k, 3\) array"),
        ({"points": [[0.05, 0.0, 0.0]]}, "1 points and 2 normals"),
        ({"points": np.zeros((0, 3)), "normals": np.zeros((0, 3))}, "no_contact_quality"),
        ({"points": [[0.05, np.nan, 0.0], [-0.05, 0, 0]]}, "points row 0 is not finite"),
        ({"normals": [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]}, "normal 0 .* has length 0"),
        ({"normals": [[-2.0, 0.0, 0.0], [1.0, 0.0, 0.0]]}, "expected an inward unit normal"),
        ({"points": [[0.5, 0.0, 0.0], [-0.05, 0, 0]]}, "origin at the centre of mass"),
        ({"points": [["a", 0, 0], [0, 0, 0]]}, r"points must be a \(k, 3\) array"),
        ({"rho": 0.0}, "rho must be a positive length"),
        ({"rho": float("nan")}, "rho must be a finite number"),
        ({"mu": -0.1}, "mu must be a friction coefficient >= 0"),
        ({"mu": float("inf")}, "mu must be a finite number"),
        ({"cone_edges": 2}, "cone_edges must be >= 3"),
        ({"cone_edges": 8.0}, "cone_edges must be an integer"),
        ({"cone_edges": True}, "cone_edges must be an integer"),
    ],
)
def test_bad_input_raises_quality_input_error_with_a_helpful_message(
    kwargs: dict[str, object], message: str
) -> None:
    arguments: dict[str, object] = {
        "points": GOOD_POINTS,
        "normals": GOOD_NORMALS,
        "rho": 0.05,
        "mu": 0.5,
        "cone_edges": 8,
    }
    arguments.update(kwargs)
    with pytest.raises(QualityInputError, match=message) as caught:
        grasp_quality(**arguments)  # type: ignore[arg-type]
    assert isinstance(caught.value, GraspboError)
    assert isinstance(caught.value, ValueError)


def test_bad_gap_and_wrenches_raise_quality_input_error() -> None:
    with pytest.raises(QualityInputError, match=r"gap_m .* must be >= 0"):
        no_contact_quality(-0.01, 0.05)
    with pytest.raises(QualityInputError, match="rho must be a positive length"):
        no_contact_quality(0.01, -0.05)
    with pytest.raises(QualityInputError, match="gap_m must be a finite number"):
        no_contact_quality(float("nan"), 0.05)
    with pytest.raises(QualityInputError, match=r"wrenches must be an \(N, 6\) array"):
        hull_distance(np.zeros((4, 3)))
    with pytest.raises(QualityInputError, match="wrenches must be finite"):
        wrench_space_quality(np.full((8, 6), np.inf), n_contacts=1)


def test_normals_near_unit_length_are_renormalised() -> None:
    exact = grasp_quality(equator(3), -equator(3), rho=1.0)
    sloppy = grasp_quality(equator(3), -equator(3) * (1.0 + 5e-4), rho=1.0)
    assert isinstance(sloppy, GraspQuality)
    assert sloppy.quality == pytest.approx(exact.quality, abs=1e-12)
