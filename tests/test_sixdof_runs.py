"""Whole runs in the 6-DOF and twin worlds: paper scenarios as found, envelope truth, failures, determinism."""

import math

import numpy as np
import pytest

from controllers.envelope import G_MPS2
from harness.campaigns.baseline import TOLERANCE

from conftest import REGRESSION, SCENARIOS, cli, fly, flown_world, harness_process

# Margins found for each shipped scenario flown by the c172p (horizontal,
# metres), with intrusion count and arrival; the default aircraft's are the
# 6-DOF baselines (tests/baselines/, checked in test_campaigns.py). Asserted to
# the baseline check's tolerance, 1 % of the margin (harness/campaigns/baseline.py).
FOUND = {
    ("paper_head_on", "c172p"): (1260.825, 0, True),
    ("paper_five_crossing", "c172p"): (1661.945, 0, True),
    ("circle_swap_8", "c172p"): (1548.501, 0, True),
    # the tail chases start at their closest: the margin is the initial one;
    # the front aircraft's destination lies beyond the run
    ("paper_tail_chase", "c172p"): (1377.051, 0, False),
    ("paper_tail_chase_constant_speed", "c172p"): (1377.051, 0, False),
}


@pytest.mark.slow
@pytest.mark.parametrize("name, aircraft", sorted(FOUND), ids=[f"{n}-{a}" for n, a in sorted(FOUND)])
def test_paper_scenarios_in_6dof_as_found(name, aircraft):
    s = fly(name, "6dof", f"agent_defaults.aircraft={aircraft}")
    margin, intrusions, arrived = FOUND[(name, aircraft)]
    assert s.completed, s.failure
    assert s.min_margin_m == pytest.approx(margin, rel=TOLERANCE)
    assert s.intrusions == intrusions
    assert s.all_arrived is arrived
    assert s.expect.passed, s.expect.checks  # each scenario holds its own criteria with this aircraft too
    for agent in s.agents:
        assert agent.inner.max_load_factor < 2.0  # gentle manoeuvres: at most a 60 deg bank's worth


def test_failed_trim_is_reported_as_a_failed_run(tmp_path):
    # c172p cannot trim at 12 km: the run ends at t = 0 naming the aircraft and the cause
    code, out, err = cli(
        "run", SCENARIOS / "paper_head_on.toml", "--mode", "6dof", "--out", tmp_path,
        "--set", "sixdof.altitude_m=12000", "--set", "agent_defaults.aircraft=c172p",
    )
    assert code == 1
    assert "RUN FAILED: agent west at t = 0.000 s: trim failed" in out
    import json

    summary = json.loads((tmp_path / "paper_head_on" / "summary.json").read_text())
    assert summary["status"] == "failed" and summary["time"]["ended_by"] == "failure"
    assert summary["failure"]["agent"] == "west" and "trim failed" in summary["failure"]["cause"]


def test_ground_impact_is_reported_with_aircraft_time_and_cause():
    s = fly("paper_head_on", "6dof", "sixdof.altitude_m=20")
    assert s.failure.cause.startswith("ground impact")
    assert s.failure.time_s == 0.0 and s.status == "failed"


def test_autopilot_rate_must_divide_the_fdm_rate():
    code, _, err = cli("run", SCENARIOS / "paper_head_on.toml", "--mode", "6dof", "--set", "sixdof.autopilot_rate_hz=50")
    assert code == 2 and "sixdof.autopilot_rate_hz" in err


def test_speed_band_outside_the_envelope_is_bad_input():
    assert cli("check", SCENARIOS / "paper_head_on.toml")[0] == 0
    code, _, err = cli("run", SCENARIOS / "paper_head_on.toml", "--mode", "6dof", "--set", "agent_defaults.v_min_mps=0.5")
    assert code == 2 and "v_min_mps" in err and "envelope" in err


def test_6dof_runs_are_bit_for_bit_reproducible(tmp_path):
    for out in ("a", "b"):
        r = harness_process("run", SCENARIOS / "paper_head_on.toml", "--mode", "6dof", "--no-record", "--out", tmp_path / out, cwd=tmp_path)
        assert r.returncode == 0
        assert r.stderr == ""  # JSBSim's banner and chatter are silenced
    assert not list(tmp_path.glob("*.csv"))  # and it writes no JSBout*.csv into the working directory
    assert (tmp_path / "a" / "paper_head_on" / "summary.json").read_bytes() == (tmp_path / "b" / "paper_head_on" / "summary.json").read_bytes()


def test_twin_run_reports_both_worlds_and_their_divergence():
    s = fly("paper_head_on", "twin")
    twin = s.twin
    assert twin.unicycle.intrusions == 0
    gap = twin.divergence.max_position_difference_m
    assert set(gap) == {"west", "east"}
    # the unicycle twin shares the scaled scenario and the turn-rate envelope, so they stay
    # within one collision radius of each other (measured: 0.2 r)
    assert 0.0 < max(gap.values()) < s.scaling.length_scale_m
    (pair,) = twin.divergence.min_separation_difference_m
    assert pair.difference_m == pytest.approx(pair.sixdof_m - pair.unicycle_m)  # rounding only
    assert s.min_separation_m == pair.sixdof_m
    assert s.time.integrator.startswith("JSBSim")  # the summary names the world it describes


def test_twin_console_shows_the_twin_and_the_aircraft(tmp_path):
    code, out, _ = cli("run", SCENARIOS / "paper_head_on.toml", "--mode", "twin", "--no-record", "--out", tmp_path)
    assert code == 0
    assert "the unicycle twin:" in out and "twin gap: the aircraft strayed up to" in out
    for column in ("bank-limited", "max bank deg", "alt dev max m", "max load g", "reversals"):
        assert column in out


def test_6dof_summary_has_the_inner_loop_metrics():
    s = fly("paper_head_on", "6dof", "agent_defaults.aircraft=c172p")
    inner = s.agents[0].inner
    for value in (inner.turn_rate_error_rms_rad_s, inner.turn_rate_error_max_rad_s, inner.realisable_turn_rate_error_rms_rad_s,
                  inner.speed_error_rms_mps, inner.speed_error_max_mps, inner.bank_limited_fraction, inner.altitude_deviation_max_m,
                  inner.max_load_factor):
        assert value is not None
    assert 0.0 < inner.bank_limited_fraction < 1.0
    assert inner.realisable_turn_rate_error_rms_rad_s <= inner.turn_rate_error_rms_rad_s
    pair = s.pairs[0]
    assert pair.min_distance_3d_m >= pair.min_distance_m - 1e-6  # 3-D distance is never shorter
    assert s.scaling.length_scale_m == 150.0
    assert s.time.autopilot_rate_hz == 40


def test_turn_rate_limit_is_the_bank_limit_at_the_speed_flown():
    # the c172p slows from 55 to 44 m/s while it avoids: what it may turn grows as g tan(30 deg) / V
    s = fly("paper_head_on", "6dof", "agent_defaults.aircraft=c172p")
    low, high = s.agents[0].turn_rate_limit_range_rad_s
    at = lambda v: G_MPS2 * math.tan(math.radians(30.0)) / v  # noqa: E731
    # the limit follows the airspeed the aircraft flies: never below what the band's top (60 m/s)
    # allows, and at cruise within 1 m/s of the commanded 55 m/s (the autopilot's speed error)
    assert at(60.0) <= low <= at(55.0 - 1.0)
    # slowed towards Vmin = 44 m/s: within 2 m/s of it (the airspeed loop over- and undershoots the slow-down)
    assert at(44.0 + 2.0) <= high <= at(44.0 - 2.0)
    # and the aircraft used it: it turned faster than the old top-of-band limit allowed
    assert max(a.max_turn_rate_rad_s for a in s.agents) > at(55.0)


def test_bank_beyond_its_limit_is_reported_frame_by_frame(tmp_path):
    # the worst shipped case: eight Aerosondes near their destinations, the roll loop
    # overshooting a 40 deg bank command for seconds
    s = fly("circle_swap_8", "6dof")
    for a in s.agents:
        inner = a.inner
        assert inner.bank_limit_rad == pytest.approx(math.radians(40.0))  # rounding of the degree conversion only
        assert inner.bank_limit_exceedances, a.id
        peak = max(e.peak_bank_rad for e in inner.bank_limit_exceedances)
        assert peak == inner.max_bank_rad  # the run's largest bank is inside a reported stretch
        assert math.radians(45.0) < peak < math.radians(50.0)  # measured 48.0 deg
        for e in inner.bank_limit_exceedances:
            assert e.start_s < e.end_s and 0.0 < e.above_limit_s <= e.end_s - e.start_s + 1e-9
    # against an independent count: a full-rate recording of the bank, frame by frame
    from test_recording import _column

    assert cli("run", SCENARIOS / "circle_swap_8.toml", "--mode", "6dof", "--record-rate", "120", "--out", tmp_path)[0] == 0
    t, bank = _column(tmp_path / "circle_swap_8" / "recording.rrd", "/plots/bank/a0", "Scalars:scalars")
    bank = np.abs([b[0] for b in bank])
    inner = s.agent("a0").inner
    arrival = s.agent("a0").arrival_time_s
    flying = t < arrival - 1e-9  # the recording stops with the arrival; the metrics do too
    assert bank[flying].max() == pytest.approx(inner.max_bank_rad, abs=1e-12)  # the same frames, float32-free: rounding only
    frames_over = int((bank[flying] > inner.bank_limit_rad).sum())
    assert frames_over / 120 == pytest.approx(sum(e.above_limit_s for e in inner.bank_limit_exceedances), abs=1 / 120)  # one frame
    code, out, _ = cli("run", SCENARIOS / "circle_swap_8.toml", "--mode", "6dof", "--no-record", "--out", tmp_path)
    assert "bank beyond the bank limit" in out and "a0: 48.0 deg against 40" in out


def test_the_run_ends_when_every_agent_has_arrived():
    s = fly("paper_five_crossing", "6dof")
    latest = max(a.arrival_time_s for a in s.agents)
    assert s.time.ended_by == "all arrived" and s.time.ended_s == latest
    assert s.time.ended_s < s.time.duration_s / 2  # 193.65 s of 400
    run = flown_world("paper_five_crossing", "6dof")
    assert run.ended_tick == round(latest * s.time.tick_rate_hz)


def test_command_reversals_ring_at_the_field_of_view_edge_in_6dof():
    # after closest approach the law's command rings in 6-DOF where the unicycle settles:
    # the intruder sits in the field of view's tapered rim, and the inner loops' lag turns
    # the balance of navigation against avoidance into an oscillation
    s = fly("paper_head_on", "twin", "agent_defaults.aircraft=c172p")
    for aircraft, twin in zip(s.agents, s.twin.unicycle.agents):
        assert aircraft.turn_command_reversals >= 2 * twin.turn_command_reversals  # measured 11 against 3
        assert aircraft.turn_command_reversals_at_fov_edge >= 0.8 * aircraft.turn_command_reversals  # measured 10 of 11


def test_mixed_fleet_flies_each_aircraft_at_its_own_speed_scale():
    s = fly("paper_head_on", "6dof", "agents[0].aircraft=c172p", "agents[1].aircraft=aerosonde")
    assert s.scaling.length_scale_m == 150.0  # the larger radius of the two types
    assert s.scaling.speed_scale_mps == {"west": 55.0, "east": 25.0}
    assert s.scaling.time_scale_s == pytest.approx(150.0 / 25.0)  # the slower type sets the clock; rounding only
    west, east = s.agents
    assert (west.aircraft, east.aircraft) == ("c172p", "aerosonde")
    assert s.intrusions == 0 and s.all_arrived
    # each arrives after flying close to its straight route (acceptance radius: its own turn radius)
    assert 1.0 < west.path_ratio < 1.1 and 1.0 < east.path_ratio < 1.05
    assert west.arrival_time_s < east.arrival_time_s  # the Cessna is twice as fast


@pytest.mark.parametrize("aircraft, depth_m", [("aerosonde", 68.342), ("c172p", 128.807)])
def test_turn_limited_counterexample_intrudes_in_6dof_and_says_why(aircraft, depth_m):
    # The unicycle counterexample (tests/regressions/) flown by aircraft: it
    # intrudes deeper than the unicycle (0.37 r); the diagnosis names the limit.
    s = fly(REGRESSION, "6dof", f"agent_defaults.aircraft={aircraft}")
    assert s.intrusions == 1
    (episode,) = [e for p in s.pairs for e in p.intrusions]
    assert episode.max_depth_m == pytest.approx(depth_m, rel=0.01)  # as found, 1 %: see FOUND
    assert episode.diagnosis.cause == "turn-rate or bank limit"
    assert all(a.limited_fraction == 1.0 for a in episode.diagnosis.agents)


def test_unicycle_intrusion_diagnosis_names_the_turn_rate_limit():
    s = fly(REGRESSION)
    (episode,) = [e for p in s.pairs for e in p.intrusions]
    assert episode.diagnosis.cause == "turn-rate limit"
    assert episode.diagnosis.approach_start_s < episode.start_s


def test_times_are_ticks_over_the_rate():
    # 215.55, not 215.54999999999998: every reported time is tick / tick_rate_hz
    s = fly("circle_swap_8", "6dof")
    hz = s.time.tick_rate_hz
    times = [a.arrival_time_s for a in s.agents] + [s.time.ended_s]
    for t in times:
        assert t == round(t * hz) / hz
    assert s.agents[0].arrival_time_s == 215.55
