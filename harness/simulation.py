"""The lockstep world: one explicit order of operations per tick.

Per sample, one per law step (every ``tick_rate / sensing.rate`` ticks;
integer ``tick``, time ``tick * dt``, never accumulated):
  1. the world reports the state of all agents, and is checked for divergence;
  2. metrics observe the motion since the last sample and every candidate pair;
  3. waypoint acceptance, sensing (footprint, then the sensor's noise, dropout and
     latency), the law's (u, v) command, which is then held;
  4. the world advances to the next sample: the unicycle applies its envelope
     (speed band, turn-rate limit) each tick; the 6-DOF world runs its
     autopilot at its own rate and every FDM each tick.
The state after the last tick is observed too, so samples cover [0, duration].
"""

import collections
import math
import time
from dataclasses import dataclass

import numpy as np

from aircraft.jsbsim_fleet import SetupError
from controllers.angles import wrap_angle
from controllers.deconfliction import LAWS, AvoidanceParams, DeconflictionParams
from controllers.navigation import NavigationGains, target_heading
from controllers.sensing import Perception, SensorErrors, SensorParams, degrade, sense
from controllers.waypoints import advance_waypoints, current_leg
from harness.metrics import AgentMonitor, ApproachLog, InnerLoopMonitor, SeparationMonitor
from harness.neighbours import NeighbourFinder
from harness.scenario import Fleet, Scenario, fleet_of
from harness.worlds import SixDofWorld, UnicycleWorld

MODES = ("unicycle", "6dof", "twin")
WORLD_MODES = ("unicycle", "6dof")
INTEGRATOR = "exact unicycle arc per tick under zero-order-hold commands"


@dataclass(frozen=True)
class RunFailure:
    agent: str
    time_s: float
    cause: str


class Trace:
    """Time histories at law steps (for tests, plots and recordings): arrays (steps, N)."""

    FIELDS = ("position_m", "theta_rad", "theta_t_rad", "speed_cmd_mps", "turn_rate_cmd_rad_s", "w_max", "active")

    def __init__(self):
        self.tick: list[int] = []
        self._rows = {name: [] for name in self.FIELDS}

    def add(self, tick: int, **values):
        self.tick.append(tick)
        for name in self.FIELDS:
            self._rows[name].append(np.array(values[name]))

    def __getattr__(self, name):
        if name in Trace.FIELDS:
            return np.array(self._rows[name])
        raise AttributeError(name)


@dataclass(frozen=True)
class SimulationResult:
    separation: SeparationMonitor
    agents: AgentMonitor
    fleet: Fleet
    failure: RunFailure | None
    trace: Trace | None
    inner: InnerLoopMonitor | None = None
    loop_wall_s: float = 0.0  # wall time of the tick loop alone (benchmarks; never in a summary)


def law_params(scenario: Scenario, fleet: Fleet) -> DeconflictionParams:
    law, sensing = scenario.law, scenario.sensing
    return DeconflictionParams(
        navigation=NavigationGains(K_per_s=law.K_per_s, Kp=law.Kp, Rp_m=law.Rp_m),
        sensor=SensorParams(Rs_m=sensing.Rs_m, alpha_s_rad=math.radians(sensing.alpha_s_deg)),
        avoidance=AvoidanceParams(Ra_m=law.Ra_m, v_min_mps=fleet.v_min_mps, v_max_mps=fleet.v_max_mps),
    )


def _make_world(scenario: Scenario, fleet: Fleet, mode: str):
    if mode == "unicycle":
        return UnicycleWorld(scenario, fleet)
    seeds = np.random.default_rng(scenario.seed).integers(1, 2**31 - 1, size=len(fleet.ids))  # turbulence seeds, one per aircraft
    return SixDofWorld(scenario, fleet, seeds)


def simulate(scenario: Scenario, mode: str = "unicycle", progress=None, trace: bool = False, recorder=None) -> SimulationResult:
    """Fly the scenario in one world; return the monitors (and, on request, the law-step trace).

    ``scenario`` is flown as given: for the 6-DOF world pass it through
    :func:`harness.scaling.physical_scenario` first. A ``recorder``
    (:class:`harness.recording.WorldRecorder`) gets a sample at its recording's
    rate (every ``recorder.every`` ticks) and the run's events.
    """
    if mode not in WORLD_MODES:
        raise ValueError(f"mode {mode!r}: expected one of {', '.join(WORLD_MODES)}")
    fleet = fleet_of(scenario)
    n = len(fleet.ids)
    dt = scenario.dt_s
    params = law_params(scenario, fleet)
    law = LAWS[scenario.law.kind]
    history = Trace() if trace else None
    approach = ApproachLog(n, "turn-rate or bank limit" if mode == "6dof" else "turn-rate limit", dt)
    separation = SeparationMonitor(fleet.ids, fleet.radius_m, dt, approach_m=scenario.law.Ra_m, approach_log=approach)
    agents = AgentMonitor(n, dt, scenario.law_every_ticks * dt, scenario.blocked)
    try:
        world = _make_world(scenario, fleet, mode)
    except SetupError as exc:
        failure = RunFailure(exc.agent, 0.0, exc.cause)
        if recorder is not None:
            recorder.failed(0, failure)
        return SimulationResult(separation, agents, fleet, failure, history, None)
    every = scenario.law_every_ticks  # samples at the law rate; worlds step finer in between
    record_every = recorder.every if recorder is not None else every
    inner = InnerLoopMonitor(n) if mode == "6dof" else None

    finder = NeighbourFinder(n)
    # Dense fleets observe every pair (true minimum separations even for far
    # pairs); large fleets only pairs that could sense each other.
    sense_range_m = scenario.sensing.Rs_m + 2.0 * float(fleet.radius_m.max())
    pair_range_m = math.inf if finder.dense else sense_range_m
    leg = np.zeros(n, dtype=np.int64)
    leg_ends = current_leg(leg, fleet.waypoints_m, fleet.n_waypoints, fleet.start_m)  # (q_o, q_d), recomputed on leg change
    active = np.ones(n, dtype=bool)
    u_cmd = np.zeros(n)
    v_cmd = fleet.v_max_mps.copy()
    w_max = np.zeros(n)
    failure = None
    previous = None
    report_every = max(every, (scenario.n_ticks // 100) // every * every)
    sensing = scenario.sensing
    errors = SensorErrors(
        range_noise_m=sensing.range_noise_m, bearing_noise_rad=math.radians(sensing.bearing_noise_deg),
        dropout_probability=sensing.dropout_probability, seed=scenario.seed,
    )
    # the law acts on measurements this many sensor samples old; none have arrived before that
    latency_steps = round(sensing.latency_s * sensing.rate_hz)
    measured = collections.deque(maxlen=latency_steps + 1)
    nothing = Perception(*(np.zeros(0, dtype=np.int64),) * 2, *(np.zeros(0),) * 2)
    started = time.perf_counter()

    for tick in range(0, scenario.n_ticks + 1, every):
        obs = world.observe()
        diverged = world.failure(obs)
        if diverged is not None:
            failure = RunFailure(fleet.ids[diverged[0]], tick * dt, diverged[1])
            if recorder is not None:
                recorder.failed(tick, failure)
            break
        q, theta = obs.position_m, obs.theta_rad
        if previous is None:
            previous = obs
        else:
            agents.observe_motion(active, np.linalg.norm(q - previous.position_m, axis=1), obs.turn_rate_rad_s, world.limited_ticks)
            limit = fleet.turn_rate_max_rad_s if inner is None else np.minimum(fleet.turn_rate_max_rad_s, world.turn_rate_limit(obs))
            realisable = np.minimum(np.maximum(u_cmd, -limit), limit)
            lag = np.zeros(n) if inner is None else np.abs(obs.turn_rate_rad_s - realisable)
            approach.add(every, world.limited_ticks, lag, np.abs(realisable), v_cmd <= fleet.v_min_mps + 1e-9)
            if inner is not None:
                inner.observe(active, u_cmd, v_cmd, obs, world)
        i, j, dist = finder.pairs(q, active, pair_range_m)
        separation.observe(tick, tick - previous.tick, i, j, previous.position_m, q, previous.position_3d_m, obs.position_3d_m)
        previous = obs
        if tick == scenario.n_ticks:
            if recorder is not None and tick % record_every == 0:
                recorder.sample(tick, obs, active, u_cmd, v_cmd, w_max)
            break
        new_leg = advance_waypoints(
            q, leg, fleet.waypoints_m, fleet.n_waypoints, fleet.start_m, fleet.accept_radius_m, leg_ends
        )
        if not np.array_equal(new_leg, leg):
            leg = new_leg
            leg_ends = current_leg(leg, fleet.waypoints_m, fleet.n_waypoints, fleet.start_m)
        newly = active & (leg >= fleet.n_waypoints)
        if newly.any():
            agents.arrived(tick, newly)
            if recorder is not None:
                recorder.arrived(tick, newly)
            active &= ~newly
            i, j, dist = finder.pairs(q, active, pair_range_m)
        near = dist <= sense_range_m  # cheap prefilter: only these can be sensed
        si, sj = i[near], j[near]
        perception = sense(q, theta, fleet.radius_m, np.concatenate((si, sj)), np.concatenate((sj, si)), params.sensor)
        measured.append(degrade(perception, errors, tick // every))
        perception = measured[0] if len(measured) > latency_steps else nothing
        q_o, q_d = leg_ends
        theta_t = target_heading(q, q_o, q_d, params.navigation.Kp, params.navigation.Rp_m)
        u_cmd, v_cmd, w_max = law(theta, theta_t, perception, params)
        agents.observe_law(active, wrap_angle(theta_t - theta), u_cmd, w_max)
        if history is not None:
            history.add(
                tick, position_m=q, theta_rad=theta, theta_t_rad=theta_t, speed_cmd_mps=v_cmd,
                turn_rate_cmd_rad_s=u_cmd, w_max=w_max, active=active,
            )
        world.command(u_cmd, v_cmd)
        if recorder is not None:
            recorder.events(separation, world.limited_ticks > 0)
            if tick % record_every == 0:
                recorder.sample(tick, obs, active, u_cmd, v_cmd, w_max)
        if recorder is not None and record_every < every:
            held = (active, u_cmd, v_cmd, w_max)  # active changes only at law steps; the recorder copies it
            world.advance(every, on_sample=lambda o: recorder.sample(o.tick, o, *held), sample_every=record_every)
        else:
            world.advance(every)
        if progress is not None and tick % report_every == 0:
            progress(tick / scenario.n_ticks)
    loop_wall_s = time.perf_counter() - started
    separation.finish()
    agents.finish()
    if recorder is not None:
        recorder.events(separation, np.zeros(n, dtype=bool))
        recorder.finish()
    return SimulationResult(separation, agents, fleet, failure, history, inner, loop_wall_s)
