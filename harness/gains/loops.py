"""The inner loops as linear discrete-time systems, closed around a linear aircraft.

The controller is not re-typed here: each stage of ``controllers.autopilot``
(turn rate to bank, altitude to pitch, the surface loops) is linearized by
central differences about the trim, so the analysis sees exactly the code
that flies, at its own rate, with its own forward-Euler integrators. The
aircraft's continuous model is sampled with a zero-order hold at the
autopilot rate, which is how the harness drives JSBSim: surfaces computed
from the measurement at a sample, held until the next.

Signals carry the names of the autopilot's measurements and commands; a loop
is broken at a signal by renaming the signal's source, so its consumers read
an external input instead (loop-at-a-time margins with every other loop
closed). Perturbation variables throughout: every signal is a deviation from
the trim.
"""

import warnings
from dataclasses import dataclass

import control as ct
import numpy as np
import scipy.linalg

from aircraft.linear_model import LinearModel
from controllers.autopilot import (
    AutopilotGains, AutopilotState, Measurements, bank_from_turn_rate, guarded_airspeed, heading_rate, pitch_from_altitude, surfaces_from,
)
from aircraft.jsbsim_fleet import Trim

MEASURED = tuple(Measurements.__dataclass_fields__)


def jacobian_block(step, x0, u0, rel_step=1e-6):
    """(A, B, C, D) of ``x' = f(x, u)``, ``y = g(x, u)`` by central differences.

    ``step(x, u)`` takes (nx, m) and (nu, m) arrays, m evaluation points at
    once (the autopilot is vectorized over aircraft), and returns
    ``(x_next, y)`` as (nx, m) and (ny, m). The stages are affine apart from
    atan, sin and 1/V, so the truncation error is O(h^2), far below the
    digits reported.
    """
    x0, u0 = np.asarray(x0, float), np.asarray(u0, float)
    z0 = np.concatenate([x0, u0])
    h = rel_step * np.maximum(1.0, np.abs(z0))
    n = z0.size
    Z = np.repeat(z0[:, None], 2 * n, axis=1)
    Z[np.arange(n), np.arange(n)] += h
    Z[np.arange(n), n + np.arange(n)] -= h
    xn, y = step(Z[: x0.size], Z[x0.size :])
    xn, y = np.atleast_2d(xn), np.atleast_2d(y)
    dx = (xn[:, :n] - xn[:, n:]) / (2 * h)
    dy = (y[:, :n] - y[:, n:]) / (2 * h)
    nx = x0.size
    return dx[:, :nx], dx[:, nx:], dy[:, :nx], dy[:, nx:]


def _meas(trim_state: dict, **given):
    ones = next(iter(given.values()))
    full = {name: given.get(name, np.full_like(ones, trim_state[name])) for name in MEASURED}
    return Measurements(**full)


@dataclass(frozen=True, eq=False)
class ControllerBlocks:
    """The three autopilot stages and the turn-rate output, as discrete LTI systems."""

    turn: ct.StateSpace
    altitude: ct.StateSpace
    surfaces: ct.StateSpace
    turn_rate: ct.StateSpace  # achieved turn rate u = -psi' from the plant's states (static)


def controller_blocks(model: LinearModel, gains: AutopilotGains, dt_s: float) -> ControllerBlocks:
    t = model.trim
    trim = Trim(*(np.array([t[k]]) for k in ("throttle", "aileron", "rudder", "elevator", "pitch_rad")))
    # the bank-rate limit is inactive for small signals: start from the trim bank
    def state(**integrals):
        m = next(iter(integrals.values())).shape
        base = {k: np.zeros(m) for k in ("turn_integral", "roll_integral", "altitude_integral", "airspeed_integral")}
        return AutopilotState(bank_cmd_rad=np.full(m, t["bank_rad"]), **(base | integrals))

    def turn(x, u):
        u_cmd, bank, pitch, q, r, V = u
        meas = _meas(t, bank_rad=bank, pitch_rad=pitch, q_rad_s=q, r_rad_s=r, airspeed_mps=V)
        bank_c, turn_i, _ = bank_from_turn_rate(u_cmd, meas, guarded_airspeed(V), state(turn_integral=x[0]), gains, dt_s)
        return turn_i[None], (bank_c - t["bank_rad"])[None]

    def altitude(x, u):
        ref, h = u
        meas = _meas(t, altitude_m=h)
        pitch_dev, alt_i = pitch_from_altitude(t["altitude_m"] + ref, meas, state(altitude_integral=x[0]), gains, dt_s)
        return alt_i[None], pitch_dev[None]

    def surfaces(x, u):
        bank_c, pitch_dev, v_cmd, bank, pitch, V, p, q, r = u
        meas = _meas(t, bank_rad=bank, pitch_rad=pitch, airspeed_mps=V, p_rad_s=p, q_rad_s=q, r_rad_s=r)
        st = state(roll_integral=x[0], airspeed_integral=x[1])
        a, e, rd, th, roll_i, v_i = surfaces_from(t["bank_rad"] + bank_c, pitch_dev, t["airspeed_mps"] + v_cmd, meas, guarded_airspeed(V), st, gains, trim, dt_s)
        return np.stack([roll_i, v_i]), np.stack([a - t["aileron"], e - t["elevator"], rd - t["rudder"], th - t["throttle"]])

    def turn_rate(x, u):
        q, r, bank, pitch = u
        return np.zeros((0, u.shape[1])), -heading_rate(q, r, bank, pitch)[None]

    # (function, state size, inputs, outputs); commands are deviations from the
    # trim, measurements absolute values: each block is linearized at the trim
    specs = {
        "turn": (turn, 1, ["u_cmd", "bank_rad", "pitch_rad", "q_rad_s", "r_rad_s", "airspeed_mps"], ["bank_cmd"]),
        "altitude": (altitude, 1, ["altitude_ref_m", "altitude_m"], ["pitch_cmd"]),
        "surfaces": (surfaces, 2, ["bank_cmd", "pitch_cmd", "v_cmd", "bank_rad", "pitch_rad", "airspeed_mps", "p_rad_s", "q_rad_s", "r_rad_s"],
                     ["aileron", "elevator", "rudder", "throttle"]),
        "turn_rate": (turn_rate, 0, ["q_rad_s", "r_rad_s", "bank_rad", "pitch_rad"], ["turn_rate_rad_s"]),
    }
    blocks = {}
    for name, (fn, nx, inputs, outputs) in specs.items():
        u0 = [t[i] if i in MEASURED else 0.0 for i in inputs]
        blocks[name] = _ss(*jacobian_block(fn, np.zeros(nx), u0), inputs, outputs, dt_s, name=name)
    return ControllerBlocks(**blocks)


def _ss(A, B, C, D, inputs, outputs, dt_s, name):
    nx = A.shape[0]
    if nx == 0:
        return ct.ss([], [], [], D, dt_s, inputs=inputs, outputs=outputs, name=name)
    return ct.ss(A, B, C, D, dt_s, inputs=inputs, outputs=outputs, states=[f"{name}.x{k}" for k in range(nx)], name=name)


def sampled_plant(model: LinearModel, dt_s: float) -> ct.StateSpace:
    """The aircraft's linear model under a zero-order hold at the autopilot rate.

    The autopilot system runs inside the FDM after the motion is integrated
    and its commands act in the same frame's forces: a hold without delay
    (a controller outside the FDM would act one FDM step late, JSBSim
    integrating the motion before it recomputes the forces)."""
    plant = model.system(name="aircraft")
    A, B = plant.A, plant.B
    n, m = B.shape
    # (e^{A dt}, integral_0^dt e^{As} ds B), from one matrix exponential
    M = scipy.linalg.expm(np.block([[A, B], [np.zeros((m, n + m))]]) * dt_s)
    return ct.ss(M[:n, :n], M[:n, n:], np.eye(n), np.zeros((n, m)), dt_s,
                 inputs=plant.input_labels, outputs=plant.output_labels, states=plant.state_labels, name="aircraft")


def _renamed(sys: ct.StateSpace, outputs: dict) -> ct.StateSpace:
    names = [outputs.get(n, n) for n in sys.output_labels]
    return ct.ss(sys.A, sys.B, sys.C, sys.D, sys.dt, inputs=sys.input_labels, outputs=names, states=sys.state_labels, name=sys.name)


def closed_loop(plant, blocks: ControllerBlocks, inputs, outputs, broken=(), removed=()):
    """Plant and controller stages joined by signal name.

    ``broken``: signals whose source is renamed ``<signal>_return`` (the
    consumers then read the external input ``<signal>``); ``removed``:
    stages left out (their outputs become external inputs)."""
    parts = []
    for name in ("turn", "altitude", "surfaces", "turn_rate"):
        if name in removed:
            continue
        block = getattr(blocks, name)
        rename = {s: f"{s}_return" for s in broken if s in block.output_labels}
        parts.append(_renamed(block, rename) if rename else block)
    plant_rename = {s: f"{s}_return" for s in broken if s in plant.output_labels}
    parts.append(_renamed(plant, plant_rename) if plant_rename else plant)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # python-control warns about unused signals, which is intended here
        return ct.interconnect(parts, inplist=list(inputs), outlist=list(outputs), inputs=list(inputs), outputs=list(outputs))


def loop_transfer(plant, blocks, signal: str):
    """L at ``signal`` with all other loops closed: the return ratio, negative-feedback convention."""
    G = closed_loop(plant, blocks, [signal], [f"{signal}_return"], broken=(signal,))
    return -G


@dataclass(frozen=True)
class Margins:
    """Classical margins of a return ratio L, read off a dense frequency response.

    ``gain_margin_db`` is how much the loop gain may rise before instability
    (inf when the phase never reaches -180 deg); ``lower_gain_margin_db`` how
    much it may fall, for loops that are only conditionally stable (else
    -inf); ``phase_margin_deg`` the smallest over all gain crossovers."""

    gain_margin_db: float
    lower_gain_margin_db: float
    phase_margin_deg: float
    crossover_rad_s: float  # gain crossover of the smallest phase margin (nan: |L| never reaches 1)
    phase_crossover_rad_s: float


def frequency_response(sys: ct.StateSpace, w_rad_s: np.ndarray) -> np.ndarray:
    """The discrete SISO system's response on the unit circle at ``w_rad_s``."""
    return np.asarray(sys(np.exp(1j * w_rad_s * sys.dt))).ravel()


def frequency_grid(dt_s: float, lowest_rad_s: float = 1e-4, points: int = 6000):
    return np.logspace(np.log10(lowest_rad_s), np.log10(0.999 * np.pi / dt_s), points)


def margins(L: ct.StateSpace) -> Margins:
    """Margins of a discrete-time return ratio from its response on the unit circle.

    Not ``control.stability_margins``: on these 40 Hz loops (high order,
    poles near z = 1) it falls back to a sampled method and reported
    crossings that the frequency response does not have (a 1 deg phase
    margin on a loop whose phase stays near -90 deg)."""
    w = frequency_grid(L.dt)
    response = frequency_response(L, w)
    mag_db = 20 * np.log10(np.abs(response))
    phase = np.degrees(np.unwrap(np.angle(response)))

    def crossings(y, level):
        k = np.nonzero(np.diff(np.sign(y - level)) != 0)[0]
        frac = (level - y[k]) / (y[k + 1] - y[k])
        return k, frac

    def at(values, k, frac):
        return values[k] + frac * (values[k + 1] - values[k])

    # gain crossovers: the phase margin is the distance of the phase from -180 (mod 360)
    k, f = crossings(mag_db, 0.0)
    pm_all = (at(phase, k, f) + 180.0 + 180.0) % 360.0 - 180.0
    if len(k):
        j = int(np.argmin(np.abs(pm_all)))
        pm, wgc = float(pm_all[j]), float(np.exp(at(np.log(w), k[j], f[j])))
    else:
        pm, wgc = np.inf, np.nan
    # phase crossovers at -180 + 360 n
    upper, lower, wpc = np.inf, -np.inf, np.nan
    for n in range(int(np.floor((phase.min() + 180) / 360)), int(np.ceil((phase.max() + 180) / 360)) + 1):
        k, f = crossings(phase, -180.0 + 360.0 * n)
        for kk, ff in zip(k, f):
            gm = -float(at(mag_db, kk, ff))
            if gm >= 0 and gm < upper:
                upper, wpc = gm, float(np.exp(at(np.log(w), kk, ff)))
            elif gm < 0 and gm > lower:
                lower = gm
    return Margins(upper, lower, pm, wgc, wpc)


def bandwidth_rad_s(T: ct.StateSpace) -> float:
    """Lowest frequency where |T| falls 3 dB below its DC value (nan if it never does)."""
    w = frequency_grid(T.dt)
    mag = np.abs(frequency_response(T, w))
    dc = abs(complex(T.dcgain()))
    below = np.nonzero(mag < dc / np.sqrt(2.0))[0]
    if not len(below) or below[0] == 0:
        return float("nan")
    k = below[0] - 1
    target = np.log(dc / np.sqrt(2.0))
    frac = (target - np.log(mag[k])) / (np.log(mag[k + 1]) - np.log(mag[k]))
    return float(np.exp(np.log(w[k]) + frac * (np.log(w[k + 1]) - np.log(w[k]))))
