"""The waypoint acceptance rule (README, *Waypoint acceptance*)."""

import numpy as np

from controllers.waypoints import advance_waypoints, current_leg

START = np.array([[0.0, 0.0]])
ROUTE = np.array([[[10.0, 0.0], [10.0, 10.0]]])
N_WP = np.array([2])


def _advance(q, leg):
    return advance_waypoints(np.array([q], dtype=float), np.array([leg]), ROUTE, N_WP, START, 1.0)[0]


def test_legs_start_at_the_start_then_at_the_previous_waypoint():
    q_o, q_d = current_leg(np.array([0]), ROUTE, N_WP, START)
    np.testing.assert_array_equal(q_o, [[0.0, 0.0]]), np.testing.assert_array_equal(q_d, [[10.0, 0.0]])
    q_o, q_d = current_leg(np.array([1]), ROUTE, N_WP, START)
    np.testing.assert_array_equal(q_o, [[10.0, 0.0]]), np.testing.assert_array_equal(q_d, [[10.0, 10.0]])


def test_intermediate_waypoint_by_radius_or_by_passing_abeam():
    assert _advance((9.5, 0.5), 0) == 1  # within 1 m
    assert _advance((8.0, 0.0), 0) == 0  # short of it
    assert _advance((10.2, -6.0), 0) == 1  # pushed wide by avoidance, but past it


def test_destination_only_by_radius():
    assert _advance((10.0, 10.9), 1) == 2  # arrived
    assert _advance((10.0, 12.0), 1) == 1  # overflown but not within 1 m: come back
    assert _advance((10.0, 10.0), 2) == 2  # arrived stays arrived
