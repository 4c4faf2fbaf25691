"""Whole runs in the 6-DOF and twin worlds: paper scenarios as found, failures, determinism."""

import json

import pytest

from harness.baseline import TOLERANCE
from harness.run import run_scenario
from harness.scenario import load_scenario

from conftest import SCENARIOS
from test_cli import harness

# Margins found for each shipped scenario flown by the c172p (horizontal,
# metres), with intrusion count and arrival; the default aircraft's are the
# 6-DOF baselines (tests/baselines/, checked in test_sweep.py). Asserted to
# the baseline check's tolerance, 1 % of the margin (harness/baseline.py).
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
    scenario = load_scenario(SCENARIOS / f"{name}.toml", [f"agent_defaults.aircraft={aircraft}"])
    s = run_scenario(scenario, "6dof")
    margin, intrusions, arrived = FOUND[(name, aircraft)]
    assert s["status"] == "completed", s["failure"]
    assert s["min_margin_m"] == pytest.approx(margin, rel=TOLERANCE)
    assert s["intrusions"] == intrusions
    assert s["all_arrived"] is arrived
    for agent in s["agents"]:
        assert agent["max_load_factor"] < 2.0  # gentle manoeuvres: at most a 60 deg bank's worth


def test_failed_trim_is_reported_as_a_failed_run(tmp_path):
    # c172p cannot trim at 12 km: the run ends at t = 0 naming the aircraft and the cause
    r = harness(
        "run", SCENARIOS / "paper_head_on.toml", "--mode", "6dof", "--out", tmp_path,
        "--set", "sixdof.altitude_m=12000", "--set", "agent_defaults.aircraft=c172p",
    )
    assert r.returncode == 1
    assert "Traceback" not in r.stderr
    assert "RUN FAILED: agent west at t = 0.000 s: trim failed" in r.stdout
    summary = json.loads((tmp_path / "paper_head_on" / "summary.json").read_text())
    assert summary["status"] == "failed"
    assert summary["failure"]["agent"] == "west" and "trim failed" in summary["failure"]["cause"]


def test_ground_impact_is_reported_with_aircraft_time_and_cause(tmp_path):
    r = harness("run", SCENARIOS / "paper_head_on.toml", "--mode", "6dof", "--out", tmp_path, "--set", "sixdof.altitude_m=20")
    assert r.returncode == 1 and "Traceback" not in r.stderr
    summary = json.loads((tmp_path / "paper_head_on" / "summary.json").read_text())
    assert summary["failure"]["cause"].startswith("ground impact")
    assert summary["failure"]["time_s"] == 0.0


def test_autopilot_rate_must_divide_the_fdm_rate():
    r = harness("run", SCENARIOS / "paper_head_on.toml", "--mode", "6dof", "--set", "sixdof.autopilot_rate_hz=50")
    assert r.returncode == 2 and "sixdof.autopilot_rate_hz" in r.stderr and "Traceback" not in r.stderr


def test_speed_band_outside_the_envelope_is_bad_input():
    r = harness("check", SCENARIOS / "paper_head_on.toml")
    assert r.returncode == 0
    r = harness("run", SCENARIOS / "paper_head_on.toml", "--mode", "6dof", "--set", "agent_defaults.v_min_mps=0.5")
    assert r.returncode == 2 and "v_min_mps" in r.stderr
    assert "envelope" in r.stderr and "Traceback" not in r.stderr


def test_6dof_runs_are_bit_for_bit_reproducible(tmp_path):
    for out in ("a", "b"):
        r = harness("run", SCENARIOS / "paper_head_on.toml", "--mode", "6dof", "--out", tmp_path / out, cwd=tmp_path)
        assert r.returncode == 0
        assert r.stderr == ""  # JSBSim's banner and chatter are silenced
    assert not list(tmp_path.glob("*.csv"))  # and it writes no JSBout*.csv into the working directory
    assert (tmp_path / "a" / "paper_head_on" / "summary.json").read_bytes() == (tmp_path / "b" / "paper_head_on" / "summary.json").read_bytes()


def test_twin_run_reports_both_worlds_and_their_divergence():
    s = run_scenario(load_scenario(SCENARIOS / "paper_head_on.toml"), "twin")
    twin = s["twin"]
    assert twin["unicycle"]["intrusions"] == 0
    gap = twin["divergence"]["max_position_difference_m"]
    assert set(gap) == {"west", "east"}
    # the unicycle twin shares the scaled scenario and the turn-rate limit, so
    # they stay within one collision radius of each other (measured: 0.2 r)
    assert 0.0 < max(gap.values()) < s["scaling"]["length_scale_m"]
    (pair,) = twin["divergence"]["min_separation_difference_m"]
    assert pair["difference_m"] == pytest.approx(pair["sixdof_m"] - pair["unicycle_m"])
    assert s["min_separation_m"] == pair["sixdof_m"]


def test_6dof_summary_has_the_inner_loop_metrics():
    s = run_scenario(load_scenario(SCENARIOS / "paper_head_on.toml", ["agent_defaults.aircraft=c172p"]), "6dof")
    agent = s["agents"][0]
    for key in (
        "turn_rate_error_rms_rad_s",
        "turn_rate_error_max_rad_s",
        "realisable_turn_rate_error_rms_rad_s",
        "speed_error_rms_mps",
        "speed_error_max_mps",
        "bank_limited_fraction",
        "altitude_deviation_max_m",
        "max_load_factor",
    ):
        assert agent[key] is not None
    assert 0.0 < agent["bank_limited_fraction"] < 1.0
    assert agent["realisable_turn_rate_error_rms_rad_s"] <= agent["turn_rate_error_rms_rad_s"]
    pair = s["pairs"][0]
    assert pair["min_distance_3d_m"] >= pair["min_distance_m"] - 1e-6  # 3-D distance is never shorter
    assert s["scaling"]["length_scale_m"] == 150.0


REGRESSION = SCENARIOS.parent / "tests" / "regressions" / "turn_limited_15dps_seed6.toml"


@pytest.mark.parametrize("aircraft, depth_m", [("aerosonde", 68.342), ("c172p", 128.807)])
def test_turn_limited_counterexample_intrudes_in_6dof_and_says_why(aircraft, depth_m):
    # The unicycle counterexample (tests/regressions/) flown by aircraft: it
    # intrudes deeper than the unicycle (0.37 r); the diagnosis names the limit.
    s = run_scenario(load_scenario(REGRESSION, [f"agent_defaults.aircraft={aircraft}"]), "6dof")
    assert s["intrusions"] == 1
    (episode,) = [e for p in s["pairs"] for e in p["intrusions"]]
    assert episode["max_depth_m"] == pytest.approx(depth_m, rel=0.01)  # as found, 1 %: see FOUND
    assert episode["diagnosis"]["cause"] == "turn-rate or bank limit"
    assert all(a["limited_fraction"] == 1.0 for a in episode["diagnosis"]["agents"])


def test_unicycle_intrusion_diagnosis_names_the_turn_rate_limit():
    s = run_scenario(load_scenario(REGRESSION), "unicycle")
    (episode,) = [e for p in s["pairs"] for e in p["intrusions"]]
    assert episode["diagnosis"]["cause"] == "turn-rate limit"
    assert episode["diagnosis"]["approach_start_s"] < episode["start_s"]


def test_a_mixed_fleet_flies_each_aircraft_at_its_own_speed_scale():
    scenario = load_scenario(SCENARIOS / "paper_head_on.toml", ["agents[0].aircraft=c172p", "agents[1].aircraft=aerosonde"])
    s = run_scenario(scenario, "6dof")
    assert s["scaling"]["length_scale_m"] == 150.0  # the larger radius of the two types
    assert s["scaling"]["speed_scale_mps"] == {"west": 55.0, "east": 25.0}
    assert s["scaling"]["time_scale_s"] == pytest.approx(150.0 / 25.0)  # the slower type sets the clock
    west, east = s["agents"]
    assert (west["aircraft"], east["aircraft"]) == ("c172p", "aerosonde")
    assert s["intrusions"] == 0 and s["all_arrived"]
    # each arrives after flying close to its straight route (acceptance radius: its own turn radius)
    assert 1.0 < west["path_ratio"] < 1.1 and 1.0 < east["path_ratio"] < 1.05
    assert west["arrival_time_s"] < east["arrival_time_s"]  # the Cessna is twice as fast
