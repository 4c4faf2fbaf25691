"""Waypoint acceptance compiled: controllers.waypoints.advance_waypoints and current_leg, in place.

Compiled: two numpy functions of a dozen calls each per law step."""

import numba
import numpy as np


@numba.njit(cache=True)
def arrivals(q, leg, waypoints, n_waypoints, start, accept_radius_m, q_o, q_d, active, newly):
    """Apply the acceptance rule once (the leg index and its ends updated in place); ``newly``:
    the active agents that reached their destination now; returns how many."""
    count = 0
    for a in range(q.shape[0]):
        flying = leg[a] < n_waypoints[a]
        t0, t1 = q[a, 0] - q_d[a, 0], q[a, 1] - q_d[a, 1]
        within = np.hypot(t0, t1) <= accept_radius_m[a]
        passed = t0 * (q_d[a, 0] - q_o[a, 0]) + t1 * (q_d[a, 1] - q_o[a, 1]) >= 0.0
        is_last = leg[a] >= n_waypoints[a] - 1
        if flying and (within or (passed and not is_last)):
            leg[a] += 1
            k = min(leg[a], n_waypoints[a] - 1)
            q_d[a, 0], q_d[a, 1] = waypoints[a, k, 0], waypoints[a, k, 1]
            if k > 0:
                q_o[a, 0], q_o[a, 1] = waypoints[a, k - 1, 0], waypoints[a, k - 1, 1]
            else:
                q_o[a, 0], q_o[a, 1] = start[a, 0], start[a, 1]
        newly[a] = active[a] and leg[a] >= n_waypoints[a]
        if newly[a]:
            count += 1
    return count
