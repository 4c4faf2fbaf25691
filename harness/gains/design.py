"""Inner-loop gains by successive loop closure (Beard & McLain 2012, ch. 6).

Each loop is designed on a reduced model read off the aircraft's linear
model at its design point (cruise speed, default altitude), innermost first,
to the natural frequency and damping in the profile's ``[design]`` table:

    bank      phi/da  = a_phi2 / (s (s + a_phi1))        a_phi1 = -Lp, a_phi2 = L_da
              kp = w^2 / a_phi2,  kd = (2 zeta w - a_phi1) / a_phi2,  ki = kp w / roll_integral_ratio
    turn      psi' = (g / V) phi, bank loop ideal: the turn-rate integral closes at
              w_turn = w_phi / turn_separation:  turn_ki = w_turn V / g
    pitch     pitch/de = a_pitch3 / (s^2 + a_pitch1 s + a_pitch2)  a_pitch1 = -Mq, a_pitch2 = -M_alpha, a_pitch3 = -M_de
              kp = (w^2 - a_pitch2) / a_pitch3,  kd = (2 zeta w - a_pitch1) / a_pitch3
              (JSBSim's elevator is positive nose down: hence the signs)
    altitude  h/pitch_c = K_pitch V / s with K_pitch the pitch loop's DC gain,
              w_h = w_th / altitude_separation:  kp = 2 zeta w_h / (K_pitch V),  ki = w_h^2 / (K_pitch V)
    airspeed  V/dt = a_V2 / (s + a_V1)                   a_V1 = -Xu, a_V2 = X_dt
              (the powerplant lag is left out of the reduced model, kept in the analysis)
              kp = (2 zeta w - a_V1) / a_V2,  ki = w^2 / a_V2
    yaw       rudder = kr (r - g sin(phi) / V): the smallest kr giving the Dutch-roll
              mode of the lateral model the target damping (a one-gain pole placement)

A gain a formula makes negative means the airframe already does better than
the target there (for instance the Aerosonde's own roll damping); it is set
to zero and reported. The reduced models are approximations by design: the
analysis (``harness.gains.analysis``) judges the gains on the full linear
model, sampled at the autopilot rate, and against JSBSim itself.
"""

import dataclasses
from dataclasses import dataclass

import numpy as np

from aircraft.linear_model import LinearModel
from controllers.autopilot import G_MPS2
from harness.config.profiles import Design, Gains


class DesignError(ValueError):
    """A ``[design]`` target the method cannot meet on this aircraft."""

    def __init__(self, key: str, value: float, expected: str):
        self.key, self.value, self.expected = key, value, expected
        super().__init__(f"design.{key} = {value:g}: expected {expected}")


@dataclass(frozen=True)
class ReducedModels:
    a_phi1: float
    a_phi2: float
    a_pitch1: float
    a_pitch2: float
    a_pitch3: float
    a_V1: float
    a_V2: float

    @staticmethod
    def of(model: LinearModel) -> "ReducedModels":
        i = {n: k for k, n in enumerate(model.states)}
        u = {n: k for k, n in enumerate(model.inputs)}
        A, B = model.A, model.B
        return ReducedModels(
            a_phi1=-A[i["p_rad_s"], i["p_rad_s"]],
            a_phi2=B[i["p_rad_s"], u["aileron"]],
            a_pitch1=-A[i["q_rad_s"], i["q_rad_s"]],
            a_pitch2=-A[i["q_rad_s"], i["alpha_rad"]],
            a_pitch3=-B[i["q_rad_s"], u["elevator"]],
            a_V1=-A[i["airspeed_mps"], i["airspeed_mps"]],
            a_V2=A[i["airspeed_mps"], i["thrust_lag"]],  # the throttle acts through the powerplant lag
        )


@dataclass(frozen=True)
class DesignResult:
    gains: Gains
    dutch_roll_damping_closed: float
    zeroed: tuple[str, ...]  # gains a formula made negative, set to 0
    notes: tuple[str, ...]


def dutch_roll(model: LinearModel, kr: float):
    """(damping, natural frequency) of the Dutch roll with the yaw damper at gain ``kr``.

    The lateral model under rudder = kr (r - g/V phi); the Dutch roll is its
    oscillatory pair of highest frequency."""
    lat = model.lateral()
    states, inputs = lat.state_labels, lat.input_labels
    K = np.zeros((len(inputs), len(states)))
    V = model.point.speed_mps
    K[inputs.index("rudder"), states.index("r_rad_s")] = kr
    K[inputs.index("rudder"), states.index("bank_rad")] = -kr * G_MPS2 / V
    eig = np.linalg.eigvals(lat.A + lat.B @ K)
    pair = eig[eig.imag > 1e-6]
    if not len(pair):
        return 1.0, float(np.abs(eig).max())
    lam = pair[np.argmax(pair.imag)]
    return float(-lam.real / abs(lam)), float(abs(lam))


def yaw_damper_gain(model: LinearModel, target: float, kr_max: float = 10.0):
    """Smallest kr in [0, kr_max] whose Dutch-roll damping reaches ``target`` (scan, then bisection)."""
    if dutch_roll(model, 0.0)[0] >= target:
        return 0.0
    grid = np.linspace(0.0, kr_max, 401)
    zetas = np.array([dutch_roll(model, k)[0] for k in grid])
    above = np.nonzero(zetas >= target)[0]
    if not len(above):
        best = int(np.argmax(zetas))
        raise DesignError("dutch_roll_damping", target, f"a damping the yaw damper can reach: at most {zetas[best]:.3f} (kr = {grid[best]:.3g})")
    lo, hi = grid[above[0] - 1], grid[above[0]]
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if dutch_roll(model, mid)[0] < target else (lo, mid)
    return float(hi)


def design_gains(model: LinearModel, design: Design, pitch_max_deg: float) -> DesignResult:
    r = ReducedModels.of(model)
    V = model.point.speed_mps
    zeroed, notes = [], []

    def nonneg(name, value):
        if value < 0:
            zeroed.append(name)
            return 0.0
        return float(value)

    w_phi, z_phi = design.roll_bandwidth_rad_s, design.roll_damping
    roll_kp = w_phi**2 / r.a_phi2
    roll_kd = nonneg("roll_kd", (2 * z_phi * w_phi - r.a_phi1) / r.a_phi2)
    if "roll_kd" in zeroed:
        notes.append(f"roll: the airframe's roll damping a_phi1 = {r.a_phi1:.2f} 1/s already exceeds 2 zeta w = {2 * z_phi * w_phi:.2f}")
    roll_ki = roll_kp * w_phi / design.roll_integral_ratio
    turn_ki = (w_phi / design.turn_separation) * V / G_MPS2

    w_th, z_th = design.pitch_bandwidth_rad_s, design.pitch_damping
    pitch_kp = nonneg("pitch_kp", (w_th**2 - r.a_pitch2) / r.a_pitch3)
    pitch_kd = nonneg("pitch_kd", (2 * z_th * w_th - r.a_pitch1) / r.a_pitch3)
    k_pitch = pitch_kp * r.a_pitch3 / (r.a_pitch2 + pitch_kp * r.a_pitch3)
    if k_pitch <= 0:
        raise DesignError("pitch_bandwidth_rad_s", w_th, f"more than the airframe's pitch stiffness sqrt(a_pitch2) = {np.sqrt(max(r.a_pitch2, 0)):.2f} rad/s")
    w_h = w_th / design.altitude_separation
    altitude_kp = 2 * design.altitude_damping * w_h / (k_pitch * V)
    altitude_ki = w_h**2 / (k_pitch * V)

    w_v, z_v = design.airspeed_bandwidth_rad_s, design.airspeed_damping
    airspeed_kp = nonneg("airspeed_kp", (2 * z_v * w_v - r.a_V1) / r.a_V2)
    airspeed_ki = w_v**2 / r.a_V2

    yaw_kr = yaw_damper_gain(model, design.dutch_roll_damping)
    gains = Gains(
        turn_ki=turn_ki, roll_kp=roll_kp, roll_ki=roll_ki, roll_kd=roll_kd, pitch_kp=pitch_kp, pitch_kd=pitch_kd,
        pitch_max_deg=pitch_max_deg, altitude_kp=altitude_kp, altitude_ki=altitude_ki,
        airspeed_kp=airspeed_kp, airspeed_ki=airspeed_ki, yaw_kr=yaw_kr,
    )
    return DesignResult(
        gains=rounded(gains),
        dutch_roll_damping_closed=dutch_roll(model, yaw_kr)[0],
        zeroed=tuple(zeroed),
        notes=tuple(notes),
    )


def rounded(gains: Gains, digits: int = 4) -> Gains:
    """Gains to ``digits`` significant figures: what the profile stores, so a written
    profile flies exactly the gains the analysis judged."""
    def sig(x):
        return 0.0 if x == 0 else float(f"{x:.{digits}g}")

    return dataclasses.replace(gains, **{f.name: sig(getattr(gains, f.name)) for f in dataclasses.fields(gains) if f.name != "pitch_max_deg"})
