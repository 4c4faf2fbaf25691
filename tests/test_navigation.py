"""Eq. 2, 5, 6: navigation function, its gradient, target heading, free-flight command."""

import math

import numpy as np
import pytest

from controllers.navigation import NavigationGains, navigation_command, navigation_gradient, navigation_potential, target_heading
from controllers.params import ParameterError


def _numeric_gradient(q, q_o, q_d, Kp, Rp, h=1e-6):
    grad = np.zeros_like(q)
    for axis in range(2):
        step = np.zeros_like(q)
        step[:, axis] = h
        grad[:, axis] = (navigation_potential(q + step, q_o, q_d, Kp, Rp) - navigation_potential(q - step, q_o, q_d, Kp, Rp)) / (2 * h)
    return grad


def test_gradient_matches_finite_differences_everywhere():
    rng = np.random.default_rng(7)
    n = 400
    q_d = rng.uniform(-5, 5, (n, 2))
    q_o = q_d + rng.uniform(-50, 50, (n, 2))
    # points near the destination (inside Rp, where beta' acts) and far away
    q = q_d + np.concatenate((rng.uniform(-2, 2, (n // 2, 2)), rng.uniform(-60, 60, (n // 2, 2))))
    Kp, Rp = 20.0, 1.5
    analytic = navigation_gradient(q, q_o, q_d, Kp, Rp)
    numeric = _numeric_gradient(q, q_o, q_d, Kp, Rp)
    # central differences: truncation ~h^2 * V''' (tiny) plus rounding of
    # V ~ 1e5 m^2 over 2h: eps * 1e5 / 1e-6 ~ 2e-5; allow 1e-4 relative.
    np.testing.assert_allclose(analytic, numeric, rtol=1e-4, atol=1e-4)


def test_on_the_leg_the_target_heading_points_at_the_destination():
    q_o = np.array([[0.0, 0.0]])
    q_d = np.array([[100.0, 100.0]])
    q = np.array([[30.0, 30.0]])
    assert target_heading(q, q_o, q_d, 20.0, 1.0)[0] == pytest.approx(math.pi / 4, abs=1e-12)


def test_off_the_leg_the_target_heading_turns_toward_the_line():
    # Leg along +x, agent 5 m left of it (north), far from the destination
    # (beta = 1): V = |q - q_d|^2 + Kp y^2, so -grad V = (-2(x - 100), -2y - 2 Kp y).
    q_o, q_d = np.array([[0.0, 0.0]]), np.array([[100.0, 0.0]])
    q = np.array([[20.0, 5.0]])
    expected = math.atan2(-2 * 5.0 - 2 * 20.0 * 5.0, 2 * 80.0)
    assert target_heading(q, q_o, q_d, 20.0, 1.0)[0] == pytest.approx(expected, abs=1e-12)


def test_degenerate_leg_has_no_cross_track_term():
    q = np.array([[3.0, 4.0]])
    same = np.array([[0.0, 0.0]])
    np.testing.assert_allclose(navigation_gradient(q, same, same, 20.0, 1.0), [[6.0, 8.0]])


def test_free_flight_command_is_eq_5_and_6():
    theta = np.array([0.0, 3.0])
    theta_t = np.array([0.5, -3.0])  # second error wraps to 2pi - 6 = +0.283
    u, v = navigation_command(theta, theta_t, 0.6, 1.0)
    np.testing.assert_allclose(u, [0.3, 0.6 * (2 * math.pi - 6.0)], atol=1e-12)
    np.testing.assert_array_equal(v, [1.0, 1.0])


@pytest.mark.parametrize("field, value", [("K_per_s", 0.0), ("K_per_s", -1.0), ("Kp", -0.1), ("Rp_m", 0.0)])
def test_gains_reject_non_positive_values(field, value):
    with pytest.raises(ParameterError) as err:
        NavigationGains(**{field: value})
    assert err.value.name == field
