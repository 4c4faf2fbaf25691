"""Named separation volumes, observed at every law step from the time series' rows.

A volume (H horizontally, V vertically, centre to centre) is the collision
cylinder of :mod:`harness.sim.separation` with radius H / 2 and half-height
V / 2 per agent, and is observed with the same arithmetic (its compiled
helpers): the closest approach of the straight-line relative motion between
two law steps, the vertical distance interpolated to it, the margin
(horizontal while the pair overlaps vertically, else the larger of the
horizontal and the vertical one; negative exactly inside). So a volume's
margin means what the collision margin means.

The monitor reads the rows every path of the loop already builds (the
series collector's blocks: positions, altitudes, the fleet as the separation
monitor saw it), so the numpy loop and both compiled loops feed it the same
numbers and their kernels are untouched. A block's last row waits for the
next block or the end: the row of a state that diverged is not observed by
the separation monitor, and is not observed here either.

Small fleets (up to :data:`DENSE_MONITOR_MAX_AGENTS`) observe every pair, in
one compiled pass per block; larger ones the pairs the neighbour finder gives
within H plus the most two agents moved since the last step (any pair that
came within H between the steps), slots made as pairs first appear.
"""

import math

import numba
import numpy as np

from harness.results.summary import VolumeEntry, VolumeRecord, VolumeScale
from harness.sim.neighbours import NeighbourFinder, pair_index
from harness.sim.separation import DENSE_MONITOR_MAX_AGENTS, _closest_approach, _margin, _vertical, pair_of

FIRST_SLOTS = 1024  # slots of a large fleet's monitor before its first doubling
STEPS, LAST_TICK = range(2)  # the control array's entries


class VolumeMonitor:
    """Per volume and pair: margin, entries, time inside, penetrations (``volumes``: :class:`harness.config.volumes.CheckedVolume`)."""

    def __init__(self, ids, volumes, tick_rate_hz: int, dense: bool | None = None):
        """``dense``: keep every pair's state (default: for fleets up to :data:`DENSE_MONITOR_MAX_AGENTS`)."""
        self.ids = tuple(ids)
        self.n = len(self.ids)
        self.volumes = tuple(volumes)
        self.tick_rate_hz = tick_rate_hz
        self.horizontal_m = np.array([v.horizontal_m for v in self.volumes], dtype=float)
        self.vertical_m = np.array([v.vertical_m for v in self.volumes], dtype=float)
        self.dense = self.n <= DENSE_MONITOR_MAX_AGENTS if dense is None else dense
        n_pairs = self.n * (self.n - 1) // 2
        self._allocate(n_pairs if self.dense else FIRST_SLOTS)
        if not self.dense:
            self._finder = NeighbourFinder(self.n)
            self._keys = np.zeros(0, dtype=np.int64)  # pair numbers observed, sorted
            self._key_slots = np.zeros(0, dtype=np.int64)  # their slots
            self._n_slots = 0
        # the last law step observed (positions, altitudes) and the control entries: steps observed
        # (each step's number marks the slots it saw), the last step's tick
        self._q0, self._z0 = np.zeros((self.n, 2)), np.zeros(self.n)
        self._ctl = np.zeros(2, dtype=np.int64)
        self._held = None  # the newest row, observed once the next arrives (or at the end, unless it diverged)

    def _allocate(self, size: int, keep=None):
        """Per-slot arrays for ``size`` slots (``keep``: the arrays so far, copied in)."""
        v = len(self.volumes)
        self.slot_pair = np.full(size, -1, dtype=np.int64)  # each slot's pair number
        self.seen_step = np.full(size, -1, dtype=np.int64)
        self.min_margin_m = np.full((v, size), np.inf)
        self.inside = np.zeros((v, size), dtype=bool)
        self.start_tick = np.zeros((v, size), dtype=np.int64)  # of the episode under way
        self.first_tick = np.full((v, size), -1, dtype=np.int64)
        self.inside_ticks = np.zeros((v, size), dtype=np.int64)  # closed episodes
        self.episodes = np.zeros((v, size), dtype=np.int64)
        self.min_horizontal_in_m = np.full((v, size), np.inf)
        self.min_vertical_in_m = np.full((v, size), np.inf)
        if keep is not None:
            used = keep[0].shape[0]
            for new, before in zip(self._arrays(), keep):
                new[..., :used] = before

    def _arrays(self):
        return (self.slot_pair, self.seen_step, self.min_margin_m, self.inside, self.start_tick, self.first_tick, self.inside_ticks,
                self.episodes, self.min_horizontal_in_m, self.min_vertical_in_m)

    # -- what the series collector hands in --------------------------------
    def block(self, steps):
        """A block of law steps (:class:`harness.sim.timeseries.StepBlock`; views: what is kept is copied)."""
        values = steps.values
        east, north, altitude = values["east_m"], values["north_m"], values["altitude_m"]
        count = steps.tick.shape[0]
        if count == 0:
            return
        if self._held is not None:
            self._observe(*self._held)
        if count > 1:
            self._observe(steps.tick[:-1], steps.active[:-1], east[:-1], north[:-1], altitude[:-1])
        last = slice(count - 1, count)
        self._held = (steps.tick[last].copy(), steps.active[last].copy(), east[last].copy(), north[last].copy(), altitude[last].copy())

    def finish(self, last_observed_tick: int | None):
        """The run ended: its last row counts if the separation monitor observed it
        (``last_observed_tick``: the last tick it observed; None: it observed none)."""
        if self._held is not None and last_observed_tick is not None and self._held[0][0] <= last_observed_tick:
            self._observe(*self._held)
        self._held = None

    def _observe(self, tick, active, east, north, altitude):
        """Law steps (rows of ``tick``, ``active``, ``east``, ``north``, ``altitude``), in order."""
        tick = np.ascontiguousarray(tick, dtype=np.int64)
        active, east, north = np.ascontiguousarray(active), np.ascontiguousarray(east, dtype=float), np.ascontiguousarray(north, dtype=float)
        altitude = np.ascontiguousarray(altitude, dtype=float)
        if self.dense:  # every step of the rows in one compiled pass
            _observe_dense_rows(tick, active, east, north, altitude, self._q0, self._z0, self._ctl, self.horizontal_m, self.vertical_m,
                                *self._arrays())
            return
        for k in range(tick.shape[0]):
            q = np.empty((self.n, 2))
            q[:, 0], q[:, 1] = east[k], north[k]
            if self._ctl[STEPS] == 0:
                self._q0[:], self._z0[:] = q, altitude[k]
            self._ctl[STEPS] += 1
            self._observe_sparse(int(tick[k]), active[k], self._q0, q, self._z0, altitude[k])
            self._q0[:], self._z0[:] = q, altitude[k]
            self._ctl[LAST_TICK] = tick[k]

    def _observe_sparse(self, tick, active, q0, q, z0, z):
        moved = np.hypot(q[:, 0] - q0[:, 0], q[:, 1] - q0[:, 1])
        moved = moved[active & np.isfinite(moved)]
        # a pair whose closest approach since the last step was within H is now within H plus what both moved
        reach_m = float(self.horizontal_m.max()) + 2.0 * (float(moved.max()) if moved.size else 0.0)
        i, j, _ = self._finder.grid_pairs(q, active, reach_m)  # the cell list (also when a test asks a small fleet for it)
        slots = self._slots(pair_index(i, j, self.n))
        step = int(self._ctl[STEPS])
        _observe_pairs(tick, step, i, j, slots, q0, q, z0, z, self.horizontal_m, self.vertical_m, *self._arrays())
        _close_unseen(tick, step, self._n_slots, self.seen_step, self.inside, self.start_tick, self.inside_ticks)

    def _slots(self, keys: np.ndarray) -> np.ndarray:
        """The slots of pair numbers ``keys`` (sorted), made for those observed first now."""
        at = np.searchsorted(self._keys, keys)
        known = at < self._keys.shape[0]
        known[known] = self._keys[at[known]] == keys[known]
        slots = np.empty(keys.shape[0], dtype=np.int64)
        slots[known] = self._key_slots[at[known]]
        new = np.flatnonzero(~known)
        if new.size:
            if self._n_slots + new.size > self.slot_pair.shape[0]:
                size = self.slot_pair.shape[0]
                while size < self._n_slots + new.size:
                    size *= 2
                self._allocate(size, keep=tuple(a[..., : self._n_slots] for a in self._arrays()))
            fresh = np.arange(self._n_slots, self._n_slots + new.size, dtype=np.int64)
            self._n_slots += new.size
            slots[new] = fresh
            self.slot_pair[fresh] = keys[new]
            merged = np.concatenate((self._keys, keys[new]))
            order = np.argsort(merged, kind="stable")
            self._keys, self._key_slots = merged[order], np.concatenate((self._key_slots, fresh))[order]
        return slots

    # -- the results --------------------------------------------------------
    def records(self) -> tuple[VolumeRecord, ...]:
        """One record per volume, its pairs that entered smallest margin first."""
        hz = self.tick_rate_hz
        last = int(self._ctl[LAST_TICK])
        used = np.flatnonzero(self.seen_step >= 0)
        out = []
        for v, volume in enumerate(self.volumes):
            entries = []
            for s in used[self.first_tick[v, used] >= 0]:
                ticks = int(self.inside_ticks[v, s]) + (last - int(self.start_tick[v, s]) if self.inside[v, s] else 0)
                a, b = pair_of(self._pair(s), self.n)
                entries.append(VolumeEntry(
                    pair=(self.ids[a], self.ids[b]),
                    first_entry_s=int(self.first_tick[v, s]) / hz,
                    duration_s=ticks / hz,
                    episodes=int(self.episodes[v, s]),
                    worst_horizontal_penetration_m=float(volume.horizontal_m - self.min_horizontal_in_m[v, s]),
                    worst_vertical_penetration_m=float(volume.vertical_m - self.min_vertical_in_m[v, s]),
                    min_margin_m=float(self.min_margin_m[v, s]),
                    inside_at_end=bool(self.inside[v, s]),
                ))
            entries.sort(key=lambda e: (e.min_margin_m, e.pair))
            margins = self.min_margin_m[v, used]
            out.append(VolumeRecord(
                name=volume.name,
                horizontal_m=volume.horizontal_m,
                vertical_m=volume.vertical_m,
                scale=None if volume.length_scale_m is None else VolumeScale(volume.length_scale_m, volume.scale_source),
                min_margin_m=float(margins.min()) if margins.size else None,
                pairs_entered=len(entries),
                pairs=tuple(entries),
            ))
        return tuple(out)

    def _pair(self, slot: int) -> int:
        return int(slot) if self.dense else int(self.slot_pair[slot])


@numba.njit(cache=True)
def _observe_pair(tick, step, a, b, s, q0, q, z0, z, horizontal, vertical, slot_pair, seen_step, min_margin, inside, start_tick,
                  first_tick, inside_ticks, episodes, min_h_in, min_z_in, p):
    """Pair (a, b), slot ``s`` (pair number ``p``), between the last step and this one, in every volume."""
    t, d = _closest_approach(q0, q, a, b)
    dz = _vertical(z0, z, a, b, t)
    slot_pair[s] = p
    seen_step[s] = step
    for v in range(horizontal.shape[0]):
        margin = _margin(d - horizontal[v], dz - vertical[v])
        if margin < min_margin[v, s]:
            min_margin[v, s] = margin
        if d < horizontal[v] and dz < vertical[v]:
            if not inside[v, s]:
                inside[v, s] = True
                start_tick[v, s] = tick
                episodes[v, s] += 1
                if first_tick[v, s] < 0:
                    first_tick[v, s] = tick
            if d < min_h_in[v, s]:
                min_h_in[v, s] = d
            if dz < min_z_in[v, s]:
                min_z_in[v, s] = dz
        elif inside[v, s]:
            inside[v, s] = False
            inside_ticks[v, s] += tick - start_tick[v, s]


@numba.njit(cache=True)
def _close_unseen(tick, step, n_slots, seen_step, inside, start_tick, inside_ticks):
    """Episodes of pairs not observed at this step (an agent left the airspace) end here, as the separation monitor ends them."""
    for s in range(n_slots):
        if seen_step[s] != step:
            for v in range(inside.shape[0]):
                if inside[v, s]:
                    inside[v, s] = False
                    inside_ticks[v, s] += tick - start_tick[v, s]


@numba.njit(cache=True)
def _observe_dense_rows(tick, active, east, north, altitude, q0, z0, ctl, horizontal, vertical, slot_pair, seen_step, min_margin, inside,
                        start_tick, first_tick, inside_ticks, episodes, min_h_in, min_z_in):
    """Law steps (rows), each over every pair of active agents at finite positions (slot = pair
    number, as the dense pair search gives them); ``q0``, ``z0`` the last step observed, updated."""
    steps, n = active.shape
    q = np.empty((n, 2))
    for k in range(steps):
        for a in range(n):
            q[a, 0], q[a, 1] = east[k, a], north[k, a]
        z = altitude[k]
        if ctl[0] == 0:
            q0[:, :] = q
            z0[:] = z
        ctl[0] += 1
        step, t = ctl[0], tick[k]
        for a in range(n):
            if not active[k, a]:
                continue
            for b in range(a + 1, n):
                if not active[k, b]:
                    continue
                if not np.hypot(q[b, 0] - q[a, 0], q[b, 1] - q[a, 1]) <= math.inf:  # NaN: in no pair
                    continue
                p = a * n - a * (a + 1) // 2 + (b - a - 1)
                _observe_pair(t, step, a, b, p, q0, q, z0, z, horizontal, vertical, slot_pair, seen_step, min_margin, inside, start_tick,
                              first_tick, inside_ticks, episodes, min_h_in, min_z_in, p)
        _close_unseen(t, step, seen_step.shape[0], seen_step, inside, start_tick, inside_ticks)
        q0[:, :] = q
        z0[:] = z
        ctl[1] = t


@numba.njit(cache=True)
def _observe_pairs(tick, step, i, j, slots, q0, q, z0, z, horizontal, vertical, slot_pair, seen_step, min_margin, inside, start_tick,
                   first_tick, inside_ticks, episodes, min_h_in, min_z_in):
    """The candidate pairs ``i, j`` of a large fleet, in their ``slots``."""
    n = q.shape[0]
    for e in range(i.shape[0]):
        a, b = i[e], j[e]
        p = a * n - a * (a + 1) // 2 + (b - a - 1)
        _observe_pair(tick, step, a, b, slots[e], q0, q, z0, z, horizontal, vertical, slot_pair, seen_step, min_margin, inside, start_tick,
                      first_tick, inside_ticks, episodes, min_h_in, min_z_in, p)
