"""Step convergence: halving the law (and tick) step barely moves the metrics.

The unicycle integrates exactly, so the only discretisation is the
zero-order hold of the law's commands at ``sensing.rate_hz``.
"""

import pytest

from harness.run import run_scenario
from harness.scenario import load_scenario

from conftest import SCENARIOS


@pytest.mark.slow
@pytest.mark.parametrize("name", ["paper_head_on", "paper_five_crossing", "paper_tail_chase"])
def test_halving_the_step_changes_margins_by_under_two_centimetres(name):
    coarse = run_scenario(load_scenario(SCENARIOS / f"{name}.toml", ["simulation.tick_rate_hz=40", "sensing.rate_hz=20"]))
    fine = run_scenario(load_scenario(SCENARIOS / f"{name}.toml", ["simulation.tick_rate_hz=80", "sensing.rate_hz=40"]))
    # measured: <= 1.0 cm for these scenarios; 2 cm is 0.2 % of the margins (8-11 m)
    assert fine["min_margin_m"] == pytest.approx(coarse["min_margin_m"], abs=0.02)
    for a, b in zip(coarse["agents"], fine["agents"]):
        if a["arrived"]:
            # the acceptance test runs at the law rate: arrival times agree to one coarse law step
            assert b["arrival_time_s"] == pytest.approx(a["arrival_time_s"], abs=1 / 20 + 1e-9)
        assert b["blocked_s"] == pytest.approx(a["blocked_s"], abs=0.5)
