"""Separation and per-agent metrics, observed tick by tick.

Separation is observed at every law step, as the closest approach of the
straight-line relative motion between consecutive samples; for agents
turning at rate u the true path departs from that chord by at most
``v dt^2 |u| / 8`` (2.5e-4 m for a 1 m/s agent turning at 0.8 rad/s with a
20 Hz law), far below any margin of interest.
"""

import math

import numba
import numpy as np

from harness.neighbours import pair_index


class SeparationMonitor:
    """Per-pair minimum distance, time of closest approach and intrusion intervals."""

    def __init__(self, ids, radius_m: np.ndarray, dt_s: float, approach_m: float = 0.0, approach_log=None):
        """``approach_m``: the surface distance (Ra) from which an approach is diagnosed;
        ``approach_log`` (an :class:`ApproachLog`) explains each intrusion that starts."""
        self.ids = tuple(ids)
        self.approach_m = approach_m
        self.approach_log = approach_log
        self.n = len(self.ids)
        self.radius_m = radius_m
        self.dt_s = dt_s
        n_pairs = self.n * (self.n - 1) // 2
        self.min_distance_m = np.full(n_pairs, np.inf)
        self.min_distance_3d_m = np.full(n_pairs, np.inf)
        self.min_tick = np.full(n_pairs, -1.0)  # fractional: closest approach between samples
        self._intruding = np.zeros(n_pairs, dtype=bool)
        self._start_tick = np.zeros(n_pairs, dtype=np.int64)
        self._episode_min_m = np.full(n_pairs, np.inf)
        self._approach_tick = np.full(n_pairs, -1)  # since when the pair is within approach_m
        self._diagnosis: dict[int, dict] = {}
        # the kernel's outputs: distances, entering and started (positions in the observed
        # pairs), ended (pair numbers)
        self._no_3d = np.zeros((self.n, 3))  # the kernel's 3-D argument where there is none (unicycles)
        self._buffers = (np.empty(n_pairs), np.empty(n_pairs, dtype=np.int64), np.empty(n_pairs, dtype=np.int64), np.empty(n_pairs, dtype=np.int64))
        self.intrusions: list[dict] = []
        self.events: list[tuple] = []  # (tick, "start" | "end", (id_a, id_b), distance_m), drained by a recorder  # closed episodes, in the order they ended
        self._last_tick = 0

    def observe(self, tick: int, ticks_since: int, i, j, q_prev, q, q3_prev=None, q3=None):
        """Pairs (i, j) between the previous sample and this one, ``ticks_since`` ticks apart.

        Between samples each agent is taken to move on a straight line, and
        the closest approach of that relative motion counts (so nothing is
        missed between samples); horizontal distance decides margins and
        intrusions (the law is 2-D), 3-D distance is reported beside it.
        """
        k = pair_index(i, j, self.n)
        has_3d = q3 is not None  # reported only: sampled, not interpolated
        if not has_3d:
            q3 = self._no_3d
        buf = self._buffers
        if k.shape[0] > buf[0].shape[0]:  # the kernel writes unchecked: never more pairs than there are
            raise ValueError(f"{k.shape[0]} pairs observed among {self.n} agents: pairs must be distinct")
        n_entering, n_started, n_ended = _observe_pairs(
            tick, ticks_since, k, i, j, q_prev, q, q3, has_3d, self.radius_m, float(self.approach_m),
            self.min_distance_m, self.min_distance_3d_m, self.min_tick, self._approach_tick,
            self._intruding, self._start_tick, self._episode_min_m, *buf,
        )
        distance_m, entering, started, ended = buf[0], buf[1][:n_entering], buf[2][:n_started], buf[3][:n_ended]
        # the rare events, in Python: approaches, intrusions starting and ending
        if self.approach_log is not None:
            for e in entering:
                self.approach_log.begin(int(k[e]), int(i[e]), int(j[e]))
        for e in started:
            p = int(k[e])
            if self.approach_log is not None:
                self._diagnosis[p] = self.approach_log.diagnose(p, int(i[e]), int(j[e]), int(self._approach_tick[p]))
            self.events.append((tick, "start", (self.ids[i[e]], self.ids[j[e]]), float(distance_m[e])))
        for p in ended:
            self._close(int(p), tick, open_at_end=False)
        self._last_tick = tick

    def _close(self, p: int, end_tick: int, open_at_end: bool):
        i, j = _pair_of(p, self.n)
        if not open_at_end:
            self.events.append((end_tick, "end", (self.ids[i], self.ids[j]), float(self._episode_min_m[p])))
        self.intrusions.append(
            {
                "pair": [self.ids[i], self.ids[j]],
                "start_s": int(self._start_tick[p]) * self.dt_s,
                "end_s": end_tick * self.dt_s,
                "open_at_end": open_at_end,
                "min_distance_m": float(self._episode_min_m[p]),
                "max_depth_m": float(self.radius_m[i] + self.radius_m[j] - self._episode_min_m[p]),
                **({"diagnosis": self._diagnosis.pop(p)} if p in self._diagnosis else {}),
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
                    "time_of_closest_approach_s": float(self.min_tick[p]) * self.dt_s,
                    "min_margin_m": d - float(self.radius_m[i] + self.radius_m[j]),
                    **({"min_distance_3d_m": float(self.min_distance_3d_m[p])} if np.isfinite(self.min_distance_3d_m[p]) else {}),
                    "intrusions": [
                        {k: v for k, v in e.items() if k != "pair"} for e in self.intrusions if e["pair"] == name
                    ],
                }
            )
        records.sort(key=lambda r: (r["min_margin_m"], r["pair"]))
        return records


@numba.njit(cache=True)
def _observe_pairs(tick, ticks_since, k, i, j, q_prev, q, q3, has_3d, radius, approach_m,
                   min_distance, min_distance_3d, min_tick, approach_tick, intruding, start_tick, episode_min,
                   distance, entering, started, ended):
    """One sample of :meth:`SeparationMonitor.observe`, compiled: numpy's per-call
    overhead on a few hundred pairs cost more than the arithmetic.

    Updates the per-pair arrays in place (all indexed by pair number), writes
    the horizontal distances, the positions in (i, j) of the pairs entering
    approach range and of those starting an intrusion, and the pair numbers
    of the intrusions that ended, and returns the three counts. It returns no
    array, so it never calls back into Python, where a signal could interrupt
    it half done."""
    n_entering = n_started = n_ended = 0
    near = np.zeros(min_distance.shape[0], dtype=np.bool_)
    now = np.zeros(min_distance.shape[0], dtype=np.bool_)
    for e in range(k.shape[0]):
        a, b, p = i[e], j[e], k[e]
        # closest approach of the relative motion between the two samples
        rx0, ry0 = q_prev[b, 0] - q_prev[a, 0], q_prev[b, 1] - q_prev[a, 1]
        mx, my = (q[b, 0] - q[a, 0]) - rx0, (q[b, 1] - q[a, 1]) - ry0
        s = -(rx0 * mx + ry0 * my) / max(mx * mx + my * my, 1e-300)
        s = min(max(s, 0.0), 1.0)
        cx, cy = rx0 + s * mx, ry0 + s * my
        d = np.sqrt(cx * cx + cy * cy)
        distance[e] = d
        if d < min_distance[p]:
            min_distance[p] = d
            min_tick[p] = tick - ticks_since + s * ticks_since
        if has_3d:
            dx, dy, dz = q3[b, 0] - q3[a, 0], q3[b, 1] - q3[a, 1], q3[b, 2] - q3[a, 2]
            min_distance_3d[p] = min(min_distance_3d[p], np.sqrt(dx * dx + dy * dy + dz * dz))
        contact = radius[a] + radius[b]
        if d - contact <= approach_m:
            near[p] = True
            if approach_tick[p] < 0:
                entering[n_entering] = e
                n_entering += 1
                approach_tick[p] = tick - ticks_since
        if d < contact:
            now[p] = True
            if not intruding[p]:
                started[n_started] = e
                n_started += 1
                start_tick[p] = tick
                episode_min[p] = np.inf
            episode_min[p] = min(episode_min[p], d)
    for p in range(min_distance.shape[0]):
        if not near[p]:
            approach_tick[p] = -1
        if intruding[p] and not now[p]:
            ended[n_ended] = p
            n_ended += 1
        intruding[p] = now[p]
    return n_entering, n_started, n_ended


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

    def observe_motion(self, active, step_m, u_achieved_rad_s, limited_ticks):
        """The motion since the last sample; ``limited_ticks``: ticks the turn-rate limit bit."""
        self.path_length_m += np.where(active, step_m, 0.0)
        self.max_turn_rate_rad_s = np.maximum(self.max_turn_rate_rad_s, np.where(active, np.abs(u_achieved_rad_s), 0.0))
        self.limited_ticks += np.where(active, limited_ticks, 0)

    def finish(self):
        self._flush(np.ones_like(self._streak, dtype=bool))

    @property
    def blocked_s(self):
        return self.blocked_steps * self.law_dt_s


class InnerLoopMonitor:
    """How well the 6-DOF aircraft realised the law's commands, per aircraft, before arrival."""

    def __init__(self, n: int):
        self.samples = np.zeros(n, dtype=np.int64)
        kinds = ("turn", "realisable_turn", "speed", "altitude")
        self.sq = {k: np.zeros(n) for k in kinds}
        self.max = {k: np.zeros(n) for k in kinds}
        self._last_tick = 0
        self.bank_limited_ticks = np.zeros(n, dtype=np.int64)
        self.ticks = np.zeros(n, dtype=np.int64)
        self.max_load_factor = np.full(n, -np.inf)
        self.max_bank_rad = np.zeros(n)

    def observe(self, active, u_cmd, v_cmd, obs, world):
        """At a law step: the achieved state against the command held since the last one."""
        limit = world.turn_rate_limit(obs)  # the bank limit alone, at the current speed
        errors = {
            "turn": obs.turn_rate_rad_s - u_cmd,
            "realisable_turn": obs.turn_rate_rad_s - np.minimum(np.maximum(u_cmd, -limit), limit),
            "speed": obs.speed_mps - v_cmd,
            "altitude": obs.altitude_m - world.altitude_ref_m,
        }
        for key, e in errors.items():
            e = np.where(active, e, 0.0)
            self.sq[key] += e * e
            self.max[key] = np.maximum(self.max[key], np.abs(e))
        self.samples += active
        self.bank_limited_ticks += np.where(active, world.limited_ticks, 0)
        self.ticks += np.where(active, obs.tick - self._last_tick, 0)
        self._last_tick = obs.tick
        self.max_load_factor = np.where(active, np.maximum(self.max_load_factor, obs.load_factor), self.max_load_factor)
        self.max_bank_rad = np.where(active, np.maximum(self.max_bank_rad, np.abs(obs.bank_rad)), self.max_bank_rad)

    def records(self) -> list[dict]:
        n = np.maximum(self.samples, 1)
        rms = {k: np.sqrt(v / n) for k, v in self.sq.items()}
        out = []
        for a in range(len(self.samples)):
            out.append(
                {
                    "turn_rate_error_rms_rad_s": float(rms["turn"][a]),
                    "turn_rate_error_max_rad_s": float(self.max["turn"][a]),
                    "realisable_turn_rate_error_rms_rad_s": float(rms["realisable_turn"][a]),
                    "realisable_turn_rate_error_max_rad_s": float(self.max["realisable_turn"][a]),
                    "speed_error_rms_mps": float(rms["speed"][a]),
                    "speed_error_max_mps": float(self.max["speed"][a]),
                    "bank_limited_fraction": float(self.bank_limited_ticks[a] / max(self.ticks[a], 1)),
                    "max_bank_rad": float(self.max_bank_rad[a]),
                    "altitude_deviation_rms_m": float(rms["altitude"][a]),
                    "altitude_deviation_max_m": float(self.max["altitude"][a]),
                    "max_load_factor": float(self.max_load_factor[a]) if np.isfinite(self.max_load_factor[a]) else None,
                }
            )
        return out


class ApproachLog:
    """Per-agent running sums at every law step, to explain an intrusion.

    When a pair intrudes, the stretch from the moment its surface distance
    fell below Ra (the avoidance-only zone) to the intrusion is examined for
    both agents: the fraction of time the turn-rate or bank limit cut the
    command, how far the achieved turn rate lagged a realisable command, and
    the fraction of time the law already held minimum speed. The cause named
    is the first that holds of: ``turn-rate limit`` (limited >= 50 % of the
    approach), ``inner-loop lag`` (mean realisable turn-rate error >= 25 % of
    the mean realisable command), ``speed band`` (at Vmin >= 50 %), else
    ``law`` (the law itself let them close).
    """

    LIMITED, LAG, SPEED = 0.5, 0.25, 0.5

    def __init__(self, n: int, limit_name: str, dt_s: float):
        self.limit_name = limit_name
        self.dt_s = dt_s
        # running sums per agent: ticks, limited ticks, |lag| x ticks, |realisable cmd| x ticks, at-Vmin ticks
        self.total = np.zeros((n, 5))
        self.before = self.total.copy()  # the sums as of the previous sample
        self._start: dict[int, np.ndarray] = {}  # pair index -> both agents' sums when its approach began

    def add(self, ticks, limited_ticks, lag_abs, cmd_abs, at_vmin):
        """The interval since the last sample, ``ticks`` long."""
        self.before = self.total
        self.total = self.total + np.stack((np.full(len(limited_ticks), ticks), limited_ticks, lag_abs * ticks, cmd_abs * ticks, at_vmin * ticks), axis=1)

    def begin(self, p: int, i: int, j: int):
        """Pair ``p`` came within Ra during the last interval: its approach starts at the previous sample."""
        self._start[p] = self.before[[i, j]].copy()

    def diagnose(self, p: int, i: int, j: int, since_tick: int) -> dict:
        window = self.total[[i, j]] - self._start.get(p, self.before[[i, j]])
        out = {"approach_start_s": None if since_tick < 0 else since_tick * self.dt_s, "agents": []}
        cause = "law"
        for row in window:
            ticks, limited, lag, cmd, vmin = row
            ticks = max(ticks, 1.0)
            rec = {"limited_fraction": limited / ticks, "lag_ratio": lag / cmd if cmd > 0 else 0.0, "at_vmin_fraction": vmin / ticks}
            out["agents"].append(rec)
        agents = out["agents"]
        if any(r["limited_fraction"] >= self.LIMITED for r in agents):
            cause = self.limit_name
        elif any(r["lag_ratio"] >= self.LAG for r in agents):
            cause = "inner-loop lag"
        elif any(r["at_vmin_fraction"] >= self.SPEED for r in agents):
            cause = "speed band"
        out["cause"] = cause
        return out
