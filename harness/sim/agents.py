"""Per-agent metrics: arrival, path, turn rates and limiting, blocked time, command reversals."""

import math

import numpy as np


class AgentMonitor:
    """Observed at every law step, before arrival only.

    Its arrays are updated in place, by these methods (the numpy specification) or by
    the compiled kernels of :mod:`harness.sim.kernels.monitors` (``compiled=True``, and
    the compiled loop): the summary reads the same objects either way."""

    def __init__(self, n: int, law_rate_hz: int, blocked_rule, reversal_min_rad_s, compiled: bool = False):
        """``reversal_min_rad_s``: how large a turn command must be, each way, for a change of its
        sign to count as a reversal (see README, *Chattering*)."""
        self.compiled = compiled
        self.law_rate_hz = law_rate_hz
        self.arrival_tick = np.full(n, -1, dtype=np.int64)
        self.path_length_m = np.zeros(n)
        self.max_turn_rate_rad_s = np.zeros(n)
        self.limited_ticks = np.zeros(n, dtype=np.int64)
        self.limit_low_rad_s = np.full(n, np.inf)  # the turn-rate limit applied, lowest and highest
        self.limit_high_rad_s = np.zeros(n)
        self._w_min = blocked_rule.weight_min
        self._err_min = math.radians(blocked_rule.heading_error_min_deg)
        self._u_max = math.radians(blocked_rule.turn_rate_max_dps)
        self._hold_steps = math.ceil(blocked_rule.hold_s * law_rate_hz - 1e-9)
        self._streak = np.zeros(n, dtype=np.int64)
        self.blocked_steps = np.zeros(n, dtype=np.int64)
        self.max_avoidance_weight = np.zeros(n)
        # command reversals: turning points of the turn command, each after a swing of at least the threshold
        self._swing_min = np.array(np.broadcast_to(np.asarray(reversal_min_rad_s, dtype=float), (n,)))
        self._direction = np.zeros(n, dtype=np.int8)  # +1 rising, -1 falling, 0 not yet known
        self._extreme = np.full(n, np.nan)  # the command's extreme since the last turning point
        self.reversals = np.zeros(n, dtype=np.int64)
        self.edge_reversals = np.zeros(n, dtype=np.int64)  # with a target in the field of view's tapered rim

    @property
    def rule(self) -> tuple:
        """The blocked test's thresholds, as the kernels read them."""
        return (float(self._w_min), float(self._err_min), float(self._u_max), int(self._hold_steps))

    @property
    def law_state(self) -> tuple:
        """The arrays :meth:`observe_law` updates, as the kernels read them."""
        return (self.max_avoidance_weight, self._streak, self.blocked_steps, self._swing_min, self._direction, self._extreme,
                self.reversals, self.edge_reversals)

    @property
    def interval_state(self) -> tuple:
        """The arrays :meth:`observe_interval` updates, as the kernels read them."""
        return (self.path_length_m, self.max_turn_rate_rad_s, self.limited_ticks, self.limit_low_rad_s, self.limit_high_rad_s)

    def arrived(self, tick: int, newly: np.ndarray):
        self.arrival_tick[newly] = tick
        self._flush(newly)

    def observe_law(self, active, command):
        """At each law step: the blocked test (see README, *Blocked*) and command reversals."""
        w_max, u = command.w_max, command.u_rad_s
        heading_error = command.heading_error_rad
        if self.compiled:
            from harness.sim.kernels.monitors import observe_law

            observe_law(active, u, w_max, heading_error, command.fov_edge, self.rule, self.law_state)
            return
        np.maximum(self.max_avoidance_weight, np.where(active, w_max, 0.0), out=self.max_avoidance_weight)
        blocked = active & (w_max >= self._w_min) & (np.abs(heading_error) >= self._err_min) & (np.abs(u) <= self._u_max)
        self._flush(~blocked)
        self._streak[:] = np.where(blocked, self._streak + 1, 0)
        self._count_reversals(active, u, command.fov_edge)

    def _count_reversals(self, active, u, edge):
        """A reversal is a turning point of the law's turn command: it rose (or fell) and then
        fell (or rose) back by at least the swing threshold. Hysteresis keeps the small
        wiggles of route-keeping out of the count."""
        d, ext = self._direction, np.where(np.isnan(self._extreme), u, self._extreme)
        ext = np.where(d > 0, np.maximum(ext, u), np.where(d < 0, np.minimum(ext, u), ext))
        down, up = ext - u >= self._swing_min, u - ext >= self._swing_min
        turned = ((d > 0) & down) | ((d < 0) & up)
        moved = turned | ((d == 0) & (down | up))
        self.reversals += active & turned
        self.edge_reversals += active & turned & edge
        self._direction[:] = np.where(active & moved, np.where(down, -1, 1), d)
        self._extreme[:] = np.where(active, np.where(moved, u, ext), self._extreme)

    def _flush(self, ending):
        long_enough = ending & (self._streak >= max(self._hold_steps, 1))
        self.blocked_steps += np.where(long_enough, self._streak, 0)
        self._streak[:] = np.where(ending, 0, self._streak)

    def observe_interval(self, interval):
        """The motion since the last sample (a :class:`harness.sim.loop.Interval`)."""
        active = interval.active
        if self.compiled:
            from harness.sim.kernels.monitors import observe_interval

            observe_interval(active, interval.step_m, interval.obs.turn_rate_rad_s, interval.limited_ticks,
                             interval.turn_rate_limit_rad_s, self.interval_state)
            return
        self.path_length_m += np.where(active, interval.step_m, 0.0)
        np.maximum(self.max_turn_rate_rad_s, np.where(active, np.abs(interval.obs.turn_rate_rad_s), 0.0), out=self.max_turn_rate_rad_s)
        self.limited_ticks += np.where(active, interval.limited_ticks, 0)
        limit = interval.turn_rate_limit_rad_s
        self.limit_low_rad_s[:] = np.where(active, np.minimum(self.limit_low_rad_s, limit), self.limit_low_rad_s)
        self.limit_high_rad_s[:] = np.where(active, np.maximum(self.limit_high_rad_s, limit), self.limit_high_rad_s)

    def finish(self):
        self._flush(np.ones_like(self._streak, dtype=bool))

    @property
    def blocked_s(self):
        return self.blocked_steps / self.law_rate_hz
