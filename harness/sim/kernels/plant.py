"""The unicycle world compiled: the envelope, the ticks between law steps, the divergence test.

The numpy specifications are aircraft.unicycle.apply_limits and unicycle_step
(one exact arc per tick) and UnicycleWorld.failure; the same arithmetic, tick
by tick (not one arc over the interval: that agrees only to 1e-14). Compiled:
six numpy ticks between law steps cost over a hundred microseconds.
"""

import math

import numba
import numpy as np

from controllers.kernels import maximum, minimum, wrap

_EPS = np.finfo(np.float64).eps  # np.sinc's stand-in for 0


@numba.njit(cache=True)
def sinc(x):
    """np.sinc on one number, as numpy computes it."""
    y = np.pi * x
    if y == 0.0:
        y = _EPS
    return math.sin(y) / y


@numba.njit(cache=True)
def clip(x, lo, hi):
    """np.clip on one number: NaN kept."""
    if x != x:
        return x
    x = x if x > lo else lo
    return x if x < hi else hi


@numba.njit(cache=True)
def envelope(u, v, v_min, v_max, turn_max, accel_max, u_applied, v_applied, limited, limit):
    """aircraft.unicycle.apply_limits: the speed into its band, the turn rate within the limit at it."""
    for a in range(u.shape[0]):
        v_lim = clip(v[a], v_min[a], v_max[a])
        lim = minimum(turn_max[a], accel_max[a] / v_lim)
        u_applied[a] = minimum(maximum(u[a], -lim), lim)
        v_applied[a] = v_lim
        limited[a] = abs(u[a]) > lim
        limit[a] = lim


@numba.njit(cache=True)
def ticks(n_ticks, dt_s, u, v, position, theta, speed, turn_rate, limited, limited_ticks):
    """``n_ticks`` of aircraft.unicycle.unicycle_step under the held (u, v); then the
    interval's limited ticks (UnicycleWorld.advance)."""
    for a in range(u.shape[0]):
        half_turn = 0.5 * u[a] * dt_s
        chord = v[a] * dt_s * sinc(half_turn / np.pi)
        x, y, th = position[a, 0], position[a, 1], theta[a]
        for _ in range(n_ticks):
            mid = th + half_turn
            x = x + chord * math.cos(mid)
            y = y + chord * math.sin(mid)
            th = wrap(th + 2.0 * half_turn)
        position[a, 0], position[a, 1], theta[a] = x, y, th
        if n_ticks > 0:
            speed[a], turn_rate[a] = v[a], u[a]
        limited_ticks[a] = n_ticks if limited[a] else 0


@numba.njit(cache=True)
def diverged(position, theta):
    """UnicycleWorld.failure: the first agent with a non-finite position or heading, -1 if none."""
    for a in range(theta.shape[0]):
        if not (np.isfinite(position[a, 0]) and np.isfinite(position[a, 1]) and np.isfinite(theta[a])):
            return a
    return -1


@numba.njit(cache=True)
def step_lengths(position, previous, out):
    """np.linalg.norm(position - previous, axis=1)."""
    for a in range(out.shape[0]):
        dx, dy = position[a, 0] - previous[a, 0], position[a, 1] - previous[a, 1]
        out[a] = math.sqrt(dx * dx + dy * dy)
