"""Inner loops: the law's unicycle command (u, v) to surfaces and throttle.

Successive loop closure in the style of Beard & McLain, vectorized over
aircraft (every parameter may be a per-aircraft array):

    bank_from_turn_rate     phi_c = atan(psi'_c V / g) + integral of the turn-rate
                            error (psi'_c = -u), within the bank and bank-rate limits
    aileron_from_roll       PI on bank error, rate damping on p
    pitch_from_altitude     PI on altitude error about the trim pitch
    elevator_from_pitch     PD (JSBSim convention: positive elevator = nose down)
    throttle_from_airspeed  PI with anti-windup (no integration into saturation)
    rudder_from_yaw_rate    yaw damper about the coordinated-turn yaw rate g sin(phi)/V

Every surface command is trim + correction: trim is the feed-forward.
"""

from dataclasses import dataclass

import numpy as np

from controllers.envelope import G_MPS2, guarded_airspeed  # noqa: F401 - the loops' guard, used here and by harness.gains
from controllers.params import as_float_arrays, require


def _clip(x, lo, hi):
    # np.clip's Python wrapper costs a few microseconds per call on small arrays
    return np.minimum(np.maximum(x, lo), hi)


@dataclass(frozen=True, eq=False)
class AutopilotGains:
    bank_max_rad: float
    bank_rate_max_rad_s: float
    turn_ki: float  # rad of bank per rad of accumulated turn-rate error (removes sideslip bias)
    roll_kp: float  # aileron per rad of bank error
    roll_ki: float  # aileron per rad s
    roll_kd: float  # aileron per rad/s of roll rate
    pitch_kp: float  # elevator per rad of pitch error
    pitch_kd: float  # elevator per rad/s of pitch rate
    pitch_max_rad: float  # pitch command limit about trim
    altitude_kp: float  # rad of pitch per m
    altitude_ki: float  # rad of pitch per m s
    airspeed_kp: float  # throttle per m/s
    airspeed_ki: float  # throttle per m
    yaw_kr: float  # rudder per rad/s of yaw-rate error

    def __post_init__(self):
        as_float_arrays(self)
        require(self, "bank_max_rad", (self.bank_max_rad > 0) & (self.bank_max_rad < np.pi / 2), "a bank limit in (0, 90) deg")
        require(self, "bank_rate_max_rad_s", self.bank_rate_max_rad_s > 0, "a bank-rate limit > 0")
        require(self, "pitch_max_rad", (self.pitch_max_rad > 0) & (self.pitch_max_rad < np.pi / 2), "a pitch limit in (0, 90) deg")
        for name in ("turn_ki", "roll_kp", "roll_ki", "roll_kd", "pitch_kp", "pitch_kd", "altitude_kp", "altitude_ki", "airspeed_kp", "airspeed_ki", "yaw_kr"):
            require(self, name, getattr(self, name) >= 0, "a gain >= 0")


@dataclass(frozen=True, eq=False)
class AutopilotState:
    """Integrators and the rate-limited bank command, per aircraft."""

    bank_cmd_rad: np.ndarray
    turn_integral: np.ndarray
    roll_integral: np.ndarray
    altitude_integral: np.ndarray
    airspeed_integral: np.ndarray



@dataclass(frozen=True, eq=False)
class Measurements:
    """What the inner loops measure, per aircraft (any object with these fields will do)."""

    altitude_m: np.ndarray
    bank_rad: np.ndarray
    pitch_rad: np.ndarray
    airspeed_mps: np.ndarray  # true airspeed
    p_rad_s: np.ndarray
    q_rad_s: np.ndarray
    r_rad_s: np.ndarray


@dataclass(frozen=True, eq=False)
class Surfaces:
    aileron: np.ndarray
    elevator: np.ndarray
    rudder: np.ndarray
    throttle: np.ndarray
    bank_limited: np.ndarray  # the bank or bank-rate limit cut the demanded bank




def heading_rate(q_rad_s, r_rad_s, bank_rad, pitch_rad):
    """psi' from body rates and attitude (Euler kinematics), rad/s clockwise."""
    return (q_rad_s * np.sin(bank_rad) + r_rad_s * np.cos(bank_rad)) / np.cos(pitch_rad)


def bank_from_turn_rate(u_rad_s, meas, V, state, gains: AutopilotGains, dt_s):
    """Coordinated-turn bank for turn rate u (paper frame: u < 0 is a right turn, positive bank).

    Returns the rate-limited bank command, the new turn-rate integral and
    where the bank or bank-rate limit cut the demand (the integral then holds).
    """
    psi_rate_cmd = -u_rad_s
    integral = state.turn_integral + (psi_rate_cmd - heading_rate(meas.q_rad_s, meas.r_rad_s, meas.bank_rad, meas.pitch_rad)) * dt_s
    demanded = np.arctan(psi_rate_cmd * V / G_MPS2) + gains.turn_ki * integral
    clipped = _clip(demanded, -gains.bank_max_rad, gains.bank_max_rad)
    step = gains.bank_rate_max_rad_s * dt_s
    bank = _clip(clipped, state.bank_cmd_rad - step, state.bank_cmd_rad + step)
    limited = bank != demanded
    return bank, np.where(limited, state.turn_integral, integral), limited


def pitch_from_altitude(altitude_ref_m, meas, state: AutopilotState, gains: AutopilotGains, dt_s):
    """Pitch deviation from trim for the altitude error (PI, no integration into the pitch limit)."""
    alt_err = altitude_ref_m - meas.altitude_m
    alt_i = state.altitude_integral + alt_err * dt_s
    pitch_raw = gains.altitude_kp * alt_err + gains.altitude_ki * alt_i
    pitch_dev = _clip(pitch_raw, -gains.pitch_max_rad, gains.pitch_max_rad)
    return pitch_dev, np.where(pitch_dev == pitch_raw, alt_i, state.altitude_integral)


def surfaces_from(bank_c, pitch_dev, v_cmd, meas, V, state: AutopilotState, gains: AutopilotGains, trim, dt_s):
    """The innermost loops: bank and pitch commands, airspeed and yaw rate to the four controls.

    Returns ``(aileron, elevator, rudder, throttle, roll_integral, airspeed_integral)``.
    """
    # aileron_from_roll
    bank_err = bank_c - meas.bank_rad
    roll_i = state.roll_integral + bank_err * dt_s
    aileron_raw = trim.aileron + gains.roll_kp * bank_err + gains.roll_ki * roll_i - gains.roll_kd * meas.p_rad_s
    aileron = _clip(aileron_raw, -1.0, 1.0)
    roll_i = np.where(aileron == aileron_raw, roll_i, state.roll_integral)  # anti-windup

    # elevator_from_pitch
    pitch_err = trim.pitch_rad + pitch_dev - meas.pitch_rad
    elevator = _clip(trim.elevator - gains.pitch_kp * pitch_err + gains.pitch_kd * meas.q_rad_s, -1.0, 1.0)

    # throttle_from_airspeed
    v_err = v_cmd - meas.airspeed_mps
    v_i = state.airspeed_integral + v_err * dt_s
    throttle_raw = trim.throttle + gains.airspeed_kp * v_err + gains.airspeed_ki * v_i
    throttle = _clip(throttle_raw, 0.0, 1.0)
    v_i = np.where(throttle == throttle_raw, v_i, state.airspeed_integral)

    # rudder_from_yaw_rate: damp r about the steady coordinated-turn body yaw rate
    r_ref = G_MPS2 * np.sin(meas.bank_rad) / V
    rudder = _clip(trim.rudder + gains.yaw_kr * (meas.r_rad_s - r_ref), -1.0, 1.0)
    return aileron, elevator, rudder, throttle, roll_i, v_i


def autopilot_step(state: AutopilotState, gains: AutopilotGains, trim, u_cmd, v_cmd, altitude_ref_m, meas, dt_s):
    """One autopilot step on ``meas`` (:class:`Measurements`)."""
    V = guarded_airspeed(meas.airspeed_mps)
    bank_c, turn_i, bank_limited = bank_from_turn_rate(u_cmd, meas, V, state, gains, dt_s)
    pitch_dev, alt_i = pitch_from_altitude(altitude_ref_m, meas, state, gains, dt_s)
    aileron, elevator, rudder, throttle, roll_i, v_i = surfaces_from(bank_c, pitch_dev, v_cmd, meas, V, state, gains, trim, dt_s)
    new_state = AutopilotState(bank_c, turn_i, roll_i, alt_i, v_i)
    return new_state, Surfaces(aileron, elevator, rudder, throttle, bank_limited)
