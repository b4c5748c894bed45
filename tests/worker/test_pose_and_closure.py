"""Pure parts of a trial: the commanded palm pose and the first-contact search."""

from __future__ import annotations

import math

import numpy as np
import pytest
from graspbo_worker import closure
from graspbo_worker.hands.barrett import FingerSpeeds
from graspbo_worker.pose import (
    PoseNoise,
    apply_noise,
    matrix_to_quaternion,
    palm_pose,
    quaternion_to_matrix,
)

CUBE = np.array([[x, y, z] for x in (-1, 1) for y in (-2, 2) for z in (-3, 3)]) * 0.01


def test_distance_is_the_gap_from_the_palm_plane_to_the_object() -> None:
    for params in (
        {"distance_m": 0.03},
        {"distance_m": 0.01, "offset_m": 0.02, "azimuth_rad": 0.7},
        {"distance_m": 0.05, "elevation_rad": 0.4, "lateral_m": -0.01, "roll_rad": 1.0},
    ):
        centre, rotation = palm_pose(params, CUBE)
        a = rotation[:, 2]
        gap = np.min((CUBE - centre) @ a)
        assert gap == pytest.approx(params["distance_m"], abs=1e-12)


def test_default_hand_looks_along_x_with_a_horizontal_closing_plane() -> None:
    centre, rotation = palm_pose({"distance_m": 0.0, "offset_m": 0.02}, CUBE)
    assert rotation[:, 2] == pytest.approx([1, 0, 0])  # palm normal
    assert rotation[:, 0] == pytest.approx([0, 0, 1])  # F1 -> F2 is vertical
    assert rotation[:, 1] == pytest.approx([0, -1, 0])  # F3 on the -y side
    assert centre == pytest.approx([-0.01, 0.0, 0.02])


def test_positive_elevation_approaches_from_above() -> None:
    centre, rotation = palm_pose({"distance_m": 0.02, "elevation_rad": 0.5}, CUBE)
    assert rotation[2, 2] < 0  # looking down
    assert centre[2] > 0


def test_quaternion_round_trip() -> None:
    rng = np.random.default_rng(3)
    for _ in range(50):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        m = quaternion_to_matrix(q)
        back = np.array(matrix_to_quaternion(m))
        assert back == pytest.approx(q * np.sign(q[3]), abs=1e-12)


def test_same_seed_gives_the_same_noisy_pose() -> None:
    noise = PoseNoise(0.002, 0.02, 0.01)
    c, r = palm_pose({"distance_m": 0.02}, CUBE)
    a = apply_noise(c, r, noise, np.random.default_rng(7))
    b = apply_noise(c, r, noise, np.random.default_rng(7))
    other = apply_noise(c, r, noise, np.random.default_rng(8))
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1]) and a[2] == b[2]
    assert not np.array_equal(a[0], other[0])


def test_negative_noise_sigma_is_rejected() -> None:
    from graspbo_common.space import ParameterError

    with pytest.raises(ParameterError, match="position_sigma_m"):
        PoseNoise(position_sigma_m=-1.0)


def _line(q_contact: float, speed: float = 0.1, radius: float = 0.016):
    """A link approaching a surface head-on: d(q) = speed (q_contact - q) + target."""

    def safe(q: float) -> tuple[float, float, bool]:
        d = speed * (q_contact - q) + closure.TARGET_GAP_M
        exact = d < radius
        d_seen = d if exact else radius
        return (d_seen - closure.TARGET_GAP_M) / 0.15, d_seen - closure.TARGET_GAP_M, exact

    return safe


def test_first_contact_finds_the_touching_angle_precisely() -> None:
    for q_contact in (0.05, 0.7, 2.0):
        q, touched = closure.first_contact(_line(q_contact), 0.0, 2.44)
        assert touched
        assert q == pytest.approx(q_contact, abs=closure.GAP_TOLERANCE_M / 0.1)


def test_first_contact_without_an_obstacle_closes_fully() -> None:
    q, touched = closure.first_contact(_line(10.0), 0.0, 2.44)
    assert (q, touched) == (2.44, False)


def test_first_contact_does_not_tunnel_through_a_thin_feature() -> None:
    # A feature 2 mm thick at q in [1.0, 1.0 + 0.002 / 0.1]: distance is |q - mid| based.
    mid, half = 1.01, 0.01

    def safe(q: float) -> tuple[float, float, bool]:
        d = 0.1 * (abs(q - mid) - half) + closure.TARGET_GAP_M
        d = min(d, 0.016)
        return (d - closure.TARGET_GAP_M) / 0.1, d - closure.TARGET_GAP_M, d < 0.016

    q, touched = closure.first_contact(safe, 0.0, 2.44)
    assert touched
    assert q == pytest.approx(mid - half, abs=1e-3)


def test_finger_speed_bounds_cover_the_links() -> None:
    speeds = FingerSpeeds.of_hand()
    assert speeds.distal_coupled > speeds.proximal_coupled > speeds.distal_alone > 0
    assert math.isfinite(speeds.distal_coupled)
