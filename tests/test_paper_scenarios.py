"""The paper's encounters, flown from the shipped scenario files at their own rates."""

import functools
import math

import numpy as np
import pytest

from controllers.angles import wrap_angle
from harness.run import run_scenario
from harness.scenario import load_scenario
from harness.simulation import simulate

from conftest import SCENARIOS


@functools.cache  # summaries are pure functions of (file, overrides); tests only read them
def _run(name, *overrides):
    return run_scenario(load_scenario(SCENARIOS / f"{name}.toml", overrides))


def _agent(summary, agent_id):
    return next(a for a in summary["agents"] if a["id"] == agent_id)


@pytest.mark.parametrize("name", ["paper_head_on", "paper_five_crossing", "circle_swap_8"])
def test_crossing_encounters_are_resolved(name):
    s = _run(name)
    assert s["status"] == "completed"
    assert s["intrusions"] == 0
    assert s["min_margin_m"] > 0.0
    assert s["all_arrived"]
    assert s["expect"]["passed"]


@pytest.mark.parametrize("name", ["paper_head_on", "paper_five_crossing", "circle_swap_8"])
def test_without_avoidance_the_same_encounters_collide(name):
    # the null reference: the law, not the geometry, keeps them apart
    s = _run(name, "law.kind=navigation_only", "simulation.tick_rate_hz=20")
    assert s["intrusions"] > 0
    assert s["min_margin_m"] < 0.0


def test_head_on_resolution_is_symmetric_with_overlapping_speed_curves():
    # Fig. 5: "the two speed curves overlap"
    scenario = load_scenario(SCENARIOS / "paper_head_on.toml")
    trace = simulate(scenario, trace=True).trace
    speed = trace.speed_cmd_mps
    assert speed.min() < 0.95  # both slowed down to avoid...
    np.testing.assert_allclose(speed[:, 0], speed[:, 1], atol=1e-9)  # ...identically (mirror symmetry, rounding only)
    u = trace.turn_rate_cmd_rad_s
    assert u.min() < 0.0  # both turn right first
    np.testing.assert_allclose(u[:, 0], u[:, 1], atol=1e-9)


def test_tail_chase_at_constant_speed_stays_deadlocked():
    # Fig. 3a / Sec. V: at Vmin = Vmax the rear agent settles deviated to the
    # right of its desired heading and stays there; the front one never sees it.
    scenario = load_scenario(SCENARIOS / "paper_tail_chase_constant_speed.toml")
    result = simulate(scenario, trace=True)
    s = run_scenario(scenario)
    rear, front = _agent(s, "rear"), _agent(s, "front")
    assert not rear["arrived"]
    assert rear["blocked_s"] >= 0.8 * scenario.simulation.duration_s
    assert front["max_avoidance_weight"] == 0.0  # Assumption 4: the front agent is unaffected
    trace = result.trace
    late = np.asarray(trace.tick) * scenario.dt_s >= 100.0
    error = wrap_angle(trace.theta_t_rad[late, 0] - trace.theta_rad[late, 0])
    assert np.all(error > math.radians(5.0))  # Eq. 16: theta_t - theta_i > 0, deviated to the right
    assert np.all(np.abs(trace.turn_rate_cmd_rad_s[late, 0]) < math.radians(0.5))


def test_tail_chase_with_speed_reduction_escapes():
    # Fig. 3c: the 20 % speed reduction lets the rear agent fall back and escape
    s = _run("paper_tail_chase")
    constant = _run("paper_tail_chase_constant_speed")
    rear = _agent(s, "rear")
    assert rear["arrived"]
    assert rear["blocked_s"] <= 60.0
    assert rear["blocked_s"] < _agent(constant, "rear")["blocked_s"] / 4
    assert s["intrusions"] == 0


@pytest.mark.parametrize("name", ["paper_tail_chase", "paper_tail_chase_constant_speed"])
def test_tail_chase_expectations_hold(name):
    assert _run(name)["expect"]["passed"]
