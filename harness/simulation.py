"""The lockstep world: one explicit order of operations per tick.

Per tick (integer ``tick``, time ``tick * dt``, never accumulated):
  1. the plant reports the state of all agents;
  2. separation metrics observe every candidate pair;
  3. at law steps (every ``tick_rate / sensing.rate`` ticks): waypoint
     acceptance, sensing, the law's (u, v) command, which is then held;
  4. the plant applies its envelope (speed band, turn-rate limit) and steps.
The state after the last tick is observed too, so ``n_ticks + 1`` samples
cover ``[0, duration]``.
"""

import math
from dataclasses import dataclass

import numpy as np

from aircraft.unicycle import UnicycleLimits, UnicyclePlant
from controllers.angles import wrap_angle
from controllers.deconfliction import LAWS, AvoidanceParams, DeconflictionParams
from controllers.navigation import NavigationGains, target_heading
from controllers.sensing import SensorParams, sense
from controllers.waypoints import advance_waypoints, current_leg
from harness.metrics import AgentMonitor, SeparationMonitor
from harness.neighbours import NeighbourFinder
from harness.scenario import Fleet, Scenario, fleet_of

MODES = ("unicycle",)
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


def law_params(scenario: Scenario, fleet: Fleet) -> DeconflictionParams:
    law, sensing = scenario.law, scenario.sensing
    return DeconflictionParams(
        navigation=NavigationGains(K_per_s=law.K_per_s, Kp=law.Kp, Rp_m=law.Rp_m),
        sensor=SensorParams(Rs_m=sensing.Rs_m, alpha_s_rad=math.radians(sensing.alpha_s_deg)),
        avoidance=AvoidanceParams(Ra_m=law.Ra_m, v_min_mps=fleet.v_min_mps, v_max_mps=fleet.v_max_mps),
    )


def simulate(scenario: Scenario, mode: str = "unicycle", progress=None, trace: bool = False) -> SimulationResult:
    """Fly the scenario; return the monitors (and, on request, the law-step trace)."""
    if mode not in MODES:
        raise ValueError(f"mode {mode!r}: expected one of {', '.join(MODES)}")
    fleet = fleet_of(scenario)
    n = len(fleet.ids)
    dt = scenario.dt_s
    params = law_params(scenario, fleet)
    law = LAWS[scenario.law.kind]
    plant = UnicyclePlant(
        fleet.start_m,
        fleet.theta0_rad,
        UnicycleLimits(v_min_mps=fleet.v_min_mps, v_max_mps=fleet.v_max_mps, turn_rate_max_rad_s=fleet.turn_rate_max_rad_s),
        dt,
    )
    finder = NeighbourFinder(n)
    # Dense fleets observe every pair (true minimum separations even for far
    # pairs); large fleets only pairs that could sense each other.
    pair_range_m = math.inf if finder.dense else scenario.sensing.Rs_m + 2.0 * float(fleet.radius_m.max())
    separation = SeparationMonitor(fleet.ids, fleet.radius_m, dt)
    agents = AgentMonitor(n, dt, scenario.law_every_ticks * dt, scenario.blocked)

    leg = np.zeros(n, dtype=np.int64)
    active = np.ones(n, dtype=bool)
    u_cmd = np.zeros(n)
    v_cmd = fleet.v_max_mps.copy()
    failure = None
    report_every = max(1, scenario.n_ticks // 100)
    history = Trace() if trace else None

    for tick in range(scenario.n_ticks + 1):
        state = plant.state
        q, theta = state.position_m, state.theta_rad
        bad = ~np.isfinite(q).all(axis=1) | ~np.isfinite(theta)
        if bad.any():
            failure = RunFailure(fleet.ids[int(np.argmax(bad))], tick * dt, "non-finite state (NaN or inf)")
            break
        i, j, dist = finder.pairs(q, active, pair_range_m)
        separation.observe(tick, i, j, dist)
        if tick == scenario.n_ticks:
            break
        if tick % scenario.law_every_ticks == 0:
            leg = advance_waypoints(q, leg, fleet.waypoints_m, fleet.n_waypoints, fleet.start_m, scenario.law.waypoint_accept_m)
            newly = active & (leg >= fleet.n_waypoints)
            if newly.any():
                agents.arrived(tick, newly)
                active &= ~newly
                i, j, dist = finder.pairs(q, active, pair_range_m)
            perception = sense(q, theta, fleet.radius_m, np.concatenate((i, j)), np.concatenate((j, i)), params.sensor)
            q_o, q_d = current_leg(leg, fleet.waypoints_m, fleet.n_waypoints, fleet.start_m)
            theta_t = target_heading(q, q_o, q_d, params.navigation.Kp, params.navigation.Rp_m)
            u_cmd, v_cmd, w_max = law(theta, theta_t, perception, params)
            agents.observe_law(active, wrap_angle(theta_t - theta), u_cmd, w_max)
            if history is not None:
                history.add(
                    tick, position_m=q, theta_rad=theta, theta_t_rad=theta_t, speed_cmd_mps=v_cmd,
                    turn_rate_cmd_rad_s=u_cmd, w_max=w_max, active=active,
                )
        u, v, limited = plant.step(u_cmd, v_cmd)
        step_m = np.linalg.norm(plant.state.position_m - q, axis=1)
        agents.observe_tick(active, step_m, u, limited)
        if progress is not None and tick % report_every == 0:
            progress(tick / scenario.n_ticks)
    separation.finish()
    agents.finish()
    return SimulationResult(separation, agents, fleet, failure, history)
