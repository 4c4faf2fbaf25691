"""JSBSim aircraft under the inner loops: frame, trim, steps, straight flight, failures."""

import math

import numpy as np
import pytest

from aircraft.geodesy import LocalFrame, geodetic_to_ecef
from aircraft.jsbsim_fleet import JSBSimFleet
from controllers.autopilot import G_MPS2
from harness.config.profiles import available_profiles, load_profile

from conftest import jsbsim_fleet

AIRCRAFT = available_profiles()


def _fly(profile, fleet, u_of_t, v_of_t, seconds, ap_hz=40):
    """Engage the autopilots, command (u, v) at the autopilot rate; return times and states."""
    every = 120 // ap_hz  # the fleets of conftest.jsbsim_fleet step at 120 Hz
    dt = every / 120
    h_ref = fleet.read().altitude_m.copy()
    fleet.engage_autopilot(profile.autopilot_gains(), h_ref, every)
    log = []
    for k in range(round(seconds / dt)):
        t = k * dt
        fleet.command(u_of_t(t), v_of_t(t))
        fleet.step(every)
        log.append((t + dt, fleet.read()))
    return h_ref, log


@pytest.mark.parametrize("name", AIRCRAFT)
def test_start_pose_lands_where_the_scenario_put_it(name):
    # 15 km east of the origin the local normal tilts by 0.13 deg: the adapter
    # must place the aircraft by the frame, not by a flat-earth offset.
    _, fleet = jsbsim_fleet(name, starts=((0.0, 0.0), (15000.0, -4000.0)), headings_deg=(90.0, 0.0))
    s = fleet.read()
    np.testing.assert_allclose(s.position_enu_m[:, :2], [[0.0, 0.0], [15000.0, -4000.0]], atol=0.01)  # trim moves nothing
    np.testing.assert_allclose(s.altitude_m, load_profile(name).defaults.altitude_m, atol=0.01)
    # headings in the frame: east is theta = 0, north is theta = pi/2 (within the trim's sideslip)
    np.testing.assert_allclose(s.theta_rad, [0.0, math.pi / 2], atol=math.radians(0.2))


def test_local_frame_round_trip():
    frame = LocalFrame(46.5, 6.6, 0.0)
    enu = np.array([[1000.0, -2000.0, 1500.0], [-50000.0, 30000.0, 300.0]])
    lat, lon, h = frame.enu_to_geodetic(enu)
    back = frame.ecef_to_enu(geodetic_to_ecef(np.radians(lat), np.radians(lon), h))
    np.testing.assert_allclose(back, enu, atol=1e-6)  # 5 fixed-point iterations: ~1e-9 m


@pytest.mark.parametrize("name", AIRCRAFT)
def test_straight_level_flight_holds_heading_altitude_and_speed(name):
    profile, fleet = jsbsim_fleet(name)
    v = profile.envelope.cruise_mps
    h_ref, log = _fly(profile, fleet, lambda t: np.zeros(1), lambda t: np.array([v]), 60.0)
    late = [s for t, s in log if t >= 10.0]
    alt = np.array([s.altitude_m[0] for s in late]) - h_ref[0]
    speed = np.array([s.airspeed_mps[0] for s in late])
    theta = np.array([s.theta_rad[0] for s in late])
    # a trimmed start held by the loops: metre-level altitude, tenth-of-m/s speed, sub-degree heading
    assert np.abs(alt).max() < 1.0
    assert np.abs(speed - v).max() < 0.2
    assert np.degrees(np.abs(theta)).max() < 0.5


@pytest.mark.parametrize("name", AIRCRAFT)
def test_turn_rate_step_settles_to_the_coordinated_turn(name):
    # Step to half the aircraft's turn-rate limit (a right turn: u < 0).
    profile, fleet = jsbsim_fleet(name)
    v = profile.envelope.cruise_mps
    u_step = -0.5 * profile.turn_rate_limit_rad_s(v)
    h_ref, log = _fly(profile, fleet, lambda t: np.array([u_step if t >= 5.0 else 0.0]), lambda t: np.array([v]), 35.0)
    t = np.array([t for t, _ in log])
    u = np.array([s.turn_rate_rad_s[0] for _, s in log])
    bank = np.array([s.bank_rad[0] for _, s in log])
    alt = np.array([s.altitude_m[0] for _, s in log]) - h_ref[0]
    settled = t >= 5.0 + SETTLE_TURN_S
    # settled: within 5 % of the command (the bank loop's integrator removes the rest)
    assert np.abs(u[settled] - u_step).max() < 0.05 * abs(u_step)
    # and near the coordinated-turn bank atan(psi' V / g): within 1.5 deg, the residual
    # sideslip and speed change of a real turn (measured 1.0 deg on the aerosonde)
    assert np.degrees(np.abs(bank[settled] - math.atan(-u_step * v / G_MPS2))).max() < 1.5
    assert np.abs(alt).max() < 3.0  # altitude held through the roll-in


@pytest.mark.parametrize("name", AIRCRAFT)
def test_speed_step_settles(name):
    profile, fleet = jsbsim_fleet(name)
    v = profile.envelope.cruise_mps
    dv = 0.1 * v
    h_ref, log = _fly(profile, fleet, lambda t: np.zeros(1), lambda t: np.array([v + (dv if t >= 5.0 else 0.0)]), 45.0)
    t = np.array([t for t, _ in log])
    speed = np.array([s.airspeed_mps[0] for _, s in log])
    settled = t >= 5.0 + SETTLE_SPEED_S
    assert np.abs(speed[settled] - (v + dv)).max() < 0.05 * dv  # within 5 % of the step
    assert speed.max() < v + 1.1 * dv  # overshoot under 10 %


# Settling times the loops are designed to (the law's time scale is tens of seconds).
SETTLE_TURN_S = 10.0
SETTLE_SPEED_S = 25.0


def test_a_missing_model_is_a_setup_error_naming_the_aircraft():
    from aircraft.jsbsim_fleet import JSBSimModel, SetupError

    with pytest.raises(SetupError) as err:
        JSBSimFleet(["ghost"], [JSBSimModel("no_such_model")], LocalFrame(46.5, 6.6, 0.0), [[0.0, 0.0]], 1000.0, [np.pi / 2], [25.0], 1 / 120, [1])
    assert err.value.agent == "ghost" and "no_such_model" in err.value.cause
