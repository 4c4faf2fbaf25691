"""Proposition 1 on random encounters, and what a turn-rate limit does to it.

Random airspaces of 2-6 agents under the paper's assumptions (no turn-rate
limit, noiseless sensing, collision-free starts at least Ra apart) must never
intrude. With a turn-rate limit, as a bank-limited aircraft has, they can:
the counterexample found is kept in tests/regressions/ and checked both ways.
"""

import copy
import tomllib

import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from harness.config.encounters import random_airspace
from harness.flight import run_scenario
from harness.config.scenario import scenario_from_table

from conftest import REGRESSION, fly

# One tick per law step: a held command moves the unicycle along one exact arc whether it
# is split into six ticks or not (rounding only), and separation is observed at law steps.
TICK_HZ = 20


@settings(max_examples=25, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1), n_agents=st.integers(2, 6))
@example(seed=6, n_agents=3)  # the case that intrudes once turn rate is limited
@example(seed=12, n_agents=4)
def test_random_encounters_never_intrude_under_the_papers_assumptions(seed, n_agents):
    summary = run_scenario(scenario_from_table(random_airspace(seed, n_agents, tick_rate_hz=TICK_HZ)))
    assert summary.intrusions == 0, summary.pairs[0]
    assert summary.min_margin_m > 0.0


def test_turn_rate_limit_counterexample_intrudes_and_only_because_of_the_limit():
    limited = fly(REGRESSION)
    assert limited.intrusions == 1
    assert limited.closest_pair == ("a0", "a1")
    assert limited.min_margin_m < 0.0
    assert not limited.expect.passed  # the file's own [expect] records the failure

    raw = tomllib.loads(REGRESSION.read_text())
    free = copy.deepcopy(raw)
    del free["agent_defaults"]["turn_rate_limit_dps"]
    unlimited = run_scenario(scenario_from_table(free))
    assert unlimited.intrusions == 0
    assert unlimited.min_margin_m > 3.0  # measured 3.45 m: the limit costs > 3.8 m of margin


@pytest.mark.slow
def test_tight_turn_rate_limits_report(capsys):
    """Intrusions over 20 fixed random encounters for several turn-rate limits.

    Printed as a table (pytest -s shows it); asserted: none without a limit
    or at 30 deg/s, some at 10 and 5 deg/s (a 1 m/s agent then needs a
    5.7-11.5 m turn radius, comparable with Ra + 2r = 6 m).
    """
    limits = [None, 30.0, 10.0, 5.0]
    rows = {}
    for limit in limits:
        rows[limit] = sum(
            run_scenario(scenario_from_table(random_airspace(seed, 2 + seed % 5, turn_rate_limit_dps=limit, tick_rate_hz=TICK_HZ))).intrusions > 0
            for seed in range(20)
        )
    with capsys.disabled():
        print("\nturn-rate limit (deg/s) | encounters with an intrusion (of 20)")
        for limit in limits:
            print(f"{'none' if limit is None else f'{limit:g}':>23} | {rows[limit]}")
    assert rows[None] == 0 and rows[30.0] == 0
    assert rows[10.0] > 0 and rows[5.0] > 0
