"""Candidate pairs: all pairs for small fleets, a k-d tree beyond.

Pairs are unordered ``(i, j)`` with ``i < j``, sorted, so every consumer sees
them in the same order whatever method found them (bit-identical results).
"""

import numba
import numpy as np
from scipy.spatial import cKDTree

# Below this the N^2 / 2 distances are cheaper than building a tree.
DENSE_MAX_AGENTS = 64


def pair_index(i, j, n: int):
    """Position of unordered pair (i < j) in the row-major upper triangle of an n x n matrix."""
    return i * n - i * (i + 1) // 2 + (j - i - 1)


class NeighbourFinder:
    """Finds the pairs of active agents closer than a range (centre to centre)."""

    def __init__(self, n_agents: int):
        self.n = n_agents
        self.dense = n_agents <= DENSE_MAX_AGENTS
        self._buffers = None  # (i, j, distance) for every pair, allocated by the first dense call

    def pairs(self, position_m: np.ndarray, active: np.ndarray, range_m: float):
        """Return ``(i, j, distance_m)`` for active pairs with distance <= range_m."""
        if self.dense:
            if self._buffers is None:
                n_pairs = self.n * (self.n - 1) // 2
                self._buffers = (np.empty(n_pairs, dtype=np.int64), np.empty(n_pairs, dtype=np.int64), np.empty(n_pairs))
            count = _dense_pairs(position_m[: self.n], active[: self.n], float(range_m), *self._buffers)
            return tuple(b[:count].copy() for b in self._buffers)
        idx = np.flatnonzero(active)
        found = cKDTree(position_m[idx]).query_pairs(range_m, output_type="ndarray")
        if len(found) == 0:
            empty = np.zeros(0, dtype=np.intp)
            return empty, empty, np.zeros(0)
        i, j = idx[found[:, 0]], idx[found[:, 1]]
        i, j = np.minimum(i, j), np.maximum(i, j)
        order = np.argsort(pair_index(i, j, self.n), kind="stable")
        i, j = i[order], j[order]
        delta = position_m[j] - position_m[i]
        return i, j, np.hypot(delta[:, 0], delta[:, 1])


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
