"""Judging a set of inner-loop gains: linear margins, closed-loop speed, the law's demand, JSBSim.

At each design point (the profile's v_min, cruise and v_max at its default
altitude) the aircraft is trimmed and linearized, the autopilot's stages are
closed around it at the autopilot rate (``harness.gains.loops``), and for every
loop this reports the loop-at-a-time margins at its break point (all other
loops closed), the crossover, the closed-loop bandwidth and step metrics.
Two further checks tie the loops to their use:

* the law's time scale: the law turns at up to ``max(K, 2 Vmax / Ra)`` rad/s
  of heading-error or avoidance-command bandwidth (K for the navigation
  term; near Ra the avoidance term -pi Vmax / d changes with d at the
  closing rate 2 Vmax). The closed turn-rate loop must be ``LAW_SEPARATION``
  times faster, the loop-separation rule of successive loop closure: an
  inner loop 5x faster than the outer adds at most atan(1/5) = 11 deg of
  phase at the outer crossover, so the law sees close to the unicycle it
  was proved for.
* linear against nonlinear: the same small steps in turn rate, speed and
  altitude applied to the linear closed loop and to the JSBSim aircraft
  under the real autopilot; the largest difference over the response,
  relative to the response's peak, must stay within ``STEP_AGREEMENT``.
"""

import math
from dataclasses import dataclass

import control as ct
import numpy as np

from aircraft.linear_model import DesignPoint, LinearModel, linearize, trimmed_fleet
from controllers.autopilot import G_MPS2, AutopilotGains
from harness.gains.design import dutch_roll
from harness.gains.loops import Margins, bandwidth_rad_s, closed_loop, controller_blocks, loop_transfer, margins, sampled_plant
from harness.config.profiles import Profile
from harness.config.scenario import Law, Simulation, SixDof, agent_default, default_of

MIN_GAIN_MARGIN_DB = 6.0  # MIL-F-9490D's floor for loops below the first aeroelastic mode
MIN_PHASE_MARGIN_DEG = 45.0  # idem
LAW_SEPARATION = 5.0  # closed turn-rate bandwidth / the law's bandwidth (see the module text)
# Small-signal steps: the linear model is exact to first order in the step,
# so what is left is the model's own simplifications, the largest being the
# first-order fit of the powerplant lag (the c172p's piston engine spins up
# along an S-curve: about 10 % of a speed step's peak). 15 % of the peak
# separates that from a wrong model or a mis-signed loop, which give errors
# of 20 % to 100 %, and from a missing lag (measured: without the powerplant
# lag the speed steps differ by 14-19 % on the Aerosonde, 16-30 % on the c172p).
STEP_AGREEMENT = 0.15
# the rates a run flies by default
AUTOPILOT_RATE_HZ = default_of(SixDof, "autopilot_rate_hz")
FDM_RATE_HZ = default_of(Simulation, "tick_rate_hz")
STEP_AT_S = 1.0
STEP_WINDOW_S = 40.0

# (loop, break signal, (command, output, stages removed) of its closed loop)
LOOPS = (
    ("roll", "aileron", ("bank_cmd", "bank_rad", ("turn",))),
    ("turn rate", "bank_cmd", ("u_cmd", "turn_rate_rad_s", ())),
    ("pitch", "elevator", ("pitch_cmd", "pitch_rad", ("altitude",))),
    ("altitude", "pitch_cmd", ("altitude_ref_m", "altitude_m", ())),
    ("airspeed", "throttle", ("v_cmd", "airspeed_mps", ())),
    ("yaw damper", "rudder", None),
)


def _small_turn_rate_step(p: Profile) -> float:
    """90 % of the turn-rate step whose feed-forward bank would meet the bank-rate limit
    within one autopilot period: larger steps are rate-limited, which no linear model has."""
    bank_step = math.radians(p.envelope.bank_rate_max_dps) / AUTOPILOT_RATE_HZ
    return 0.9 * G_MPS2 * math.tan(bank_step) / p.envelope.cruise_mps


# (name, command, output, step size as a function of the profile)
STEPS = (
    ("turn rate", "u_cmd", "turn_rate_rad_s", _small_turn_rate_step),
    ("airspeed", "v_cmd", "airspeed_mps", lambda p: 1.0),
    ("altitude", "altitude_ref_m", "altitude_m", lambda p: 5.0),
)


@dataclass(frozen=True, eq=False)
class LoopResult:
    loop: str
    broken_at: str
    margins: Margins
    bandwidth_rad_s: float  # closed loop, command to output (nan: no command)
    rise_s: float  # step metrics against the response's value at the end of the window (see step_metrics)
    settling_s: float
    overshoot_pct: float
    final_over_command: float  # the unit step's response at the end of the window: < 1 where the loop keeps an error
    L: ct.StateSpace  # the return ratio at the break point
    T: ct.StateSpace | None  # the closed loop, command to output

    @property
    def passed(self) -> bool:
        m = self.margins
        return m.gain_margin_db >= MIN_GAIN_MARGIN_DB and m.lower_gain_margin_db <= -MIN_GAIN_MARGIN_DB and m.phase_margin_deg >= MIN_PHASE_MARGIN_DEG


@dataclass(frozen=True, eq=False)
class StepComparison:
    name: str
    size: float
    t_s: np.ndarray
    linear: np.ndarray
    nonlinear: np.ndarray

    @property
    def error(self) -> float:
        """Largest |nonlinear - linear| over the window, relative to the linear peak."""
        return float(np.max(np.abs(self.nonlinear - self.linear)) / np.max(np.abs(self.linear)))

    @property
    def passed(self) -> bool:
        return self.error <= STEP_AGREEMENT


@dataclass(frozen=True)
class LawCheck:
    law_bandwidth_rad_s: float
    K_per_s: float
    avoidance_rate_rad_s: float  # 2 Vmax / Ra
    turn_bandwidth_rad_s: float
    avoidance_turn_rate_rad_s: float  # pi Vmax / Ra, the avoidance command at Ra
    turn_rate_limit_rad_s: float

    @property
    def ratio(self) -> float:
        return self.turn_bandwidth_rad_s / self.law_bandwidth_rad_s

    @property
    def passed(self) -> bool:
        return self.ratio >= LAW_SEPARATION


@dataclass(frozen=True, eq=False)
class PointResult:
    point: DesignPoint
    model: LinearModel
    max_pole_magnitude: float  # closed loop, discrete: < 1 is stable
    loops: tuple[LoopResult, ...]
    dutch_roll_damping: float
    law: LawCheck
    steps: tuple[StepComparison, ...]

    @property
    def stable(self) -> bool:
        return self.max_pole_magnitude < 1.0

    @property
    def passed(self) -> bool:
        return self.stable and self.law.passed and all(lp.passed for lp in self.loops) and all(s.passed for s in self.steps)


@dataclass(frozen=True, eq=False)
class GainAnalysis:
    profile: Profile
    gains: AutopilotGains
    points: tuple[PointResult, ...]

    @property
    def passed(self) -> bool:
        return all(p.passed for p in self.points)

    def failures(self) -> list[str]:
        out = []
        for p in self.points:
            at = f"{p.point.speed_mps:g} m/s"
            if not p.stable:
                out.append(f"{at}: closed loop unstable (largest pole |z| = {p.max_pole_magnitude:.5f})")
            for lp in p.loops:
                if not lp.passed:
                    m = lp.margins
                    out.append(
                        f"{at}: {lp.loop} loop (at {lp.broken_at}) margins GM {m.gain_margin_db:.1f} dB / {m.lower_gain_margin_db:.1f} dB, "
                        f"PM {m.phase_margin_deg:.1f} deg; need >= {MIN_GAIN_MARGIN_DB:g} dB and >= {MIN_PHASE_MARGIN_DEG:g} deg"
                    )
            if not p.law.passed:
                out.append(f"{at}: turn-rate loop only {p.law.ratio:.2f}x the law's bandwidth (need >= {LAW_SEPARATION:g})")
            for s in p.steps:
                if not s.passed:
                    out.append(f"{at}: {s.name} step, linear and JSBSim differ by {100 * s.error:.1f} % of the peak (bound {100 * STEP_AGREEMENT:g} %)")
        return out


def design_points(profile: Profile) -> tuple[DesignPoint, ...]:
    """The speed band's ends and the cruise speed, at the default altitude."""
    e, h = profile.envelope, profile.defaults.altitude_m
    return tuple(DesignPoint(v, h) for v in (e.v_min_mps, e.cruise_mps, e.v_max_mps))


def law_demand(profile: Profile):
    """(K, 2 Vmax / Ra, pi Vmax / Ra) for the paper's defaults flown by this aircraft (harness.config.scaling)."""
    length, speed = profile.defaults.collision_radius_m, profile.envelope.cruise_mps
    law = Law()
    v_max = agent_default("v_max_mps") * speed
    K = law.K_per_s * speed / length
    Ra = law.Ra_m * length
    return K, 2.0 * v_max / Ra, math.pi * v_max / Ra


def step_metrics(T: ct.StateSpace, t_s: np.ndarray) -> tuple[float, float, float, float]:
    """(rise s, 2 % settling s, overshoot %, final value) of a unit step, against the response's
    value at the end of the window, not the DC gain: a slow mode the window never reaches
    (the pitch loop's, with the altitude loop open) would make a DC-gain overshoot meaningless."""
    y = np.asarray(ct.step_response(T, t_s).outputs).ravel()
    final = float(y[-1])
    info = ct.step_info(y, T=t_s, yfinal=final)
    return float(info["RiseTime"]), float(info["SettlingTime"]), float(info["Overshoot"]), final


def linear_step(T: ct.StateSpace, size: float, t_s: np.ndarray) -> np.ndarray:
    u = np.where(t_s >= STEP_AT_S - 1e-9, size, 0.0)
    return np.asarray(ct.forced_response(T, t_s, u).outputs).ravel()


def nonlinear_steps(profile: Profile, gains: AutopilotGains, point: DesignPoint, sizes: dict, t_s: np.ndarray) -> dict:
    """Each of ``STEPS`` (name -> size) flown on the trimmed JSBSim aircraft under its
    autopilot system, at each autopilot sample.

    Taken as the difference between a flight with the step and one without:
    a trim is steady only to JSBSim's trim tolerance, and the slow drift it
    leaves is the same in both flights (superposition holds for small signals).
    The flight without a step is the same for every step, so it is flown once."""
    unstepped = _fly(profile, gains, point, None, 0.0, t_s)
    return {
        name: _fly(profile, gains, point, command, sizes[name], t_s)[output] - unstepped[output]
        for name, command, output, _ in STEPS
    }


def _fly(profile: Profile, gains: AutopilotGains, point: DesignPoint, command: str | None, size: float, t_s: np.ndarray) -> dict:
    """Every step output (name -> deviation from trim) of one flight stepping ``command`` by ``size``."""
    ap_every = FDM_RATE_HZ // AUTOPILOT_RATE_HZ
    fleet = trimmed_fleet(profile.jsbsim_model(), point, 1.0 / FDM_RATE_HZ)
    state = fleet.read()
    ref = {"u_cmd": 0.0, "v_cmd": point.speed_mps, "altitude_ref_m": float(state.altitude_m[0])}
    fleet.engage_autopilot(gains, ref["altitude_ref_m"], ap_every)
    outputs = [output for _, _, output, _ in STEPS]
    y0 = {y: float(getattr(state, y)[0]) for y in outputs}
    out = {y: np.empty(len(t_s)) for y in outputs}
    stepped = None
    for k, t in enumerate(t_s):
        now = command is not None and t >= STEP_AT_S - 1e-9
        if now is not stepped:  # the command changes once, at the step
            cmd = dict(ref)
            if now:
                cmd[command] += size
            fleet.command([cmd["u_cmd"]], [cmd["v_cmd"]])
            fleet.set_altitude_ref([cmd["altitude_ref_m"]])
            stepped = now
        # sampled where the linear loop is: in the frame the autopilot runs in, before its command acts
        fleet.step(1)
        state = fleet.read()
        for y in outputs:
            out[y][k] = float(getattr(state, y)[0]) - y0[y]
        fleet.step(ap_every - 1)
    return out


def analyse_point(profile: Profile, gains: AutopilotGains, point: DesignPoint) -> PointResult:
    dt = 1.0 / AUTOPILOT_RATE_HZ
    model = linearize(profile.jsbsim_model(), point, 1.0 / FDM_RATE_HZ)
    blocks = controller_blocks(model, gains, dt)
    plant = sampled_plant(model, dt)
    t_s = np.arange(0.0, STEP_WINDOW_S, dt)

    loops = []
    for loop, signal, closed in LOOPS:
        L = loop_transfer(plant, blocks, signal)
        m = margins(L)
        bw = rise = settle = over = final = float("nan")
        T = None
        if closed is not None:
            command, output, removed = closed
            T = closed_loop(plant, blocks, [command], [output], removed=removed)
            bw = bandwidth_rad_s(T)
            rise, settle, over, final = step_metrics(T, t_s)
        loops.append(LoopResult(loop, signal, m, bw, rise, settle, over, final, L, T))

    full = closed_loop(plant, blocks, ["u_cmd", "v_cmd", "altitude_ref_m"], ["turn_rate_rad_s", "airspeed_mps", "altitude_m"])
    max_pole = float(np.abs(np.linalg.eigvals(full.A)).max())
    dutch = dutch_roll(model, float(gains.yaw_kr))[0]  # the yaw damper's design quantity

    K, avoid_rate, avoid_turn = law_demand(profile)
    turn_bw = next(lp.bandwidth_rad_s for lp in loops if lp.loop == "turn rate")
    law = LawCheck(max(K, avoid_rate), K, avoid_rate, turn_bw, avoid_turn, profile.turn_rate_limit_rad_s(point.speed_mps))

    # each step's closed loop is its loop's, above
    closed_of = {lp.loop: lp.T for lp in loops}
    sizes = {name: size_of(profile) for name, _, _, size_of in STEPS}
    flown = nonlinear_steps(profile, gains, point, sizes, t_s)
    steps = [StepComparison(name, sizes[name], t_s, linear_step(closed_of[name], sizes[name], t_s), flown[name]) for name, _, _, _ in STEPS]
    return PointResult(point, model, max_pole, tuple(loops), float(dutch), law, tuple(steps))


def analyse(profile: Profile, gains: AutopilotGains | None = None, progress=None) -> GainAnalysis:
    gains = gains or profile.autopilot_gains()
    points = []
    todo = design_points(profile)
    for k, point in enumerate(todo):
        points.append(analyse_point(profile, gains, point))
        if progress:
            progress((k + 1) / len(todo))
    return GainAnalysis(profile, gains, tuple(points))
