"""Candidate pairs: all pairs for small fleets, a k-d tree beyond.

Pairs are unordered ``(i, j)`` with ``i < j``, sorted, so every consumer sees
them in the same order whatever method found them (bit-identical results).
"""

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
        self._all_i, self._all_j = np.triu_indices(n_agents, k=1)

    def pairs(self, position_m: np.ndarray, active: np.ndarray, range_m: float):
        """Return ``(i, j, distance_m)`` for active pairs with distance <= range_m."""
        if self.dense:
            i, j = self._all_i, self._all_j
            keep = active[i] & active[j]
            i, j = i[keep], j[keep]
            delta = position_m[j] - position_m[i]
            dist = np.hypot(delta[:, 0], delta[:, 1])
            near = dist <= range_m
            return i[near], j[near], dist[near]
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
