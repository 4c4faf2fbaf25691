"""Separation: per-pair minimum distance, closest approach and intrusion episodes.

Separation is observed at every law step, as the closest approach of the
straight-line relative motion between consecutive samples; for agents
turning at rate u the true path departs from that chord by at most
``v dt^2 |u| / 8`` (2.5e-4 m for a 1 m/s agent turning at 0.8 rad/s with a
20 Hz law), far below any margin of interest.
"""

import math

import numba
import numpy as np

from harness.results.summary import Diagnosis, Intrusion, PairRecord
from harness.sim.neighbours import pair_index


class SeparationMonitor:
    """Per-pair minimum distance, time of closest approach and intrusion episodes."""

    def __init__(self, ids, radius_m: np.ndarray, tick_rate_hz: int, approach_m: float = 0.0, approach_log=None):
        """``approach_m``: the surface distance (Ra) from which an approach is diagnosed;
        ``approach_log`` (an :class:`harness.sim.approach.ApproachLog`) explains each intrusion that starts."""
        self.ids = tuple(ids)
        self.approach_m = approach_m
        self.approach_log = approach_log
        self.n = len(self.ids)
        self.radius_m = radius_m
        self.tick_rate_hz = tick_rate_hz
        n_pairs = self.n * (self.n - 1) // 2
        self.min_distance_m = np.full(n_pairs, np.inf)
        self.min_distance_3d_m = np.full(n_pairs, np.inf)
        self.min_tick = np.full(n_pairs, -1.0)  # fractional: closest approach between samples
        self._intruding = np.zeros(n_pairs, dtype=bool)
        self._start_tick = np.zeros(n_pairs, dtype=np.int64)
        self._episode_min_m = np.full(n_pairs, np.inf)
        self._approach_tick = np.full(n_pairs, -1)  # since when the pair is within approach_m
        self._diagnosis: dict[int, Diagnosis] = {}
        # the kernel's outputs: distances, entering and started (positions in the observed
        # pairs), ended (pair numbers)
        self._no_3d = np.zeros((self.n, 3))  # the kernel's 3-D argument where there is none (unicycles)
        self._buffers = (np.empty(n_pairs), np.empty(n_pairs, dtype=np.int64), np.empty(n_pairs, dtype=np.int64), np.empty(n_pairs, dtype=np.int64))
        self.intrusions: list[tuple[tuple[str, str], Intrusion]] = []  # closed episodes, in the order they ended
        self.events: list[tuple] = []  # (tick, "start" | "end", (id_a, id_b), distance_m), drained by a recorder
        self._last_tick = 0

    def _time_s(self, tick) -> float:
        return float(tick) / self.tick_rate_hz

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
        self.handle_events(tick, k, i, j, buf[0], buf[1][:n_entering], buf[2][:n_started], buf[3][:n_ended])

    def handle_events(self, tick: int, k, i, j, distance_m, entering, started, ended):
        """The rare events of one sample, in Python: approaches beginning, intrusions starting
        and ending (``entering``, ``started``: positions in the observed pairs ``k, i, j``;
        ``ended``: pair numbers), as the kernel reported them."""
        if self.approach_log is not None:
            for e in entering:
                self.approach_log.begin(int(k[e]), int(i[e]), int(j[e]))
        for e in started:
            p = int(k[e])
            if self.approach_log is not None:
                since = int(self._approach_tick[p])
                self._diagnosis[p] = self.approach_log.diagnose(p, int(i[e]), int(j[e]), None if since < 0 else self._time_s(since))
            self.events.append((tick, "start", (self.ids[i[e]], self.ids[j[e]]), float(distance_m[e])))
        for p in ended:
            self._close(int(p), tick, open_at_end=False)
        self._last_tick = tick

    def _close(self, p: int, end_tick: int, open_at_end: bool):
        i, j = pair_of(p, self.n)
        if not open_at_end:
            self.events.append((end_tick, "end", (self.ids[i], self.ids[j]), float(self._episode_min_m[p])))
        episode = Intrusion(
            start_s=self._time_s(self._start_tick[p]),
            end_s=self._time_s(end_tick),
            open_at_end=open_at_end,
            min_distance_m=float(self._episode_min_m[p]),
            max_depth_m=float(self.radius_m[i] + self.radius_m[j] - self._episode_min_m[p]),
            diagnosis=self._diagnosis.pop(p, None),
        )
        self.intrusions.append(((self.ids[i], self.ids[j]), episode))

    def finish(self):
        """Close episodes still open when the run ends (end_s is then the last sample)."""
        for p in np.flatnonzero(self._intruding):
            self._close(p, self._last_tick, open_at_end=True)
        self._intruding[:] = False

    def pair_records(self) -> list[PairRecord]:
        """One record per pair that was ever observed, smallest margin first."""
        episodes: dict[tuple[str, str], list[Intrusion]] = {}
        for pair, episode in self.intrusions:
            episodes.setdefault(pair, []).append(episode)
        records = []
        for p in np.flatnonzero(np.isfinite(self.min_distance_m)):
            i, j = pair_of(p, self.n)
            name = (self.ids[i], self.ids[j])
            d = float(self.min_distance_m[p])
            d3 = float(self.min_distance_3d_m[p])
            records.append(PairRecord(
                pair=name,
                min_distance_m=d,
                time_of_closest_approach_s=self._time_s(self.min_tick[p]),
                min_margin_m=d - float(self.radius_m[i] + self.radius_m[j]),
                intrusions=tuple(episodes.get(name, ())),
                min_distance_3d_m=d3 if np.isfinite(d3) else None,
            ))
        records.sort(key=lambda r: (r.min_margin_m, r.pair))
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


def pair_of(p: int, n: int):
    """Inverse of :func:`harness.sim.neighbours.pair_index`: the agents (i, j) of pair ``p``.

    Row i of the upper triangle starts at ``i n - i (i + 1) / 2``; the row is
    found from the quadratic's root in integers (exact for any fleet size)."""
    p = int(p)
    m = n * (n - 1) // 2 - 1 - p  # the pair's position counted from the end
    row_from_end = (math.isqrt(8 * m + 1) - 1) // 2
    i = n - 2 - row_from_end
    return i, p - (i * n - i * (i + 1) // 2) + i + 1
