"""The separation monitor: closest approach between samples, intrusion episodes, approach bookkeeping."""

import numpy as np
import pytest

from harness.sim.approach import ApproachLog
from harness.sim.separation import SeparationMonitor, pair_of
from harness.sim.neighbours import NeighbourFinder

TICKS = 6  # ticks between two samples


def _fly(monitor, positions, n):
    """Observe every pair of ``n`` agents along ``positions`` (samples, n, 2), TICKS apart."""
    finder = NeighbourFinder(n)
    for k in range(1, len(positions)):
        i, j, _ = finder.pairs(positions[k], np.ones(n, dtype=bool), np.inf)
        flat = np.zeros((n, 3))
        monitor.observe(k * TICKS, TICKS, i, j, positions[k - 1], positions[k], flat, flat)
    monitor.finish()


def test_the_closest_approach_between_samples_counts():
    # head-on, 0.5 m apart laterally, passing each other between samples 1 and 2 at 3/4 of the way
    a = np.array([[-3.0, 0.0], [-1.0, 0.0], [1.0, 0.0]])
    b = np.array([[3.5, 0.5], [2.5, 0.5], [1.5, 0.5]]) - [[0.0, 0.0], [0.0, 0.0], [1.0, 0.0]]
    positions = np.stack((a, b), axis=1)
    monitor = SeparationMonitor(["a", "b"], np.full(2, 0.1), tick_rate_hz=100)
    _fly(monitor, positions, 2)
    (record,) = monitor.pair_records()
    # relative motion from (3.5, 0.5) to (-0.5, 0.5): the line x = 0 is crossed at s = 7/8
    assert record.min_distance_m == pytest.approx(0.5, abs=1e-12)
    assert record.time_of_closest_approach_s == pytest.approx((TICKS + 7 / 8 * TICKS) * 0.01, abs=1e-12)
    assert record.intrusions == ()


def test_an_intrusion_is_one_episode_with_its_start_end_and_depth():
    # b flies through a's contact disc (radii 1 + 1) and out again
    xs = np.array([6.0, 3.0, 1.5, 1.0, 1.5, 3.0, 6.0])
    positions = np.stack((np.zeros((len(xs), 2)), np.column_stack((xs, np.zeros(len(xs))))), axis=1)
    log = ApproachLog(2, "turn-rate limit", np.full(2, 0.8))
    monitor = SeparationMonitor(["a", "b"], np.ones(2), tick_rate_hz=100, approach_m=2.0, approach_log=log)
    _fly(monitor, positions, 2)
    ((pair, episode),) = monitor.intrusions
    assert pair == ("a", "b")
    # inside from the interval ending at sample 2 (closest 1.5 m) through the one ending at
    # sample 5 (from 1.5 m to 3 m: closest 1.5 m); out at sample 6
    assert episode.start_s == pytest.approx(2 * TICKS * 0.01) and episode.end_s == pytest.approx(6 * TICKS * 0.01)
    assert episode.min_distance_m == pytest.approx(1.0) and episode.max_depth_m == pytest.approx(1.0)
    assert not episode.open_at_end
    # the approach (surface distance <= 2 m: 1 m at sample 1) is dated from the start of the
    # interval that first came that close
    assert episode.diagnosis is not None and episode.diagnosis.approach_start_s == 0.0
    assert [(e[0], e[1]) for e in monitor.events] == [(2 * TICKS, "start"), (6 * TICKS, "end")]
    assert monitor.events[0][3] == pytest.approx(1.5)


def test_an_intrusion_open_at_the_end_is_closed_by_finish():
    xs = np.array([5.0, 3.0, 1.0])
    positions = np.stack((np.zeros((3, 2)), np.column_stack((xs, np.zeros(3)))), axis=1)
    monitor = SeparationMonitor(["a", "b"], np.ones(2), tick_rate_hz=100)
    _fly(monitor, positions, 2)
    ((_, episode),) = monitor.intrusions
    assert episode.open_at_end and episode.end_s == pytest.approx(2 * TICKS * 0.01)


def test_pairs_observed_more_than_once_are_refused():
    monitor = SeparationMonitor(["a", "b"], np.ones(2), tick_rate_hz=100)
    q = np.array([[0.0, 0.0], [5.0, 0.0]])
    with pytest.raises(ValueError, match="distinct"):
        monitor.observe(6, 6, np.array([0, 0]), np.array([1, 1]), q, q)


def test_many_agents_give_what_each_pair_gives_alone():
    rng = np.random.default_rng(7)
    n, samples = 6, 40
    start = rng.uniform(-20, 20, (n, 2))
    velocity = rng.uniform(-1, 1, (n, 2))
    positions = start[None] + velocity[None] * np.arange(samples)[:, None, None]
    together = SeparationMonitor([str(k) for k in range(n)], np.full(n, 0.5), tick_rate_hz=10, approach_m=1.0)
    _fly(together, positions, n)
    for record in together.pair_records():
        a, b = (int(x) for x in record.pair)
        alone = SeparationMonitor(["x", "y"], np.full(2, 0.5), tick_rate_hz=10, approach_m=1.0)
        _fly(alone, positions[:, [a, b]], 2)
        (solo,) = alone.pair_records()
        assert record.min_distance_m == solo.min_distance_m  # bit for bit
        assert record.time_of_closest_approach_s == solo.time_of_closest_approach_s
        assert len(record.intrusions) == len(solo.intrusions)


def test_pair_numbers_map_back_to_their_agents():
    from harness.sim.neighbours import pair_index

    for n in (2, 3, 7, 64, 65, 500):
        k = 0
        for i in range(n):
            for j in range(i + 1, n):
                assert pair_index(i, j, n) == k and pair_of(k, n) == (i, j)
                k += 1
    n = 10**6  # a fleet far larger than any run, where a floating-point square root would slip
    for i, j in ((0, 1), (0, n - 1), (n - 2, n - 1), (123456, 654321)):
        assert pair_of(pair_index(i, j, n), n) == (i, j)


# -- the sparse monitor (large fleets) ---------------------------------------

def _wander(n, samples, seed, spread_m=60.0):
    """Random walks of ``n`` agents: many approaches, intrusions, and pairs that come and go."""
    rng = np.random.default_rng(seed)
    start = rng.uniform(-spread_m, spread_m, (n, 2))
    drift = rng.normal(0.0, 0.3, (n, 2))
    return start[None] + np.cumsum(rng.normal(0.0, 0.2, (samples, n, 2)) + drift[None], axis=0)


def _fly_candidates(monitor, positions, range_m):
    """Observe the candidate pairs within ``range_m`` (as the loop does for large fleets), with
    agents dropping out and back in; the events of every sample, in order."""
    n = positions.shape[1]
    finder = NeighbourFinder(n)
    events = []
    for k in range(1, len(positions)):
        active = np.ones(n, dtype=bool)
        active[k % 7::37] = False  # a pair with an inactive agent is not observed
        i, j, _ = finder.pairs(positions[k], active, range_m)
        q3 = np.column_stack((positions[k], np.full(n, float(k))))
        monitor.observe(k * TICKS, TICKS, i, j, positions[k - 1], positions[k], q3, q3)
        events += monitor.events
        monitor.events.clear()
    monitor.finish()
    return events + monitor.events


@pytest.mark.parametrize("range_m", [1.5, 3.0, 10.0])
def test_the_sparse_monitor_gives_what_the_dense_one_gives(range_m):
    # range 1.5 m is inside the contact distance (2 m) and Ra (2 m): approaches and intrusions
    # go on while their pair drops out of the candidates, and must end as the dense sweep ends them
    n = 120
    positions = _wander(n, 250, seed=5)
    ids = [f"a{k}" for k in range(n)]
    runs = {}
    for dense in (True, False):
        log = ApproachLog(n, "turn-rate limit", np.full(n, 0.8))
        monitor = SeparationMonitor(ids, np.ones(n), tick_rate_hz=120, approach_m=2.0, approach_log=log, dense=dense)
        runs[dense] = (monitor, _fly_candidates(monitor, positions, range_m))
    (dense, dense_events), (sparse, sparse_events) = runs[True], runs[False]
    assert sparse.pair_records() == dense.pair_records()  # every figure, exactly
    assert sparse.intrusions == dense.intrusions  # the same episodes, diagnoses, in the same order
    assert sparse_events == dense_events
    assert len(dense.intrusions) > 100  # not vacuous
    # state only for the pairs ever observed, far fewer than all
    assert sparse._n_slots == len(dense.pair_records()) < n * (n - 1) // 2 / 4


def test_the_slot_table_grows_and_keeps_every_pair():
    n = 400
    positions = _wander(n, 40, seed=2, spread_m=30.0)
    monitor = SeparationMonitor([str(k) for k in range(n)], np.full(n, 0.5), tick_rate_hz=120, dense=False)
    first = monitor._slot_key.shape[0]
    _fly_candidates(monitor, positions, 8.0)
    assert monitor._n_slots > first  # it doubled at least once
    keys = monitor._slot_key[: monitor._n_slots]
    assert len(np.unique(keys)) == len(keys)  # one slot per pair
    for s in range(0, monitor._n_slots, 97):  # and each pair finds its own slot again
        assert monitor._slot(int(keys[s])) == s
    assert monitor._slot(int(np.setdiff1d(np.arange(n * (n - 1) // 2), keys)[0])) == -1  # a pair never seen has none


def test_large_fleets_are_sparse_by_default():
    from harness.sim.separation import DENSE_MONITOR_MAX_AGENTS

    small = SeparationMonitor([str(k) for k in range(DENSE_MONITOR_MAX_AGENTS)], np.ones(DENSE_MONITOR_MAX_AGENTS), 120)
    large = SeparationMonitor([str(k) for k in range(5000)], np.ones(5000), 120)
    assert small.dense and not large.dense
    # before anything is observed: tens of bytes per agent, not 89 per possible pair (1.1 GB)
    held = sum(a.nbytes for a in vars(large).values() if isinstance(a, np.ndarray))
    assert held < 64 * 5000
