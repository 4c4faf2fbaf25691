"""The paper's encounters, flown from the shipped scenario files at their own rates."""

import math

import numpy as np
import pytest

from controllers.angles import wrap_angle

from conftest import fly, flown_world


@pytest.mark.parametrize("name", ["paper_head_on", "paper_five_crossing", "circle_swap_8"])
def test_crossing_encounters_are_resolved(name):
    s = fly(name)
    assert s.completed
    assert s.intrusions == 0
    assert s.min_margin_m > 0.0
    assert s.all_arrived
    assert s.expect.passed
    assert s.time.ended_by == "all arrived" and s.time.ended_s == max(a.arrival_time_s for a in s.agents)


@pytest.mark.parametrize("name", ["paper_head_on", "paper_five_crossing", "circle_swap_8"])
def test_without_avoidance_the_same_encounters_collide(name):
    # the null reference: the law, not the geometry, keeps them apart
    s = fly(name, "unicycle", "law.kind=navigation_only", "simulation.tick_rate_hz=20")
    assert s.intrusions > 0
    assert s.min_margin_m < 0.0


def test_head_on_resolution_is_symmetric_with_overlapping_speed_curves():
    # Fig. 5: "the two speed curves overlap"
    trace = flown_world("paper_head_on", "unicycle").trace
    speed = trace.speed_cmd_mps
    assert speed.min() < 0.95  # both slowed down to avoid...
    np.testing.assert_allclose(speed[:, 0], speed[:, 1], atol=1e-9)  # ...identically (mirror symmetry, rounding only)
    u = trace.turn_rate_cmd_rad_s
    assert u.min() < 0.0  # both turn right first
    np.testing.assert_allclose(u[:, 0], u[:, 1], atol=1e-9)


def test_tail_chase_at_constant_speed_stays_deadlocked():
    # Fig. 3a / Sec. V: at Vmin = Vmax the rear agent settles deviated to the
    # right of its desired heading and stays there; the front one never sees it.
    run = flown_world("paper_tail_chase_constant_speed", "unicycle")
    s = fly("paper_tail_chase_constant_speed")
    rear, front = s.agent("rear"), s.agent("front")
    assert not rear.arrived
    assert rear.blocked_s >= 0.8 * s.time.duration_s
    assert front.max_avoidance_weight == 0.0  # Assumption 4: the front agent is unaffected
    trace = run.trace
    late = np.asarray(trace.tick) / run.setup.rates.tick_hz >= 100.0
    error = wrap_angle(trace.theta_t_rad[late, 0] - trace.theta_rad[late, 0])
    assert np.all(error > math.radians(5.0))  # Eq. 16: theta_t - theta_i > 0, deviated to the right
    assert np.all(np.abs(trace.turn_rate_cmd_rad_s[late, 0]) < math.radians(0.5))


def test_tail_chase_with_speed_reduction_escapes():
    # Fig. 3c: the 20 % speed reduction lets the rear agent fall back and escape
    s = fly("paper_tail_chase")
    rear = s.agent("rear")
    assert rear.arrived
    assert rear.blocked_s <= 60.0
    assert rear.blocked_s < fly("paper_tail_chase_constant_speed").agent("rear").blocked_s / 4
    assert s.intrusions == 0


@pytest.mark.parametrize("name", ["paper_tail_chase", "paper_tail_chase_constant_speed"])
def test_tail_chase_expectations_hold(name):
    assert fly(name).expect.passed
