"""Step convergence as a reported figure: the headline at twice the rates, against its tolerance.

The unicycle integrates exactly, so the only discretisation is the
zero-order hold of the law's commands at ``sensing.rate_hz``.
"""

import json

import pytest

from harness.results.convergence import MARGIN_FRACTION_OF_CONTACT
from harness.flight import check_step

from conftest import ROOT, cli, fly, prepared

STEP_SENSITIVE = ROOT / "tests" / "regressions" / "step_sensitive_15dps_seed24.toml"


@pytest.mark.slow
@pytest.mark.parametrize("name", ["paper_head_on", "paper_five_crossing", "paper_tail_chase"])
def test_the_paper_scenarios_are_converged_at_their_rates(name):
    step = check_step(prepared(name), fly(name))
    assert step.converged, [f for f in step.figures if not f.within]
    margin = next(f for f in step.figures if f.figure == "min margin m")
    # measured: <= 1 cm for these scenarios; the tolerance is 1 % of r_i + r_j, 2 cm
    assert abs(margin.change) <= MARGIN_FRACTION_OF_CONTACT * 2.0


def test_a_step_sensitive_run_is_reported_and_exits_1(tmp_path):
    code, out, _ = cli("run", STEP_SENSITIVE, "--check-step", "--no-record", "--out", tmp_path)
    assert code == 1  # its own [expect] holds: the step check fails it
    assert "NOT converged" in out and "MOVED" in out
    step = json.loads((tmp_path / "step_sensitive_15dps_seed24" / "step_check.json").read_text())
    assert step["converged"] is False
    margin = next(f for f in step["figures"] if f["figure"] == "min margin m")
    # 1.18 m at 20 Hz against 1.70 m at 40, 80 and 160 Hz: the fine value is the converged one
    # (1 mm: the figures as measured, to the digits quoted; the step moves them by 0.5 m)
    assert margin["coarse"] == pytest.approx(1.182, abs=1e-3) and margin["fine"] == pytest.approx(1.703, abs=1e-3)
    # at twice the rates it is converged
    code, out, _ = cli("run", STEP_SENSITIVE, "--check-step", "--no-record", "--out", tmp_path,
                       "--set", "simulation.tick_rate_hz=240", "--set", "sensing.rate_hz=40")
    assert code == 0 and "step check" in out and ": converged" in out
