"""Gain validation: linear models from JSBSim, margins with python-control, linear against JSBSim."""

import dataclasses
import re
import shutil
import warnings

import control as ct
import numpy as np
import pytest

from harness.config.profiles import PROFILE_DIR, available_profiles, load_profile, load_profile_file, write_gains
from harness.gains.analysis import MIN_GAIN_MARGIN_DB, MIN_PHASE_MARGIN_DEG, STEP_AGREEMENT, STEP_WINDOW_S, analyse, analyse_point, design_points
from harness.gains.design import DesignError, design_gains
from harness.gains.loops import margins
from harness.gains.report import FIGURES

from conftest import cli

AIRCRAFT = available_profiles()


@pytest.fixture(autouse=True)
def _quiet():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # python-control's notes on discrete margins and unused signals
        yield


@pytest.fixture(scope="module")
def analyses():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return {name: analyse(load_profile(name)) for name in AIRCRAFT}


def test_margin_reader_matches_the_analytic_margins():
    # L = 2 / (s (s+1) (s+2)): phase -180 deg at w = sqrt(2) where |L| = 1/3, so GM = 20 log10 3.
    # Sampled at 1 kHz the hold adds 0.04 deg of lag at the crossover: 0.1 dB / 0.2 deg cover it.
    L = ct.c2d(ct.ss(ct.tf([2], [1, 3, 2, 0])), 1e-3, "zoh")
    m = margins(L)
    _, pm_ref, _, _, wgc_ref, _ = ct.stability_margins(ct.tf([2], [1, 3, 2, 0]))
    assert m.gain_margin_db == pytest.approx(20 * np.log10(3.0), abs=0.1)
    # the hold's half-sample delay moves the phase crossover by 0.07 % (the gain crossover by 5e-7)
    assert m.phase_crossover_rad_s == pytest.approx(np.sqrt(2.0), rel=1e-3)
    assert m.phase_margin_deg == pytest.approx(pm_ref, abs=0.2)
    assert m.crossover_rad_s == pytest.approx(wgc_ref, rel=1e-3)


@pytest.mark.parametrize("name", AIRCRAFT)
def test_linear_model_is_in_si_units_and_splits_cleanly(analyses, name):
    cruise = analyses[name].points[1]  # linearized at the cruise design point
    point, model = cruise.point, cruise.model
    i = model.states.index
    # h' = V sin(theta - alpha): d h' / d theta is V cos(0) = V in m/s (feet would give 3.28 V);
    # 1 % covers JSBSim's finite-difference linearization, far from the factor 3.28 it guards
    assert model.A[i("altitude_m"), i("pitch_rad")] == pytest.approx(point.speed_mps, rel=0.01)
    # the trim holds the speed it was given (to 1e-15); 0.1 % still catches a knots mix-up (x 1.94)
    assert model.trim["airspeed_mps"] == pytest.approx(point.speed_mps, rel=1e-3)
    # wings-level, the two parts hardly touch: the c172p's propeller couples them most (4 % of
    # the largest entry of A); an axis mix-up or a banked trim gives entries of order 1
    assert model.coupling() < 0.05
    lon, lat = model.longitudinal(), model.lateral()
    assert set(lon.input_labels) == {"throttle", "elevator"} and set(lat.input_labels) == {"aileron", "rudder"}
    assert 0.2 < model.thrust_lag_s < 5.0  # a propeller spins up in about a second


@pytest.mark.parametrize("name", AIRCRAFT)
def test_shipped_gains_meet_the_margins_at_every_design_point(analyses, name):
    a = analyses[name]
    for p in a.points:
        assert p.stable, f"{name} at {p.point.speed_mps} m/s: closed loop unstable"
        for lp in p.loops:
            m = lp.margins
            where = f"{name} {lp.loop} at {p.point.speed_mps} m/s"
            assert m.gain_margin_db >= MIN_GAIN_MARGIN_DB, where
            assert m.lower_gain_margin_db <= -MIN_GAIN_MARGIN_DB, where
            assert m.phase_margin_deg >= MIN_PHASE_MARGIN_DEG, where
        assert p.law.passed, f"{name} at {p.point.speed_mps} m/s: turn-rate loop {p.law.ratio:.2f}x the law"
    assert a.passed, a.failures()


@pytest.mark.parametrize("name", AIRCRAFT)
def test_linear_and_jsbsim_step_responses_agree(analyses, name):
    for p in analyses[name].points:
        for s in p.steps:
            assert s.error <= STEP_AGREEMENT, f"{name} {s.name} step at {p.point.speed_mps} m/s: {100 * s.error:.1f} %"
            # the comparison is not vacuous: the response moved by the order of the step
            assert np.max(np.abs(s.nonlinear)) > 0.5 * s.size


@pytest.mark.parametrize("name", AIRCRAFT)
def test_shipped_gains_are_the_designed_gains(analyses, name):
    profile = load_profile(name)
    design = design_gains(analyses[name].points[1].model, profile.design, profile.gains.pitch_max_deg)
    assert design.gains == profile.gains  # `harness gains NAME --write` is what the profile holds
    # the yaw damper is bisected to 2^-50 of its interval (measured: damping on target to 1e-16);
    # 1e-6 is far below the 0.05 or more a wrong yaw damper gain would miss it by
    assert design.dutch_roll_damping_closed == pytest.approx(profile.design.dutch_roll_damping, abs=1e-6)


def test_a_bad_gain_set_is_reported_failing():
    profile = load_profile("aerosonde")
    # a roll gain 25x too high: the bank loop crosses over far above the airframe's roll mode
    bad = profile.autopilot_gains(dataclasses.replace(profile.gains, roll_kp=profile.gains.roll_kp * 25))
    result = analyse_point(profile, bad, design_points(profile)[1])
    assert not result.passed
    roll = next(lp for lp in result.loops if lp.loop == "roll")
    assert not roll.passed
    assert roll.margins.phase_margin_deg < MIN_PHASE_MARGIN_DEG


def test_profile_gains_round_trip(tmp_path):
    source = PROFILE_DIR / "c172p.toml"
    copy = tmp_path / "c172p.toml"
    shutil.copy(source, copy)
    original = load_profile_file(copy)
    changed = dataclasses.replace(original.gains, roll_kp=0.123456789, yaw_kr=2.5)
    write_gains(copy, changed, "test")
    again = load_profile_file(copy)
    assert again.gains == changed
    assert dataclasses.replace(again, gains=original.gains) == original  # nothing else moved
    before = [line for line in source.read_text().splitlines() if "=" not in line or line.split("=")[0].strip() not in changed.__dataclass_fields__]
    after = [line for line in copy.read_text().splitlines() if "=" not in line or line.split("=")[0].strip() not in changed.__dataclass_fields__]
    assert [b for b in before if not b.startswith("[gains]")] == [a for a in after if not a.startswith("[gains]")]  # comments kept


def test_gains_cli_rejects_bad_input():
    code, _, err = cli("gains", "no_such_aircraft")
    assert code == 2 and "no_such_aircraft" in err


@pytest.mark.parametrize(
    "item, message",
    [
        ("roll_kpp=1", '--set: roll_kpp: unknown key (did you mean "roll_kp"?); allowed keys: turn_ki, roll_kp'),
        ("rol_kp=0.5", '--set: rol_kp: unknown key (did you mean "roll_kp"?)'),
        ("roll_kp=-1", "--set: roll_kp: got -1; expected a number >= 0 and <= 1e+06 (1/rad)"),
        ("roll_kp=true", "--set: roll_kp: got true; expected a number"),
        ("roll_kp", "--set: roll_kp: missing; expected NAME=VALUE"),
        # the profile's own bounds: a pitch limit of 0 or beyond the vertical is no limit
        ("pitch_max_deg=0", "--set: pitch_max_deg: got 0; expected a number > 0 and < 90 (deg)"),
        ("pitch_max_deg=100", "--set: pitch_max_deg: got 100; expected a number > 0 and < 90 (deg)"),
    ],
)
def test_gains_set_is_checked_as_the_profiles_gains_are(tmp_path, item, message):
    code, out, err = cli("gains", "aerosonde", "--set", item, "--out", tmp_path)
    assert code == 2 and message in err and "Traceback" not in err, err
    assert out == "" and not any(tmp_path.iterdir())  # refused before anything is judged or written


def test_gains_write_with_a_gain_set_by_hand_says_so(tmp_path):
    profile = tmp_path / "profiles" / "aerosonde.toml"
    profile.parent.mkdir()
    shutil.copy(PROFILE_DIR / "aerosonde.toml", profile)
    code, out, err = cli("gains", profile, "--write", "--set", "roll_kp=0.5", "--out", tmp_path / "out")
    assert code == 0, out + err
    header = next(line for line in profile.read_text().splitlines() if line.startswith("[gains]"))
    assert header.endswith("# designed by `harness gains aerosonde --write` from [design], with roll_kp set by hand")
    # the shipped gains are the designed ones (test_shipped_gains_are_the_designed_gains): all but the one set by hand
    assert load_profile_file(profile).gains == dataclasses.replace(load_profile("aerosonde").gains, roll_kp=0.5)


def test_gains_cli_writes_a_report(tmp_path):
    code, out, _ = cli("gains", "aerosonde", "--out", tmp_path)
    assert code == 0 and "gains of aerosonde: PASS" in out
    report = tmp_path / "aerosonde" / "report.md"
    text = report.read_text()
    assert "![Bode](bode.png)" in text and "PASS" in text
    for png in ("bode.png", "steps.png", "linear_vs_jsbsim.png"):
        assert (tmp_path / "aerosonde" / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # every Markdown table is well formed: each row has its header's cells (a bare | would add one)
    tables = [[line for line in block.splitlines() if line.startswith("|")] for block in text.split("\n\n")]
    for rows in (t for t in tables if t):
        cells = [len(re.split(r"(?<!\\)\|", row)) for row in rows]
        assert len(set(cells)) == 1, rows[0]
    assert "closed loop \\|z\\|max" in text
    # a failing gain set exits 1 and says why
    code, out, _ = cli("gains", "aerosonde", "--out", tmp_path, "--set", f"roll_kp={load_profile('aerosonde').gains.roll_kp * 25}")
    assert code == 1 and "roll loop" in out


@pytest.mark.parametrize("name", AIRCRAFT)
def test_step_metrics_are_read_against_the_window_value(analyses, name):
    for p in analyses[name].points:
        for lp in p.loops:
            if lp.T is None:
                continue
            t = np.arange(0.0, STEP_WINDOW_S, lp.T.dt)
            y = np.asarray(ct.step_response(lp.T, t).outputs).ravel()
            # independently: the overshoot of the plotted step over its value at the window's end
            expected = max(0.0, (y.max() - y[-1]) / abs(y[-1]) * 100)
            assert lp.overshoot_pct == pytest.approx(expected, abs=1e-6)  # the same samples: rounding only
            assert lp.final_over_command == pytest.approx(y[-1])
            if lp.loop == "pitch":
                assert lp.overshoot_pct < 10.0  # once reported as 90 %, against a DC gain the window never reaches


@pytest.mark.parametrize("figure", sorted(FIGURES))
def test_the_report_plots_label_their_axes(analyses, figure):
    import matplotlib.pyplot as plt

    fig = FIGURES[figure](analyses["aerosonde"])
    axes = fig.axes
    assert axes and all(ax.get_title() for ax in axes if ax.get_subplotspec().is_first_row())
    bottom = [ax for ax in axes if ax.get_subplotspec().is_last_row()]
    first = [ax for ax in axes if ax.get_subplotspec().is_first_col()]
    assert all(ax.get_xlabel() for ax in bottom)
    assert all(ax.get_ylabel() for ax in first)
    for ax in bottom + first:  # units on every axis that is labelled
        for label in (ax.get_xlabel(), ax.get_ylabel()):
            assert not label or "(" in label, label
    if figure == "bode.png":
        # each loop's margins are drawn where they are read (bars of width 2 at the crossovers)
        bars = [line for ax in axes for line in ax.get_lines() if line.get_linewidth() == 2]
        assert len(bars) >= len(analyses["aerosonde"].points) * 3
    plt.close(fig)


def test_an_unreachable_design_target_names_its_key(analyses):
    profile = load_profile("c172p")
    model = analyses["c172p"].points[1].model
    # the c172p's pitch stiffness alone gives 5.9 rad/s: a slower pitch loop needs positive feedback
    with pytest.raises(DesignError) as err:
        design_gains(model, dataclasses.replace(profile.design, pitch_bandwidth_rad_s=3.0), profile.gains.pitch_max_deg)
    assert err.value.key == "pitch_bandwidth_rad_s" and "5.9" in err.value.expected
