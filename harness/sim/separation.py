"""Separation: per-pair minimum distance, closest approach and intrusion episodes.

Separation is observed at every law step, as the closest approach of the
straight-line relative motion between consecutive samples; for agents
turning at rate u the true path departs from that chord by at most
``v dt^2 |u| / 8`` (2.5e-4 m for a 1 m/s agent turning at 0.8 rad/s with a
20 Hz law), far below any margin of interest.

Each agent is a vertical cylinder, radius r_i and half-height h_i, about its
position and altitude. A pair is in loss of separation when, at that closest
approach, its horizontal distance is below r_i + r_j and its vertical
distance |dz| (interpolated linearly between the samples, as the positions
are) below h_i + h_j. Its margin is the horizontal one, ``d - (r_i + r_j)``,
while the cylinders overlap vertically, and ``max(d - (r_i + r_j), |dz| - (h_i +
h_j))`` when they do not: negative exactly inside. So agents at one altitude
(|dz| < h_i + h_j throughout) have the 2-D margins and intrusions, bit for bit.

Small fleets (up to :data:`DENSE_MONITOR_MAX_AGENTS`) keep each pair's state
in arrays indexed by pair number and sweep them all each sample. Larger ones
keep state only for the pairs ever observed (a slot table: a compiled hash
map from pair number to slot, doubled as it fills) and sweep the pairs
observed at this sample plus those near or intruding at the last, so a pair
that leaves the candidate set ends its approach or intrusion exactly as in
the dense arrays. Memory: 81 bytes of state per slot plus two 8-byte hash
buckets; room is made before each sample for all its pairs to be new, so the
slots number at most twice the pairs ever observed plus one sample's.
"""

import math

import numba
import numpy as np

from harness.results.summary import Diagnosis, Intrusion, PairRecord
from harness.sim.neighbours import DENSE_MAX_AGENTS, pair_index

# Up to this many agents, every pair's state is kept (N (N - 1) / 2 entries per array).
DENSE_MONITOR_MAX_AGENTS = DENSE_MAX_AGENTS
FIRST_SLOTS = 1024  # slots of a sparse monitor before its first doubling (about 80 kB: a few steps' pairs of a 65-agent fleet)


class SeparationMonitor:
    """Per-pair minimum distance, time of closest approach and intrusion episodes."""

    def __init__(self, ids, radius_m: np.ndarray, tick_rate_hz: int, approach_m: float = 0.0, approach_log=None, dense: bool | None = None,
                 half_height_m: np.ndarray | None = None):
        """``approach_m``: the surface distance (Ra) from which an approach is diagnosed;
        ``approach_log`` (an :class:`harness.sim.approach.ApproachLog`) explains each intrusion that starts;
        ``dense``: keep every pair's state (default: for fleets up to :data:`DENSE_MONITOR_MAX_AGENTS`);
        ``half_height_m``: the protected cylinders' half-heights (default infinite: the 2-D test)."""
        self.ids = tuple(ids)
        self.approach_m = approach_m
        self.approach_log = approach_log
        self.n = len(self.ids)
        self.radius_m = radius_m
        self.half_height_m = np.full(self.n, np.inf) if half_height_m is None else np.ascontiguousarray(half_height_m, dtype=float)
        self.tick_rate_hz = tick_rate_hz
        self.dense = self.n <= DENSE_MONITOR_MAX_AGENTS if dense is None else dense
        self._n_pairs = n_pairs = self.n * (self.n - 1) // 2
        # per-pair state, by pair number (dense) or by slot (sparse)
        self._allocate_slots(n_pairs if self.dense else FIRST_SLOTS)
        self._diagnosis: dict[int, Diagnosis] = {}
        # the kernel's outputs: distances, entering and started (positions in the observed
        # pairs), ended (pair numbers)
        self._no_3d = np.zeros((self.n, 3))  # the kernel's 3-D argument where there is none (unicycles)
        self._buffers = self._output_buffers(n_pairs if self.dense else FIRST_SLOTS)
        if not self.dense:
            self._n_slots = 0
            self._slot_key = np.full(FIRST_SLOTS, -1, dtype=np.int64)  # each slot's pair number
            self._table = np.full(2 * FIRST_SLOTS, -1, dtype=np.int64)  # hash buckets: a slot or -1
            self._seen = np.full(FIRST_SLOTS, -1, dtype=np.int64)  # the sample that last observed the slot
            self._samples = 0
            # slots near or intruding at the last sample, and room for this sample's
            self._watch = (np.empty(FIRST_SLOTS, dtype=np.int64), np.empty(FIRST_SLOTS, dtype=np.int64))
            self._n_watch = 0
            # the last sample's pairs and their slots (by pair number), and room for this sample's:
            # most pairs persist, and a merge of two sorted lists finds their slots without hashing
            self._last = tuple(np.empty((FIRST_SLOTS, 2), dtype=np.int64) for _ in range(2))
            self._n_last = 0
        self.intrusions: list[tuple[tuple[str, str], Intrusion]] = []  # closed episodes, in the order they ended
        self.events: list[tuple] = []  # (tick, "start" | "end", (id_a, id_b), distance_m), drained by a recorder
        self._last_tick = 0
        self.observed = False  # whether any sample was observed (every path reports each through handle_events)

    def _allocate_slots(self, size: int):
        self.min_distance_m = np.full(size, np.inf)
        self.min_distance_3d_m = np.full(size, np.inf)
        self.min_tick = np.full(size, -1.0)  # fractional: closest approach between samples
        self.vertical_at_min_m = np.full(size, np.nan)  # |dz| at the closest approach
        self.min_margin_m = np.full(size, np.inf)  # the 3-D margin's minimum
        self._intruding = np.zeros(size, dtype=bool)
        self._start_tick = np.zeros(size, dtype=np.int64)
        self._episode_min_m = np.full(size, np.inf)
        self._approach_tick = np.full(size, -1)  # since when the pair is within approach_m

    def _slot_arrays(self) -> tuple:
        return (self.min_distance_m, self.min_distance_3d_m, self.min_tick, self.vertical_at_min_m, self.min_margin_m, self._intruding,
                self._start_tick, self._episode_min_m, self._approach_tick)

    @staticmethod
    def _output_buffers(size: int):
        return (np.empty(size), np.empty(size, dtype=np.int64), np.empty(size, dtype=np.int64), np.empty(size, dtype=np.int64))

    def _slot(self, p: int) -> int:
        """Where pair ``p``'s state is kept (it has been observed)."""
        return p if self.dense else int(_find_slot(self._table, self._slot_key, p))

    def _pair(self, slot: int) -> int:
        return slot if self.dense else int(self._slot_key[slot])

    def _time_s(self, tick) -> float:
        return float(tick) / self.tick_rate_hz

    def observe(self, tick: int, ticks_since: int, i, j, q_prev, q, q3_prev=None, q3=None, z_prev=None, z=None):
        """Pairs (i, j) between the previous sample and this one, ``ticks_since`` ticks apart;
        ``z_prev``, ``z``: the altitudes then and now (None: all at one altitude).

        Between samples each agent is taken to move on a straight line, and
        the closest approach of that relative motion counts (so nothing is
        missed between samples); the horizontal distance and the vertical one
        then decide margins and intrusions (the protected cylinders), the 3-D
        distance between the samples' positions is reported beside them.
        """
        k = pair_index(i, j, self.n)
        if z_prev is None or z is None:  # all at one altitude
            z_prev = z = np.zeros(self.n)
        z_prev, z = np.ascontiguousarray(z_prev, dtype=float), np.ascontiguousarray(z, dtype=float)
        has_3d = q3 is not None  # reported only: sampled, not interpolated
        if not has_3d:
            q3 = self._no_3d
        if k.shape[0] > self._n_pairs:  # the kernels write unchecked: never more pairs than there are
            raise ValueError(f"{k.shape[0]} pairs observed among {self.n} agents: pairs must be distinct")
        if not self.dense:
            self._observe_sparse(tick, ticks_since, k, i, j, q_prev, q, q3, has_3d, z_prev, z)
            return
        buf = self._buffers
        n_entering, n_started, n_ended = _observe_pairs(
            tick, ticks_since, k, i, j, q_prev, q, q3, has_3d, z_prev, z, self.radius_m, self.half_height_m, float(self.approach_m),
            self.min_distance_m, self.min_distance_3d_m, self.min_tick, self.vertical_at_min_m, self.min_margin_m, self._approach_tick,
            self._intruding, self._start_tick, self._episode_min_m, *buf,
        )
        self.handle_events(tick, k, i, j, buf[0], buf[1][:n_entering], buf[2][:n_started], buf[3][:n_ended])

    def _observe_sparse(self, tick, ticks_since, k, i, j, q_prev, q, q3, has_3d, z_prev, z):
        """:meth:`observe` on the slot table: room made first (the kernel allocates nothing)."""
        m = k.shape[0]
        if self._n_slots + m > self._slot_key.shape[0]:
            self._grow_slots(self._n_slots + m)
        if m > self._watch[0].shape[0]:  # the next watch list holds at most the pairs observed now
            watch = np.empty(2 * m, dtype=np.int64)
            watch[: self._n_watch] = self._watch[0][: self._n_watch]
            self._watch = (watch, np.empty(2 * m, dtype=np.int64))
            last = np.empty((2 * m, 2), dtype=np.int64)
            last[: self._n_last] = self._last[0][: self._n_last]
            self._last = (last, np.empty((2 * m, 2), dtype=np.int64))
        if m + self._n_watch > self._buffers[0].shape[0]:
            self._buffers = self._output_buffers(2 * (m + self._n_watch))
        buf = self._buffers
        self._samples += 1
        self._n_slots, self._n_watch, n_entering, n_started, n_ended = _observe_sparse_pairs(
            tick, ticks_since, k, i, j, q_prev, q, q3, has_3d, z_prev, z, self.radius_m, self.half_height_m, float(self.approach_m),
            self._table, self._slot_key, self._n_slots, self._seen, self._samples, self._watch[0], self._n_watch, self._watch[1],
            self._last[0], self._n_last, self._last[1],
            self.min_distance_m, self.min_distance_3d_m, self.min_tick, self.vertical_at_min_m, self.min_margin_m, self._approach_tick,
            self._intruding, self._start_tick, self._episode_min_m, *buf,
        )
        self._watch = (self._watch[1], self._watch[0])
        self._last, self._n_last = (self._last[1], self._last[0]), m
        self.handle_events(tick, k, i, j, buf[0], buf[1][:n_entering], buf[2][:n_started], buf[3][:n_ended])

    def _grow_slots(self, needed: int):
        """Double the slot arrays (and the hash table with them) until ``needed`` slots fit."""
        size = self._slot_key.shape[0]
        while size < needed:
            size *= 2
        used = self._n_slots
        old = self._slot_arrays()
        self._allocate_slots(size)
        new = self._slot_arrays()
        for a, b in zip(old, new):
            b[:used] = a[:used]
        key, seen = self._slot_key, self._seen
        self._slot_key, self._seen = np.full(size, -1, dtype=np.int64), np.full(size, -1, dtype=np.int64)
        self._slot_key[:used], self._seen[:used] = key[:used], seen[:used]
        self._table = np.full(2 * size, -1, dtype=np.int64)
        _rehash(self._table, self._slot_key, used)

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
                since = int(self._approach_tick[self._slot(p)])
                self._diagnosis[p] = self.approach_log.diagnose(p, int(i[e]), int(j[e]), None if since < 0 else self._time_s(since))
            self.events.append((tick, "start", (self.ids[i[e]], self.ids[j[e]]), float(distance_m[e])))
        for p in ended:
            self._close(int(p), tick, open_at_end=False)
        self._last_tick = tick
        self.observed = True

    def _close(self, p: int, end_tick: int, open_at_end: bool):
        i, j = pair_of(p, self.n)
        s = self._slot(p)
        if not open_at_end:
            self.events.append((end_tick, "end", (self.ids[i], self.ids[j]), float(self._episode_min_m[s])))
        episode = Intrusion(
            start_s=self._time_s(self._start_tick[s]),
            end_s=self._time_s(end_tick),
            open_at_end=open_at_end,
            min_distance_m=float(self._episode_min_m[s]),
            max_depth_m=float(self.radius_m[i] + self.radius_m[j] - self._episode_min_m[s]),
            diagnosis=self._diagnosis.pop(p, None),
        )
        self.intrusions.append(((self.ids[i], self.ids[j]), episode))

    def finish(self):
        """Close episodes still open when the run ends (end_s is then the last sample)."""
        for p in sorted(self._pair(s) for s in np.flatnonzero(self._intruding)):  # in pair order
            self._close(p, self._last_tick, open_at_end=True)
        self._intruding[:] = False

    def pair_records(self) -> list[PairRecord]:
        """One record per pair that was ever observed, smallest margin first."""
        episodes: dict[tuple[str, str], list[Intrusion]] = {}
        for pair, episode in self.intrusions:
            episodes.setdefault(pair, []).append(episode)
        records = []
        for s in np.flatnonzero(np.isfinite(self.min_distance_m)):
            i, j = pair_of(self._pair(s), self.n)
            name = (self.ids[i], self.ids[j])
            d = float(self.min_distance_m[s])
            d3 = float(self.min_distance_3d_m[s])
            records.append(PairRecord(
                pair=name,
                min_distance_m=d,
                time_of_closest_approach_s=self._time_s(self.min_tick[s]),
                min_margin_m=float(self.min_margin_m[s]),
                intrusions=tuple(episodes.get(name, ())),
                min_distance_3d_m=d3 if np.isfinite(d3) else None,
                vertical_separation_m=float(self.vertical_at_min_m[s]),
                half_heights_m=(float(self.half_height_m[i]), float(self.half_height_m[j])),
            ))
        records.sort(key=lambda r: (r.min_margin_m, r.pair))
        return records


@numba.njit(cache=True)
def _closest_approach(q_prev, q, a, b):
    """The closest approach of ``a`` and ``b``'s relative motion between the samples ``q_prev``
    and ``q``: (its fraction of the interval, the horizontal distance then)."""
    rx0, ry0 = q_prev[b, 0] - q_prev[a, 0], q_prev[b, 1] - q_prev[a, 1]
    mx, my = (q[b, 0] - q[a, 0]) - rx0, (q[b, 1] - q[a, 1]) - ry0
    t = -(rx0 * mx + ry0 * my) / max(mx * mx + my * my, 1e-300)
    t = min(max(t, 0.0), 1.0)
    cx, cy = rx0 + t * mx, ry0 + t * my
    return t, np.sqrt(cx * cx + cy * cy)


@numba.njit(cache=True)
def _vertical(z_prev, z, a, b, t):
    """|dz| of ``a`` and ``b`` at the fraction ``t`` of the interval, the altitudes taken
    to move linearly between the samples (as the horizontal positions are)."""
    dz0 = z_prev[b] - z_prev[a]
    return abs(dz0 + t * ((z[b] - z[a]) - dz0))


@numba.njit(cache=True)
def _margin(horizontal_m, vertical_m):
    """The 3-D margin from the horizontal and the vertical one (``|dz| - (h_i + h_j)``): the
    horizontal one while the cylinders overlap vertically (an intrusion's depth is measured
    horizontally, as loss-of-separation severity is, and agents at one altitude keep their
    figures bit for bit however deep), else the larger of the two (positive: clear above or
    below). Negative exactly inside the volume."""
    if vertical_m < 0.0:
        return horizontal_m
    return vertical_m if vertical_m > horizontal_m else horizontal_m


@numba.njit(cache=True)
def _distance_3d(q3, a, b):
    """The distance between ``a`` and ``b`` in 3-D at the sample ``q3``."""
    dx, dy, dz = q3[b, 0] - q3[a, 0], q3[b, 1] - q3[a, 1], q3[b, 2] - q3[a, 2]
    return np.sqrt(dx * dx + dy * dy + dz * dz)


@numba.njit(cache=True)
def _observe_pairs(tick, ticks_since, k, i, j, q_prev, q, q3, has_3d, z_prev, z, radius, half_height, approach_m,
                   min_distance, min_distance_3d, min_tick, vertical_at_min, min_margin, approach_tick, intruding, start_tick, episode_min,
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
        s, d = _closest_approach(q_prev, q, a, b)
        dz = _vertical(z_prev, z, a, b, s)
        distance[e] = d
        if d < min_distance[p]:
            min_distance[p] = d
            min_tick[p] = tick - ticks_since + s * ticks_since
            vertical_at_min[p] = dz
        if has_3d:
            min_distance_3d[p] = min(min_distance_3d[p], _distance_3d(q3, a, b))
        contact = radius[a] + radius[b]
        height = half_height[a] + half_height[b]
        margin = _margin(d - contact, dz - height)
        min_margin[p] = min(min_margin[p], margin)
        if d - contact <= approach_m:
            near[p] = True
            if approach_tick[p] < 0:
                entering[n_entering] = e
                n_entering += 1
                approach_tick[p] = tick - ticks_since
        if d < contact and dz < height:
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


@numba.njit(cache=True)
def _bucket(table, slot_key, p):
    """The hash bucket of pair number ``p``: the one holding its slot, or the empty one
    where it would go (open addressing, linear probing; the table at most half full)."""
    mask = np.uint64(table.shape[0] - 1)
    h = np.uint64(p) * np.uint64(0x9E3779B97F4A7C15)  # Fibonacci hashing: consecutive pairs spread
    b = (h ^ (h >> np.uint64(31))) & mask
    while table[b] != -1 and slot_key[table[b]] != p:
        b = (b + np.uint64(1)) & mask
    return np.int64(b)


@numba.njit(cache=True)
def _find_slot(table, slot_key, p):
    """Pair ``p``'s slot, or -1 if it was never observed."""
    return table[_bucket(table, slot_key, p)]


@numba.njit(cache=True)
def _rehash(table, slot_key, n_slots):
    """Enter slots ``0 .. n_slots - 1`` into an empty table (after it doubled)."""
    for s in range(n_slots):
        table[_bucket(table, slot_key, slot_key[s])] = s


@numba.njit(cache=True)
def _observe_sparse_pairs(tick, ticks_since, k, i, j, q_prev, q, q3, has_3d, z_prev, z, radius, half_height, approach_m,
                          table, slot_key, n_slots, seen, sample, watch, n_watch, next_watch, last, n_last, now_slots,
                          min_distance, min_distance_3d, min_tick, vertical_at_min, min_margin, approach_tick, intruding, start_tick,
                          episode_min, distance, entering, started, ended):
    """:func:`_observe_pairs` on the slot table, for large fleets: the same arithmetic and
    the same events, over the pairs observed now (a slot made for each new one) and the
    slots in ``watch`` (near or intruding at the last sample), instead of every pair.

    ``seen`` marks the slots observed at this ``sample``; ``next_watch`` receives the slots
    near or intruding now; ``last`` holds the last sample's (pair number, slot) rows in the
    order observed, ``now_slots`` receives this sample's. Returns the slot count, the next watch count and the three event
    counts (``ended`` in pair order, as the dense sweep gives them). Compiled, and it returns
    no array, for the reasons :func:`_observe_pairs` gives; there is room for every slot it
    makes (the caller grew the arrays)."""
    n_entering = n_started = n_ended = n_next = 0
    r = 0  # in the last sample's rows: pairs come sorted by number, so most are found by merging
    for e in range(k.shape[0]):
        a, b, p = i[e], j[e], k[e]
        while r < n_last and last[r, 0] < p:
            r += 1
        if r < n_last and last[r, 0] == p:
            s = last[r, 1]
        else:
            at = _bucket(table, slot_key, p)
            s = table[at]
            if s < 0:  # first observed: a new slot, as the dense arrays start
                s = n_slots
                n_slots += 1
                table[at] = s
                slot_key[s] = p
                min_distance[s] = min_distance_3d[s] = episode_min[s] = min_margin[s] = np.inf
                vertical_at_min[s] = np.nan
                min_tick[s] = -1.0
                approach_tick[s] = -1
                intruding[s] = False
                start_tick[s] = 0
        now_slots[e, 0], now_slots[e, 1] = p, s
        seen[s] = sample
        t, d = _closest_approach(q_prev, q, a, b)
        dz = _vertical(z_prev, z, a, b, t)
        distance[e] = d
        if d < min_distance[s]:
            min_distance[s] = d
            min_tick[s] = tick - ticks_since + t * ticks_since
            vertical_at_min[s] = dz
        if has_3d:
            min_distance_3d[s] = min(min_distance_3d[s], _distance_3d(q3, a, b))
        contact = radius[a] + radius[b]
        height = half_height[a] + half_height[b]
        margin = _margin(d - contact, dz - height)
        min_margin[s] = min(min_margin[s], margin)
        near = d - contact <= approach_m
        if near:
            if approach_tick[s] < 0:
                entering[n_entering] = e
                n_entering += 1
                approach_tick[s] = tick - ticks_since
        else:
            approach_tick[s] = -1
        now = d < contact and dz < height
        if now:
            if not intruding[s]:
                started[n_started] = e
                n_started += 1
                start_tick[s] = tick
                episode_min[s] = np.inf
            episode_min[s] = min(episode_min[s], d)
        elif intruding[s]:
            ended[n_ended] = p
            n_ended += 1
        intruding[s] = now
        if near or now:
            next_watch[n_next] = s
            n_next += 1
    # near or intruding at the last sample and not observed now: out of the candidate set
    for w in range(n_watch):
        s = watch[w]
        if seen[s] != sample:
            approach_tick[s] = -1
            if intruding[s]:
                ended[n_ended] = slot_key[s]
                n_ended += 1
                intruding[s] = False
    ended[:n_ended].sort()
    return n_slots, n_next, n_entering, n_started, n_ended


def pair_of(p: int, n: int):
    """Inverse of :func:`harness.sim.neighbours.pair_index`: the agents (i, j) of pair ``p``.

    Row i of the upper triangle starts at ``i n - i (i + 1) / 2``; the row is
    found from the quadratic's root in integers (exact for any fleet size)."""
    p = int(p)
    m = n * (n - 1) // 2 - 1 - p  # the pair's position counted from the end
    row_from_end = (math.isqrt(8 * m + 1) - 1) // 2
    i = n - 2 - row_from_end
    return i, p - (i * n - i * (i + 1) // 2) + i + 1
