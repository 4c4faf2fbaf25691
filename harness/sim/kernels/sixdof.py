"""The 6-DOF world's side of a law step compiled: the divergence test, the envelope, the
interval's limit counters and the inner-loop monitor's sums.

The numpy specifications are :meth:`harness.sim.worlds.SixDofWorld.failure`,
``command`` and ``advance`` and
:meth:`harness.sim.inner_loop.InnerLoopMonitor.observe_interval`; the same
arithmetic, agent by agent, on the arrays those objects hold. Compiled: at ten
aircraft they were some hundred microseconds of numpy call overhead per law
step, a third of what JSBSim itself costs.
"""

import numba
import numpy as np

from controllers.kernels import maximum, minimum


@numba.njit(cache=True)
def diverged(raw, agl, bank, pitch, load_factor, min_agl, max_bank, max_pitch, max_n, min_n):
    """Whether SixDofWorld.failure finds a failure: a non-finite state column, or an
    aircraft below its height above ground, beyond its bank or pitch, outside its load
    factors (Python then names the first, with the numpy test's messages)."""
    for a in range(raw.shape[0]):
        for c in range(raw.shape[1]):
            if not np.isfinite(raw[a, c]):
                return True
        if agl[a] < min_agl[a] or abs(bank[a]) > max_bank[a] or abs(pitch[a]) > max_pitch[a]:
            return True
        if load_factor[a] > max_n[a] or load_factor[a] < min_n[a]:
            return True
    return False


@numba.njit(cache=True)
def envelope(u, v, airspeed, turn_max, accel_max, u_applied, v_applied, clipped, limit):
    """SixDofWorld.command: the turn rate within ``min(u_max, a_max / max(V, 1))`` at the
    airspeed now; the speed as commanded (the autopilot holds it)."""
    for a in range(u.shape[0]):
        lim = minimum(turn_max[a], accel_max[a] / maximum(airspeed[a], 1.0))
        u_applied[a] = minimum(maximum(u[a], -lim), lim)
        clipped[a] = u_applied[a] != u[a]
        v_applied[a] = v[a]
        limit[a] = lim


@numba.njit(cache=True)
def advanced(n_ticks, autopilot_every_ticks, clipped, limited_steps, over_frames, before_steps, before_frames, limited_ticks, over_limit_frames):
    """SixDofWorld.advance's counters after ``n_ticks``: the ticks the envelope or the bank
    limit cut the command (a clipped command counts throughout), the frames above the bank
    limit; ``before_*`` (the counters at the last law step) then take the new ones."""
    for a in range(clipped.shape[0]):
        steps = n_ticks // autopilot_every_ticks if clipped[a] else limited_steps[a] - before_steps[a]
        limited_ticks[a] = steps * autopilot_every_ticks
        over_limit_frames[a] = over_frames[a] - before_frames[a]
        before_steps[a], before_frames[a] = limited_steps[a], over_frames[a]


@numba.njit(cache=True)
def inner_loop_interval(ticks, active, turn_rate, u_cmd, u_applied, speed, v_cmd, altitude, altitude_ref, load_factor, limited_ticks,
                        over_limit_frames, bank_peak, state, over):
    """InnerLoopMonitor.observe_interval but for the bank exceedances' episodes (Python's,
    when ``over`` has an entry or an episode is open). ``state`` (sq, max, samples,
    bank_limited_ticks, ticks, max_load_factor, max_bank_rad); ``over`` receives the frames
    above the bank limit of the active aircraft; returns whether any."""
    sq, largest, samples, bank_limited_ticks, total_ticks, max_load, max_bank = state
    any_over = False
    for a in range(active.shape[0]):
        on = active[a]
        for c in range(4):
            if c == 0:
                e = turn_rate[a] - u_cmd[a]
            elif c == 1:
                e = turn_rate[a] - u_applied[a]
            elif c == 2:
                e = speed[a] - v_cmd[a]
            else:
                e = altitude[a] - altitude_ref[a]
            e = e if on else 0.0
            sq[c, a] += e * e
            largest[c, a] = maximum(largest[c, a], abs(e))
        if on:
            samples[a] += 1
            bank_limited_ticks[a] += limited_ticks[a]
            total_ticks[a] += ticks
            max_load[a] = maximum(max_load[a], load_factor[a])
            max_bank[a] = maximum(max_bank[a], bank_peak[a])
        over[a] = over_limit_frames[a] if on else 0
        any_over = any_over or over[a] != 0
    return any_over


@numba.njit(cache=True)
def bank_episodes(end, ticks, over, peak, episodes, closing):
    """InnerLoopMonitor's bank-limit exceedances over the interval of ``ticks`` ending at
    tick ``end``: an episode opens (or goes on) where ``over`` has frames, and closes where
    it has none. ``episodes`` (open, start tick, end tick, frames, peak); ``closing``
    receives the aircraft whose episode closed (their figures stay in ``episodes`` for
    Python to report); returns their number."""
    is_open, start, stop, frames, largest = episodes
    n_closing = 0
    for a in range(over.shape[0]):
        if over[a] > 0:
            if not is_open[a]:
                is_open[a], start[a], frames[a], largest[a] = True, end - ticks, 0, 0.0
            stop[a] = end
            frames[a] += over[a]
            largest[a] = peak[a] if peak[a] > largest[a] else largest[a]  # Python's max(largest, peak)
        elif is_open[a]:
            is_open[a] = False
            closing[n_closing] = a
            n_closing += 1
    return n_closing
