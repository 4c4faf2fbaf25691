"""Separation and per-agent metrics, observed tick by tick.

Separation is sampled at every tick (the base rate); with relative speed
``v_rel`` the sampled minimum overestimates the true one by at most
``(v_rel dt)^2 / (8 d)``, e.g. 3.5e-5 m for two 1 m/s agents 1 m apart at
120 Hz, far below any margin of interest.
"""

import math

import numpy as np

from harness.neighbours import pair_index


class SeparationMonitor:
    """Per-pair minimum distance, time of closest approach and intrusion intervals."""

    def __init__(self, ids, radius_m: np.ndarray, dt_s: float):
        self.ids = tuple(ids)
        self.n = len(self.ids)
        self.radius_m = radius_m
        self.dt_s = dt_s
        n_pairs = self.n * (self.n - 1) // 2
        self.min_distance_m = np.full(n_pairs, np.inf)
        self.min_tick = np.full(n_pairs, -1)
        self._intruding = np.zeros(n_pairs, dtype=bool)
        self._start_tick = np.zeros(n_pairs, dtype=np.int64)
        self._episode_min_m = np.full(n_pairs, np.inf)
        self.intrusions: list[dict] = []  # closed episodes, in the order they ended
        self._last_tick = 0

    def observe(self, tick: int, i, j, distance_m):
        k = pair_index(i, j, self.n)
        closer = distance_m < self.min_distance_m[k]
        self.min_distance_m[k[closer]] = distance_m[closer]
        self.min_tick[k[closer]] = tick

        inside = distance_m < self.radius_m[i] + self.radius_m[j]
        now = np.zeros_like(self._intruding)
        now[k[inside]] = True
        started = np.flatnonzero(now & ~self._intruding)
        self._start_tick[started] = tick
        self._episode_min_m[started] = np.inf
        ki = k[inside]
        self._episode_min_m[ki] = np.minimum(self._episode_min_m[ki], distance_m[inside])
        for p in np.flatnonzero(self._intruding & ~now):
            self._close(p, tick, open_at_end=False)
        self._intruding = now
        self._last_tick = tick

    def _close(self, p: int, end_tick: int, open_at_end: bool):
        i, j = _pair_of(p, self.n)
        self.intrusions.append(
            {
                "pair": [self.ids[i], self.ids[j]],
                "start_s": int(self._start_tick[p]) * self.dt_s,
                "end_s": end_tick * self.dt_s,
                "open_at_end": open_at_end,
                "min_distance_m": float(self._episode_min_m[p]),
                "max_depth_m": float(self.radius_m[i] + self.radius_m[j] - self._episode_min_m[p]),
            }
        )

    def finish(self):
        """Close episodes still open when the run ends (end_s is then the last sample)."""
        for p in np.flatnonzero(self._intruding):
            self._close(p, self._last_tick, open_at_end=True)
        self._intruding[:] = False

    def pair_records(self) -> list[dict]:
        """One record per pair that was ever observed, closest first."""
        records = []
        for p in np.flatnonzero(np.isfinite(self.min_distance_m)):
            i, j = _pair_of(p, self.n)
            name = [self.ids[i], self.ids[j]]
            d = float(self.min_distance_m[p])
            records.append(
                {
                    "pair": name,
                    "min_distance_m": d,
                    "time_of_closest_approach_s": int(self.min_tick[p]) * self.dt_s,
                    "min_margin_m": d - float(self.radius_m[i] + self.radius_m[j]),
                    "intrusions": [
                        {k: v for k, v in e.items() if k != "pair"} for e in self.intrusions if e["pair"] == name
                    ],
                }
            )
        records.sort(key=lambda r: (r["min_margin_m"], r["pair"]))
        return records


def _pair_of(p: int, n: int):
    """Inverse of pair_index for one pair."""
    i = 0
    while p >= n - 1 - i:
        p -= n - 1 - i
        i += 1
    return i, i + 1 + int(p)


class AgentMonitor:
    """Arrival, path length, turn rates, turn-rate limiting and blocked time per agent."""

    def __init__(self, n: int, dt_s: float, law_dt_s: float, blocked_rule):
        self.dt_s = dt_s
        self.law_dt_s = law_dt_s
        self.arrival_tick = np.full(n, -1)
        self.path_length_m = np.zeros(n)
        self.max_turn_rate_rad_s = np.zeros(n)
        self.limited_ticks = np.zeros(n, dtype=np.int64)
        self.rule = blocked_rule
        self._w_min = blocked_rule.weight_min
        self._err_min = math.radians(blocked_rule.heading_error_min_deg)
        self._u_max = math.radians(blocked_rule.turn_rate_max_dps)
        self._hold_steps = math.ceil(blocked_rule.hold_s / law_dt_s - 1e-9)
        self._streak = np.zeros(n, dtype=np.int64)
        self.blocked_steps = np.zeros(n, dtype=np.int64)
        self.max_avoidance_weight = np.zeros(n)

    def arrived(self, tick: int, newly: np.ndarray):
        self.arrival_tick[newly] = tick
        self._flush(newly)

    def observe_law(self, active, heading_error_rad, u_rad_s, w_max):
        """At each law step: the blocked test (see README, *Blocked*)."""
        self.max_avoidance_weight = np.maximum(self.max_avoidance_weight, np.where(active, w_max, 0.0))
        blocked = active & (w_max >= self._w_min) & (np.abs(heading_error_rad) >= self._err_min) & (np.abs(u_rad_s) <= self._u_max)
        self._flush(~blocked)
        self._streak = np.where(blocked, self._streak + 1, 0)

    def _flush(self, ending):
        long_enough = ending & (self._streak >= max(self._hold_steps, 1))
        self.blocked_steps += np.where(long_enough, self._streak, 0)
        self._streak = np.where(ending, 0, self._streak)

    def observe_tick(self, active, step_m, u_applied_rad_s, limited):
        self.path_length_m += np.where(active, step_m, 0.0)
        self.max_turn_rate_rad_s = np.maximum(self.max_turn_rate_rad_s, np.where(active, np.abs(u_applied_rad_s), 0.0))
        self.limited_ticks += active & limited

    def finish(self):
        self._flush(np.ones_like(self._streak, dtype=bool))

    @property
    def blocked_s(self):
        return self.blocked_steps * self.law_dt_s
