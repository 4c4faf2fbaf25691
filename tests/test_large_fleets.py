"""Large fleets: the sparse separation monitor flies to the dense one's summary, and a
5000-agent run keeps state per pair that came near, never per possible pair."""

import subprocess
import sys

import numpy as np
import pytest

from harness.config.encounters import random_airspace
from harness.config.scenario import scenario_from_table
from harness.flight import fly
from harness.results.build import world_result
from harness.results.timeseries import MemorySink
from harness.sim import separation
from harness.sim.loop import simulate
from harness.sim.neighbours import DENSE_MAX_AGENTS
from harness.sim.setup import prepare_run


def _fly(raw):
    setup = prepare_run(scenario_from_table(raw))
    return fly(setup, series=MemorySink(setup))


def test_the_sparse_monitor_flies_to_the_dense_monitors_summary(monkeypatch):
    # 100 agents, packed, short routes and a tight turn-rate limit: intrusions, their
    # diagnoses, agents arriving (leaving the candidate pairs) while a pair intrudes
    raw = random_airspace(3, 100, arena_m=70.0, route_m=(8.0, 30.0), duration_s=40.0, turn_rate_limit_dps=10.0)
    assert 100 > DENSE_MAX_AGENTS and separation.DENSE_MONITOR_MAX_AGENTS == DENSE_MAX_AGENTS
    sparse = _fly(raw)
    monkeypatch.setattr(separation, "DENSE_MONITOR_MAX_AGENTS", 10**6)  # the same fleet, every pair's state kept
    dense = _fly(raw)
    assert sparse.to_json() == dense.to_json()  # every figure of the summary, exactly
    episodes = [(p.pair, e) for p in sparse.pairs for e in p.intrusions]
    assert sparse.intrusions == len(episodes) > 20 and all(e.diagnosis is not None for _, e in episodes)
    assert any(e.open_at_end for _, e in episodes)
    arrival = {a.id: a.arrival_time_s for a in sparse.agents}
    step_s = 1.0 / sparse.time.law_rate_hz
    ended_by_arrival = [
        e for pair, e in episodes
        if not e.open_at_end and any(arrival[a] is not None and e.end_s == pytest.approx(arrival[a] + step_s, abs=1e-9) for a in pair)
    ]  # abs: times are ticks over the tick rate, rounding only
    assert ended_by_arrival  # an intrusion whose pair left the candidates ended as the dense sweep ends it


def test_a_five_thousand_agent_run_keeps_state_per_pair_that_came_near():
    n = 5000
    raw = random_airspace(1, n, arena_m=20.0 * n**0.5 + 20.0, duration_s=1.0)  # the benchmark's density
    setup = prepare_run(scenario_from_table(raw))
    sink = MemorySink(setup)
    run = simulate(setup, "unicycle", series=sink)
    sink.close()
    monitor = run.separation
    assert not monitor.dense and run.ended_by == "duration"
    result = world_result(run)
    # one record per pair ever observed, each with its own slot; a few per agent, not N (N - 1) / 2
    # (at the paper's density about 7 others lie within sensing range of each, 3.5 pairs per agent at a
    # time, more over a run as agents move: between 2 and 10 per agent)
    assert len(result.pairs) == monitor._n_slots and 2 * n < len(result.pairs) < 10 * n
    # slots: room for at most twice the pairs ever observed plus those of one step (doubling)
    assert monitor._slot_key.shape[0] <= 4 * monitor._n_slots
    arrays = [a for a in vars(monitor).values() if isinstance(a, np.ndarray)]
    arrays += [b for a in vars(monitor).values() if isinstance(a, tuple) for b in a if isinstance(b, np.ndarray)]
    held = sum(a.nbytes for a in arrays)
    assert held < 0.01 * n * (n - 1) // 2 * 89  # under 1 % of what the dense monitor held (1.1 GB)
    assert result.min_margin_m == min(p.min_margin_m for p in result.pairs)
    # the pairs are those within the sensing range: the closest pair of the run is among them
    assert result.pairs[0].min_distance_m < setup.flown.sensing.Rs_m


def test_the_flight_path_does_not_import_scipys_spatial_module():
    code = (
        "import sys, numpy as np\n"
        "from harness.sim.neighbours import NeighbourFinder\n"
        "import harness.sim.loop\n"
        "q = np.random.default_rng(1).uniform(0, 100, (200, 2))\n"
        "assert len(NeighbourFinder(200).pairs(q, np.ones(200, dtype=bool), 10.0)[0]) > 0\n"
        "print('scipy.spatial' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
