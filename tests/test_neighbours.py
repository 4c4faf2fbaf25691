"""The cell list and the dense search agree with brute force pair for pair, bit for bit."""

import numpy as np
import pytest

from harness.sim.neighbours import DENSE_MAX_AGENTS, NeighbourFinder, pair_index


def _brute_force(q, active, range_m):
    """Every active pair (i < j) with np.hypot(q_j - q_i) <= range_m, in pair-index order: numpy alone."""
    n = len(q)
    i, j = np.triu_indices(n, k=1)  # row-major upper triangle: pair-index order
    delta = q[j] - q[i]
    d = np.hypot(delta[:, 0], delta[:, 1])
    keep = active[i] & active[j] & (d <= range_m)
    return i[keep], j[keep], d[keep]


def _assert_same(found, expected):
    for a, b in zip(found, expected):
        assert a.shape == b.shape
        np.testing.assert_array_equal(a, b)  # exact: the same hypot of the same differences


@pytest.mark.parametrize("seed", range(6))
def test_the_cell_list_is_brute_force_on_random_fleets(seed):
    rng = np.random.default_rng(seed)
    n = 300
    q = rng.uniform(-300, 300, (n, 2)) * 10.0 ** rng.integers(-3, 5)  # millimetres to a thousand kilometres
    active = rng.random(n) > 0.1
    finder = NeighbourFinder(n)
    assert not finder.dense
    span = float(np.ptp(q))
    for range_m in (0.0, span / 40, span / 5, span * 2, np.inf):
        _assert_same(finder.pairs(q, active, range_m), _brute_force(q, active, range_m))
    assert len(finder.pairs(q, active, span / 5)[0]) > 1000  # the comparison covers many pairs


def test_the_cell_list_is_brute_force_on_clusters():
    rng = np.random.default_rng(11)
    centres = rng.uniform(-1000, 1000, (5, 2))
    q = np.concatenate([c + rng.normal(0, 2.0, (80, 2)) for c in centres])  # five crowds of 80 within a few metres
    q[:40] = q[0]  # and forty agents at one point
    active = np.ones(len(q), dtype=bool)
    finder = NeighbourFinder(len(q))
    for range_m in (0.0, 1.0, 5.0, 3000.0):
        _assert_same(finder.pairs(q, active, range_m), _brute_force(q, active, range_m))
    assert len(finder.pairs(q, active, 0.0)[0]) == 40 * 39 // 2  # coincident agents are at distance 0 <= 0


def test_pairs_exactly_at_the_range_count_whatever_the_cell_boundaries():
    # a lattice with spacing equal to the range: every lattice neighbour is exactly at it, and
    # lies on a cell boundary; a far offset makes the cell coordinates round
    n_side, range_m = 12, 7.25
    x, y = np.meshgrid(np.arange(n_side) * range_m, np.arange(n_side) * range_m)
    q = np.column_stack((x.ravel(), y.ravel())) + 123456.0
    active = np.ones(len(q), dtype=bool)
    found = NeighbourFinder(len(q)).pairs(q, active, range_m)
    _assert_same(found, _brute_force(q, active, range_m))
    assert len(found[0]) == 2 * n_side * (n_side - 1)  # every horizontal and vertical neighbour, none diagonal


def test_inactive_and_non_finite_agents_are_in_no_pair():
    rng = np.random.default_rng(5)
    n = 200
    q = rng.uniform(0, 100, (n, 2))
    active = np.ones(n, dtype=bool)
    active[::3] = False
    q[::3] = np.nan  # an inactive agent's position is not read
    q[1] = [np.inf, 0.0]  # an active one at infinity is never within a finite range
    finder = NeighbourFinder(n)
    i, j, _ = finder.pairs(q, active, 30.0)
    assert len(i) > 100 and not np.isin(np.concatenate((i, j)), np.r_[np.arange(0, n, 3), 1]).any()
    _assert_same((i, j, _), _brute_force(q, active, 30.0))
    assert all(len(a) == 0 for a in finder.pairs(q, np.zeros(n, dtype=bool), 30.0))


def test_the_found_arrays_grow_when_the_pairs_outnumber_them():
    n = 100
    q = np.random.default_rng(2).uniform(0, 10, (n, 2))
    active = np.ones(n, dtype=bool)
    finder = NeighbourFinder(n)
    room = finder._found[0].shape[0]
    found = finder.pairs(q, active, 20.0)  # every pair: 4950, more than the first room
    assert len(found[0]) == n * (n - 1) // 2 > room
    _assert_same(found, _brute_force(q, active, 20.0))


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


def test_small_fleets_use_the_dense_search_and_agree_with_the_cell_list():
    rng = np.random.default_rng(8)
    n = DENSE_MAX_AGENTS
    q = rng.uniform(-50, 50, (n, 2))
    active = rng.random(n) > 0.2
    finder = NeighbourFinder(n)
    assert finder.dense
    _assert_same(finder.pairs(q, active, 25.0), finder.grid_pairs(q, active, 25.0))
    i, j, _ = finder.pairs(q, active, np.inf)
    assert np.all(np.diff(pair_index(i, j, n)) > 0)  # in pair-index order
