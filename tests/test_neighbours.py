"""Sparse (k-d tree) and dense neighbour search agree pair for pair."""

import numpy as np

from harness.sim.neighbours import NeighbourFinder


def test_sparse_and_dense_pairs_are_identical():
    rng = np.random.default_rng(3)
    n = 150
    q = rng.uniform(-300, 300, (n, 2))
    active = rng.random(n) > 0.1
    sparse = NeighbourFinder(n)
    assert not sparse.dense
    dense = NeighbourFinder(n)
    dense.dense = True
    for a, b in zip(sparse.pairs(q, active, 40.0), dense.pairs(q, active, 40.0)):
        np.testing.assert_array_equal(a, b)
    assert len(sparse.pairs(q, active, 40.0)[0]) > 50  # the test covers many pairs
