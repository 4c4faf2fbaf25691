"""Waypoint legs and the acceptance rule the paper leaves open.

Routes are padded arrays: ``waypoints`` (N, W, 2) with ``n_waypoints`` (N,)
valid entries per agent; ``leg_index`` (N,) is the waypoint being flown to.
Leg 0 starts at the agent's start position, leg k > 0 at waypoint k - 1.

Acceptance rule: waypoint k is reached when the agent is within
``accept_radius_m`` of it, or, for every waypoint but the last, when the
agent has passed the line through the waypoint perpendicular to the leg
(so an avoidance manoeuvre that carries it past a turn point does not make it
come back and circle). The last waypoint (the destination) is reached by the
radius test only. ``leg_index == n_waypoints`` means arrived.
"""

import numpy as np


def current_leg(leg_index, waypoints, n_waypoints, start):
    """Leg start ``q_o`` and end ``q_d`` (N, 2 each); arrived agents keep their last leg."""
    rows = np.arange(len(leg_index))
    k = np.minimum(leg_index, n_waypoints - 1)
    q_d = waypoints[rows, k]
    q_o = np.where((k > 0)[:, None], waypoints[rows, np.maximum(k - 1, 0)], start)
    return q_o, q_d


def advance_waypoints(q, leg_index, waypoints, n_waypoints, start, accept_radius_m, leg=None):
    """Return the new leg index after applying the acceptance rule once.

    ``leg``: the current ``(q_o, q_d)`` if the caller has it already.
    """
    q_o, q_d = leg if leg is not None else current_leg(leg_index, waypoints, n_waypoints, start)
    flying = leg_index < n_waypoints
    to_wp = q - q_d
    within = np.hypot(to_wp[:, 0], to_wp[:, 1]) <= accept_radius_m
    passed = np.sum(to_wp * (q_d - q_o), axis=1) >= 0.0
    is_last = leg_index >= n_waypoints - 1
    reached = flying & (within | (passed & ~is_last))
    return leg_index + reached.astype(leg_index.dtype)
