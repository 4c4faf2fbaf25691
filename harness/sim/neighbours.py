"""Candidate pairs: all pairs for small fleets, a uniform grid of cells beyond.

Pairs are unordered ``(i, j)`` with ``i < j``, sorted by pair index, with
distances ``np.hypot`` of the same coordinate differences, so every consumer
sees the same pairs in the same order, bit for bit, whatever method found them.

Beyond :data:`DENSE_MAX_AGENTS` the agents are binned into square cells a
little wider than the range (a cell list, O(N) per search): a pair within
range lies in the same or in adjacent cells. The cells are found through a
hash table, so a fleet spread over a large area costs no more than a packed
one.
"""

import numba
import numpy as np

# Below this the N^2 / 2 distances are cheaper than binning.
DENSE_MAX_AGENTS = 64

# Cells are this much wider than the range: a pair exactly at the range, whose cell
# coordinates ((x - x0) / cell) are rounded, still falls in adjacent cells.
CELL_MARGIN = 1e-6
# Cell coordinates stay below 2**40 (far from int64's limit) however small the range.
MAX_CELLS_PER_AXIS = 2.0**40


def pair_index(i, j, n: int):
    """Position of unordered pair (i < j) in the row-major upper triangle of an n x n matrix."""
    return i * n - i * (i + 1) // 2 + (j - i - 1)


class NeighbourFinder:
    """Finds the pairs of active agents closer than a range (centre to centre)."""

    def __init__(self, n_agents: int):
        self.n = n_agents
        self.dense = n_agents <= DENSE_MAX_AGENTS
        self._buffers = None  # (i, j, distance) for every pair, allocated by the first dense call
        self._grid = None  # the cell list's work arrays, allocated by the first sparse call
        # the cell list's pairs (i, j, distance), and the same room for them in cell order; first
        # sized for about 4 neighbours per agent in range (the paper's density has fewer), grown when short
        self._found = self._pair_buffers(max(4 * n_agents, 16))
        self._scratch = self._pair_buffers(max(4 * n_agents, 16))

    def pairs(self, position_m: np.ndarray, active: np.ndarray, range_m: float):
        """Return ``(i, j, distance_m)`` for active pairs with distance <= range_m."""
        if self.dense:
            if self._buffers is None:
                n_pairs = self.n * (self.n - 1) // 2
                self._buffers = (np.empty(n_pairs, dtype=np.int64), np.empty(n_pairs, dtype=np.int64), np.empty(n_pairs))
            count = _dense_pairs(position_m[: self.n], active[: self.n], float(range_m), *self._buffers)
            return tuple(b[:count].copy() for b in self._buffers)
        return self.grid_pairs(position_m, active, range_m)

    def grid_pairs(self, position_m: np.ndarray, active: np.ndarray, range_m: float):
        """The pairs of :meth:`pairs` by the cell list, whatever the fleet size."""
        if self._grid is None:
            n = self.n
            buckets = 1 << max(4, int(2 * n - 1).bit_length())  # a power of two >= 2 n: the table at most half full
            self._grid = (
                np.empty((buckets, 3), dtype=np.int64),  # hash table: cell coordinates and the cell's number
                np.empty((n, 2), dtype=np.int64),  # each cell's members: first in the lists below, count
                np.empty(n, dtype=np.int64),  # each agent's cell
                np.empty(n, dtype=np.int64),  # the agents, cell by cell
                np.empty((n, 2)),  # their positions, cell by cell (scanned in sequence)
                np.empty(n + 1, dtype=np.int64),  # where each agent's candidates start, by the lower agent
            )
        range_m = float(range_m)
        while True:
            count = _grid_pairs(position_m[: self.n], active[: self.n], range_m, *self._grid, *self._scratch, *self._found)
            if count >= 0:
                return tuple(b[:count].copy() for b in self._found)
            # more pairs than room: grow (the kernel counted them all) and search again
            self._found = self._pair_buffers(max(-count, 2 * self._found[0].shape[0]))
            self._scratch = self._pair_buffers(self._found[0].shape[0])

    @staticmethod
    def _pair_buffers(size: int):
        return np.empty(size, dtype=np.int64), np.empty(size, dtype=np.int64), np.empty(size)


@numba.njit(cache=True)
def _dense_pairs(position_m, active, range_m, i, j, dist):
    """All active pairs within ``range_m`` into ``i, j, dist``, in pair-index order;
    returns their count. Compiled (one pass, no temporaries: at a few hundred pairs
    numpy's per-call overhead was the cost); it returns no array, so it never calls
    back into Python, where a signal could interrupt it half done."""
    n = position_m.shape[0]
    count = 0
    for a in range(n):
        if not active[a]:
            continue
        for b in range(a + 1, n):
            if not active[b]:
                continue
            d = np.hypot(position_m[b, 0] - position_m[a, 0], position_m[b, 1] - position_m[a, 1])
            if d <= range_m:
                i[count], j[count], dist[count] = a, b, d
                count += 1
    return count


@numba.njit(cache=True)
def _bucket(table, cx, cy):
    """The bucket of cell (cx, cy) in the open-addressing table (linear probing): the cell's own,
    or the empty one where it would go (``table[b, 0] == -1``)."""
    mask = np.uint64(table.shape[0] - 1)
    h = (np.uint64(cx) * np.uint64(0x9E3779B97F4A7C15)) ^ (np.uint64(cy) * np.uint64(0xC2B2AE3D27D4EB4F))
    b = (h ^ (h >> np.uint64(29))) & mask
    while table[b, 0] != -1 and (table[b, 0] != cx or table[b, 1] != cy):
        b = (b + np.uint64(1)) & mask
    return np.int64(b)


@numba.njit(cache=True)
def _grid_pairs(position_m, active, range_m, table, cells, cell_of, members, member_m, first, found_i, found_j, found_d, i, j, dist):
    """All active pairs within ``range_m`` into ``i, j, dist``, in pair-index order; returns
    their count, or minus it when they do not fit (the caller grows the arrays, ``found_*``
    with them, and calls again). Agents at non-finite positions are in no pair (as in the
    dense search).

    Each pair of neighbouring cells (a cell with itself and with its four neighbours
    ahead: (0, 1), (1, -1), (1, 0), (1, 1)) is scanned once, the pairs in range found
    into ``found_*`` in cell order, then sorted by their lower agent (a counting sort)
    and by the higher.
    Compiled: a cell list is a loop over agents and their few neighbours, which numpy
    cannot vectorize; it returns no array, so it never calls back into Python, where a
    signal could interrupt it half done."""
    n = position_m.shape[0]
    capacity = i.shape[0]
    if not range_m >= 0.0:  # negative or NaN: nothing is within it
        return 0
    x0, y0, x1, y1 = np.inf, np.inf, -np.inf, -np.inf
    for a in range(n):
        x, y = position_m[a, 0], position_m[a, 1]
        if active[a] and np.isfinite(x) and np.isfinite(y):
            x0, y0, x1, y1 = min(x0, x), min(y0, y), max(x1, x), max(y1, y)
    if x0 > x1:  # no agent to pair
        return 0
    span = max(x1 - x0, y1 - y0)
    cell = max(range_m * (1.0 + CELL_MARGIN), span / MAX_CELLS_PER_AXIS)
    if not cell > 0.0:  # range 0 and every agent at one point: any cell size will do
        cell = 1.0
    # a sum of squares above this is out of range whatever its rounding (inf: nothing is ruled out)
    out_m2 = (range_m * (1.0 + CELL_MARGIN)) ** 2
    # bin: each agent's cell (cells numbered as first met), each cell's member count
    table[:, 0] = -1
    n_cells = 0
    for a in range(n):
        cell_of[a] = -1
        x, y = position_m[a, 0], position_m[a, 1]
        if not (active[a] and np.isfinite(x) and np.isfinite(y)):
            continue
        cx, cy = np.int64(np.floor((x - x0) / cell)), np.int64(np.floor((y - y0) / cell))
        b = _bucket(table, cx, cy)
        if table[b, 0] == -1:
            table[b, 0], table[b, 1], table[b, 2] = cx, cy, n_cells
            cells[n_cells, 1] = 0
            n_cells += 1
        c = table[b, 2]
        cells[c, 1] += 1
        cell_of[a] = c
    start = 0
    for c in range(n_cells):
        cells[c, 0] = start
        start += cells[c, 1]
        cells[c, 1] = 0
    for a in range(n):  # in agent order: each cell's members ascending
        c = cell_of[a]
        if c >= 0:
            e = cells[c, 0] + cells[c, 1]
            members[e] = a
            member_m[e, 0], member_m[e, 1] = position_m[a, 0], position_m[a, 1]
            cells[c, 1] += 1
    # each pair of neighbouring cells once: pairs in range as (lower agent, higher, distance)
    first[:] = 0
    m = 0
    for b in range(table.shape[0]):
        if table[b, 0] == -1:
            continue
        cx, cy, c = table[b, 0], table[b, 1], table[b, 2]
        s1, e1 = cells[c, 0], cells[c, 0] + cells[c, 1]
        for dx, dy in ((0, 0), (0, 1), (1, -1), (1, 0), (1, 1)):
            if cy + dy < 0:
                continue
            same = dx == 0 and dy == 0
            if same:
                s2, e2 = s1, e1
            else:
                other = _bucket(table, cx + dx, cy + dy)
                if table[other, 0] == -1:
                    continue
                s2, e2 = cells[table[other, 2], 0], cells[table[other, 2], 0] + cells[table[other, 2], 1]
            for u in range(s1, e1):
                xa, ya = member_m[u, 0], member_m[u, 1]
                for v in range(u + 1 if same else s2, e2):
                    ex, ey = member_m[v, 0] - xa, member_m[v, 1] - ya
                    if ex * ex + ey * ey > out_m2:  # cheaper than np.hypot, which decides below
                        continue
                    # the dense search's distance: hypot of the higher's coordinates minus the
                    # lower's (hypot(-x, -y) is hypot(x, y), bit for bit)
                    d = np.hypot(ex, ey)
                    if d <= range_m:
                        if m < capacity:
                            lo, hi = min(members[u], members[v]), max(members[u], members[v])
                            found_i[m], found_j[m], found_d[m] = lo, hi, d
                            first[lo + 1] += 1
                        m += 1
    if m > capacity:
        return -m
    # in pair-index order: by the lower agent (counting sort), then by the higher (insertion sort)
    for a in range(n):
        first[a + 1] += first[a]
    for e in range(m):
        lo = found_i[e]
        f = first[lo]
        i[f], j[f], dist[f] = lo, found_j[e], found_d[e]
        first[lo] = f + 1
    start = 0
    for a in range(n):
        end = first[a]  # after the placing, each agent's end
        if end - start > 32:  # a crowd (a cluster, or a range wide against the fleet)
            order = np.argsort(j[start:end]) + start
            j[start:end], dist[start:end] = j[order], dist[order]
        else:  # a handful of neighbours
            for u in range(start + 1, end):
                hi, d = j[u], dist[u]
                w = u - 1
                while w >= start and j[w] > hi:
                    j[w + 1], dist[w + 1] = j[w], dist[w]
                    w -= 1
                j[w + 1], dist[w + 1] = hi, d
        start = end
    return m
