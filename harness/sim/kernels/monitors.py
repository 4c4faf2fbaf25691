"""The per-agent monitors compiled: AgentMonitor and ApproachLog, updating their arrays in place.

The numpy specifications are the methods of :class:`harness.sim.agents.AgentMonitor`
and :class:`harness.sim.approach.ApproachLog`; these kernels write the same
arrays those objects hold, so the summary reads what either path computed.
Compiled: each was tens of microseconds of numpy call overhead per law step.
"""

import numba

from controllers.kernels import maximum, minimum

AT_VMIN_MPS = 1e-9  # harness.sim.approach.AT_VMIN_MPS (checked equal by the tests)


@numba.njit(cache=True)
def flush_blocked(ending, streak, blocked_steps, hold_steps):
    """AgentMonitor._flush for the agents where ``ending``."""
    for a in range(streak.shape[0]):
        if ending[a]:
            if streak[a] >= max(hold_steps, 1):
                blocked_steps[a] += streak[a]
            streak[a] = 0


@numba.njit(cache=True)
def arrived(tick, newly, arrival_tick, streak, blocked_steps, hold_steps):
    """AgentMonitor.arrived."""
    for a in range(newly.shape[0]):
        if newly[a]:
            arrival_tick[a] = tick
    flush_blocked(newly, streak, blocked_steps, hold_steps)


@numba.njit(cache=True)
def observe_law(active, u, w_max, heading_error, edge, rule, state):
    """AgentMonitor.observe_law: the blocked test and command reversals.

    ``rule`` (w_min, heading error min, turn rate max, hold steps); ``state``
    (max_avoidance_weight, streak, blocked_steps, swing_min, direction, extreme,
    reversals, edge_reversals)."""
    w_min, err_min, u_max, hold_steps = rule
    max_w, streak, blocked_steps, swing_min, direction, extreme, reversals, edge_reversals = state
    for a in range(u.shape[0]):
        max_w[a] = maximum(max_w[a], w_max[a] if active[a] else 0.0)
        blocked = active[a] and (w_max[a] >= w_min) and (abs(heading_error[a]) >= err_min) and (abs(u[a]) <= u_max)
        if not blocked:
            if streak[a] >= max(hold_steps, 1):
                blocked_steps[a] += streak[a]
            streak[a] = 0
        else:
            streak[a] = streak[a] + 1
        # _count_reversals
        d = direction[a]
        ext = u[a] if extreme[a] != extreme[a] else extreme[a]
        if d > 0:
            ext = maximum(ext, u[a])
        elif d < 0:
            ext = minimum(ext, u[a])
        down, up = ext - u[a] >= swing_min[a], u[a] - ext >= swing_min[a]
        turned = (d > 0 and down) or (d < 0 and up)
        moved = turned or (d == 0 and (down or up))
        if active[a] and turned:
            reversals[a] += 1
            if edge[a]:
                edge_reversals[a] += 1
        if active[a] and moved:
            direction[a] = -1 if down else 1
        if active[a]:
            extreme[a] = u[a] if moved else ext


@numba.njit(cache=True)
def observe_interval(active, step_m, turn_rate, limited_ticks, limit, state):
    """AgentMonitor.observe_interval; ``state`` (path_length_m, max_turn_rate_rad_s,
    limited_ticks, limit_low_rad_s, limit_high_rad_s)."""
    path, max_rate, limited, low, high = state
    for a in range(active.shape[0]):
        on = active[a]
        path[a] += step_m[a] if on else 0.0
        max_rate[a] = maximum(max_rate[a], abs(turn_rate[a]) if on else 0.0)
        limited[a] += limited_ticks[a] if on else 0
        if on:
            low[a] = minimum(low[a], limit[a])
            high[a] = maximum(high[a], limit[a])


@numba.njit(cache=True)
def approach_interval(ticks, turn_rate, u_applied, v_cmd, limited_ticks, v_min, total, before):
    """ApproachLog.observe_interval: ``before`` takes ``total``, ``total`` the interval's sums."""
    for a in range(total.shape[0]):
        realisable = u_applied[a]
        lag = abs(turn_rate[a] - realisable)
        at_vmin = 1 if v_cmd[a] <= v_min[a] + AT_VMIN_MPS else 0
        for c in range(5):
            before[a, c] = total[a, c]
        total[a, 0] += float(ticks)
        total[a, 1] += float(limited_ticks[a])
        total[a, 2] += lag * ticks
        total[a, 3] += abs(realisable) * ticks
        total[a, 4] += float(at_vmin * ticks)
