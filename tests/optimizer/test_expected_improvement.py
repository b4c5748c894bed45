import numpy as np
import pytest
from graspbo_optimizer.expected_improvement import (
    expected_improvement,
    exploration_margin,
    log_expected_improvement,
)


@pytest.mark.parametrize(
    ("mu", "sd", "f_max", "xi"),
    [(0.0, 1.0, 0.5, 0.0), (1.2, 0.3, 1.0, 0.1), (-1.0, 2.0, 0.0, 0.05)],
)
def test_ei_matches_monte_carlo_integration(mu: float, sd: float, f_max: float, xi: float) -> None:
    rng = np.random.default_rng(0)
    samples = rng.normal(mu, sd, size=2_000_000)
    monte_carlo = np.mean(np.maximum(0.0, samples - (f_max + xi)))
    ei = expected_improvement(np.array([mu]), np.array([sd**2]), f_max, xi)[0]
    assert ei == pytest.approx(monte_carlo, rel=5e-3, abs=1e-4)


def test_ei_is_zero_where_the_variance_is_zero() -> None:
    ei = expected_improvement(np.array([3.0, -1.0]), np.array([0.0, 0.0]), 0.0, 0.0)
    assert np.all(ei == 0.0)


def test_margin_lowers_ei() -> None:
    mu, var = np.array([0.2]), np.array([0.5])
    assert expected_improvement(mu, var, 0.0, 0.3)[0] < expected_improvement(mu, var, 0.0, 0.0)[0]


def test_log_ei_equals_log_of_ei_where_ei_is_representable() -> None:
    mu = np.linspace(-8, 3, 200)
    var = np.full(200, 0.7)
    ei = expected_improvement(mu, var, 0.5, 0.01)
    assert np.allclose(log_expected_improvement(mu, var, 0.5, 0.01), np.log(ei), rtol=1e-9)


def test_log_ei_stays_finite_and_ordered_where_ei_underflows() -> None:
    mu = -np.logspace(1, 12, 300)
    var = np.full(300, 1.0)
    assert np.all(expected_improvement(mu[100:], var[100:], 0.0) == 0.0)
    log_ei = log_expected_improvement(mu, var, 0.0)
    assert np.all(np.isfinite(log_ei))
    assert np.all(np.diff(log_ei) < 0)


def test_exploration_margin_modes() -> None:
    assert exploration_margin("paper", 42.0, 10) == pytest.approx(0.42)
    assert exploration_margin("per_point", 42.0, 10) == pytest.approx(0.042)
    assert exploration_margin("fixed", 42.0, 10, fixed=0.2) == 0.2
    with pytest.raises(ValueError, match="expected paper, per_point or fixed"):
        exploration_margin("bogus", 1.0, 1)  # type: ignore[arg-type]
