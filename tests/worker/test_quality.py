"""Wrench-space grasp quality on analytic contact sets, against independent computations.

References used here and nowhere in the code under test: Qhull's facet offsets, a brute-force
facet enumeration, and an SLSQP solution of the min-norm-point QP.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from graspbo_common.errors import GraspboError
from graspbo_worker.friction_cone import cross, friction_cone_edges, tangent_basis
from graspbo_worker.quality import (
    TOUCH_BOUND,
    GraspQuality,
    QualityInputError,
    collision_quality,
    grasp_quality,
    hull_distance,
    no_contact_quality,
    wrench_space_quality,
)
from graspbo_worker.wrench import primitive_wrenches
from numpy.typing import NDArray
from scipy.optimize import minimize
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


def test_frictional_quality_is_invariant_under_eighth_turns_about_the_vertical() -> None:
    # The tangent basis turns with the normal up to a phase, which an eighth turn about z
    # maps onto the same 8 cone edges; other rotations change the 8-edge pyramid slightly.
    rng = np.random.default_rng(19)
    for k in (3, 4, 6):
        points, normals = random_contacts(rng, k)
        q = grasp_quality(points, normals, rho=1.0, mu=0.5)
        for eighths in (1, 3, 6):
            R = Rotation.from_rotvec([0.0, 0.0, eighths * np.pi / 4]).as_matrix()
            rotated = grasp_quality(points @ R.T, normals @ R.T, rho=1.0, mu=0.5)
            assert rotated.force_closure == q.force_closure
            assert rotated.quality == pytest.approx(q.quality, abs=1e-9)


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


def test_distance_matches_a_brute_force_qp_on_random_small_sets() -> None:
    rng = np.random.default_rng(31)
    compared = 0
    for k in (1, 2, 2, 3, 3, 4):
        for _ in range(4):
            points, normals = random_contacts(rng, k)
            mu = float(rng.uniform(0.0, 0.8))
            W = wrenches_of(points, normals, mu)
            distance = hull_distance(W)
            reference = qp_distance(W, seed=compared)
            assert distance <= reference + 1e-9
            assert distance == pytest.approx(reference, abs=1e-6)
            compared += 1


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


# --- no contact and collision ---------------------------------------------------------------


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


def test_collision_values_are_below_every_no_contact_value() -> None:
    rho = 0.06
    worst_no_contact = no_contact_quality(10.0, rho)
    depths_m = np.linspace(0.0, 2.0 * rho, 41)
    values = np.array([collision_quality(depth_m, rho) for depth_m in depths_m])
    assert np.all(values <= worst_no_contact)
    assert np.all(values[1:] < worst_no_contact)
    assert np.all(np.diff(values[depths_m <= rho]) < 0.0)
    assert values[-1] == pytest.approx(-(TOUCH_BOUND + 2.0))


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


def test_tangent_basis_is_continuous_away_from_the_upward_pole() -> None:
    rng = np.random.default_rng(43)
    normals = unit_rows(rng.normal(size=(500, 3)))
    normals = normals[normals[:, 2] < 0.9]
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


def test_bad_gap_depth_and_wrenches_raise_quality_input_error() -> None:
    with pytest.raises(QualityInputError, match=r"gap_m .* must be >= 0"):
        no_contact_quality(-0.01, 0.05)
    with pytest.raises(QualityInputError, match="rho must be a positive length"):
        no_contact_quality(0.01, -0.05)
    with pytest.raises(QualityInputError, match=r"depth_m .* must be >= 0"):
        collision_quality(-1e-3, 0.05)
    with pytest.raises(QualityInputError, match="depth_m must be a finite number"):
        collision_quality(float("nan"), 0.05)
    with pytest.raises(QualityInputError, match=r"wrenches must be an \(N, 6\) array"):
        hull_distance(np.zeros((4, 3)))
    with pytest.raises(QualityInputError, match="wrenches must be finite"):
        wrench_space_quality(np.full((8, 6), np.inf), n_contacts=1)


def test_normals_near_unit_length_are_renormalised() -> None:
    exact = grasp_quality(equator(3), -equator(3), rho=1.0)
    sloppy = grasp_quality(equator(3), -equator(3) * (1.0 + 5e-4), rho=1.0)
    assert isinstance(sloppy, GraspQuality)
    assert sloppy.quality == pytest.approx(exact.quality, abs=1e-12)
