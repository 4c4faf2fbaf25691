"""Eq. 1: the unicycle plant, its exact arc step and its envelope."""

import math

import numpy as np
import pytest

from aircraft.unicycle import UnicycleLimits, UnicyclePlant, UnicycleState, unicycle_step


def _state(theta=0.0):
    return UnicycleState(tick=0, position_m=np.zeros((1, 2)), theta_rad=np.array([theta]), speed_mps=np.ones(1), turn_rate_rad_s=np.zeros(1))


def test_straight_flight():
    s = unicycle_step(_state(math.pi / 2), np.zeros(1), np.array([2.0]), 0.5)
    np.testing.assert_allclose(s.position_m, [[0.0, 1.0]], atol=1e-15)
    assert s.tick == 1


def test_quarter_circle_lands_on_the_circle():
    # u = 0.5 rad/s, v = 1 m/s: radius 2 m; pi seconds turn 90 deg left
    s = unicycle_step(_state(0.0), np.array([0.5]), np.array([1.0]), math.pi)
    np.testing.assert_allclose(s.position_m, [[2.0, 2.0]], atol=1e-14)
    assert s.theta_rad[0] == pytest.approx(math.pi / 2)


def test_many_small_steps_agree_with_one_big_step():
    # exactness: composing arcs gives the same arc (rounding only)
    big = unicycle_step(_state(0.3), np.array([-0.7]), np.array([1.3]), 2.0)
    small = _state(0.3)
    for _ in range(240):
        small = unicycle_step(small, np.array([-0.7]), np.array([1.3]), 2.0 / 240)
    np.testing.assert_allclose(small.position_m, big.position_m, atol=1e-12)


def test_matches_an_independent_fine_euler_integration():
    # forward Euler at 1e-5 s has error O(dt) ~ 1e-5 m over 1 s
    u, v, theta, p = 1.1, 0.9, 0.2, np.zeros(2)
    for _ in range(100_000):
        p = p + 1e-5 * v * np.array([math.cos(theta), math.sin(theta)])
        theta += 1e-5 * u
    s = unicycle_step(_state(0.2), np.array([u]), np.array([v]), 1.0)
    np.testing.assert_allclose(s.position_m[0], p, atol=1e-4)


def test_envelope_clips_speed_and_turn_rate_and_reports_the_limit():
    limits = UnicycleLimits(v_min_mps=0.8, v_max_mps=1.0, turn_rate_max_rad_s=np.array([0.2, np.inf]))
    plant = UnicyclePlant(np.zeros((2, 2)), np.zeros(2), limits, dt_s=0.1)
    u, v, limited = plant.step(np.array([-3.0, -3.0]), np.array([0.1, 5.0]))
    np.testing.assert_array_equal(u, [-0.2, -3.0])
    np.testing.assert_array_equal(v, [0.8, 1.0])
    np.testing.assert_array_equal(limited, [True, False])


def test_time_is_derived_from_the_tick_count():
    plant = UnicyclePlant(np.zeros((1, 2)), np.zeros(1), UnicycleLimits(), dt_s=1 / 120)
    for _ in range(120 * 7):
        plant.step(np.zeros(1), np.ones(1))
    assert plant.state.tick == 840
    assert plant.time_s == 7.0  # exact: 840 * (1/120) rounds to 7.0, no accumulated sum
