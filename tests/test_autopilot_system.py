"""Back-to-back: the JSBSim autopilot system against its Python specification, in flight.

``controllers/autopilot_system.xml`` flies; ``controllers/autopilot.py`` is
what the gain analysis linearizes. At every autopilot step of a flight that
drives every limiter, the Python step is fed exactly what the system saw
(the attitude, rates and altitude of the frame it ran in, the airspeed of
the frame before, its own previous state) and must produce the system's
surface commands and next state.
"""

import dataclasses

import numpy as np
import pytest

from aircraft import jsbsim_autopilot as ap
from aircraft.geodesy import FT_M
from controllers.autopilot import AutopilotState, Measurements, autopilot_step
from harness.config.profiles import available_profiles

from conftest import jsbsim_fleet

# The two agree to the last bit except where libm and numpy round a sine,
# cosine or arctangent differently (1 ulp, ~1e-16 rad), which the gains carry
# into the commands and integrators at ~1e-14. A wrong sign, term or
# order of clipping shows at 1e-4 or more.
TOLERANCE = 1e-12
FRAMES_PER_STEP = 3


def _command_schedule(profile, t):
    """A flight through every limiter and the linear range between: a hard right turn
    reversed into a hard left one (bank, bank-rate and aileron limits), a speed
    demand beyond the engine (throttle at 1),
    then one below it (throttle at 0), a climb command beyond the pitch limit, a
    gentle left turn inside every limit."""
    v = profile.envelope.cruise_mps
    limit = profile.turn_rate_limit_rad_s(v)
    hard = -3.0 * limit if 2.0 <= t < 10.0 else (3.0 * limit if 10.0 <= t < 13.0 else 0.0)
    u = hard or (0.4 * limit if 36.0 <= t < 46.0 else 0.0)
    speed = v + 15.0 if 14.0 <= t < 20.0 else (v - 8.0 if 20.0 <= t < 26.0 else v)
    climb_m = 200.0 if 28.0 <= t < 34.0 else 0.0
    return u, speed, climb_m


@pytest.mark.parametrize("name", available_profiles())
def test_system_autopilot_matches_its_specification(name):
    profile, fleet = jsbsim_fleet(name)
    fdm = fleet.fdms[0]
    # a bank-rate limit 20x the aircraft's lets the bank command jump and a
    # doubled roll gain turns the jump into full aileron, so the roll loop's
    # anti-windup acts too
    flown = profile.autopilot_gains()
    gains = dataclasses.replace(flown, bank_rate_max_rad_s=20.0 * flown.bank_rate_max_rad_s, roll_kp=2.0 * flown.roll_kp)
    h_ref = float(fleet.read().altitude_m[0])
    fleet.engage_autopilot(gains, h_ref, FRAMES_PER_STEP)
    dt_ap = FRAMES_PER_STEP * fleet.dt_s
    worst = 0.0
    hit = {"aileron at a limit": 0, "bank limited": 0, "turning within limits": 0, "throttle at 1": 0, "throttle at 0": 0, "pitch limited": 0}
    for k in range(round(50.0 / dt_ap)):
        u, v, climb = _command_schedule(profile, k * dt_ap)
        fleet.command([u], [v])
        fdm[ap.ALTITUDE_REF] = h_ref + climb
        state = AutopilotState(*(np.array([fdm[ap.STATE[f]]]) for f in AutopilotState.__dataclass_fields__))
        airspeed = fdm["velocities/vt-fps"] * FT_M  # the system reads it before Auxiliary updates it
        limited_before = fdm[ap.LIMITED_STEPS]
        fleet.step(1)  # the frame the autopilot runs in
        meas = Measurements(
            bank_rad=np.array([fdm["attitude/phi-rad"]]),
            pitch_rad=np.array([fdm["attitude/theta-rad"]]),
            p_rad_s=np.array([fdm["velocities/p-rad_sec"]]),
            q_rad_s=np.array([fdm["velocities/q-rad_sec"]]),
            r_rad_s=np.array([fdm["velocities/r-rad_sec"]]),
            airspeed_mps=np.array([airspeed]),
            altitude_m=np.array([fdm["position/h-sl-ft"] * FT_M]),
        )
        expected, surfaces = autopilot_step(state, gains, fleet.trim, np.array([u]), np.array([v]), h_ref + climb, meas, dt_ap)
        got = [fdm[p] for p in ap.SURFACES] + [fdm[ap.STATE[f]] for f in AutopilotState.__dataclass_fields__]
        want = [float(getattr(surfaces, s)[0]) for s in ("aileron", "elevator", "rudder", "throttle")]
        want += [float(getattr(expected, f)[0]) for f in AutopilotState.__dataclass_fields__]
        worst = max(worst, float(np.max(np.abs(np.subtract(got, want)))))
        assert fdm[ap.LIMITED_STEPS] - limited_before == float(surfaces.bank_limited[0]), f"step {k}"
        # the commands reach the model's own FCS
        assert fdm["fcs/aileron-cmd-norm"] == fdm[ap.SURFACES[0]] and fdm["fcs/throttle-cmd-norm"] == fdm[ap.SURFACES[3]]
        hit["aileron at a limit"] += abs(surfaces.aileron[0]) == 1.0
        hit["bank limited"] += bool(surfaces.bank_limited[0])
        hit["turning within limits"] += u != 0.0 and not surfaces.bank_limited[0]
        hit["throttle at 1"] += surfaces.throttle[0] == 1.0
        hit["throttle at 0"] += surfaces.throttle[0] == 0.0
        hit["pitch limited"] += abs(expected.altitude_integral[0] - state.altitude_integral[0]) == 0.0 and climb > 0
        fleet.step(FRAMES_PER_STEP - 1)
    assert worst <= TOLERANCE
    assert all(hit.values()), f"the flight missed a limiter: {hit}"


def test_autopilot_runs_once_per_step_starting_with_the_first_frame():
    profile, fleet = jsbsim_fleet("aerosonde")
    fdm = fleet.fdms[0]
    fleet.engage_autopilot(profile.autopilot_gains(), float(fleet.read().altitude_m[0]), FRAMES_PER_STEP)
    fleet.command([-0.1], [profile.envelope.cruise_mps])
    ran = []
    for _ in range(7):
        before = fdm[ap.STATE["bank_cmd_rad"]]
        fleet.step(1)
        ran.append(fdm[ap.STATE["bank_cmd_rad"]] != before)  # a steady turn demand moves the rate-limited bank every step
    assert ran == [True, False, False, True, False, False, True]


def test_a_fleet_without_the_system_cannot_be_engaged():
    profile, bare = jsbsim_fleet("aerosonde", autopilot=False)
    assert not bare.fdms[0].get_property_manager().hasNode(ap.ENGAGED)
    with pytest.raises(RuntimeError, match="without the autopilot"):
        bare.engage_autopilot(profile.autopilot_gains(), 0.0, FRAMES_PER_STEP)
