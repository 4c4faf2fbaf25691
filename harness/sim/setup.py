"""The run object: everything a run derives from its scenario, derived once.

:func:`prepare_run` validates a scenario for a mode (what ``harness check
--mode`` reports is exactly what ``harness run --mode`` would refuse), maps
it onto the aircraft when aircraft fly, and builds the arrays, parameters
and rates that the worlds, the recorder and the summary all read. Nothing
downstream re-derives them.
"""

import math
from dataclasses import dataclass

import numpy as np

from controllers.envelope import lateral_accel_max_mps2
from controllers.navigation import NavigationGains
from controllers.sensing import SensorErrors, SensorParams
from harness.config.laws import ResolvedLaw, resolve_law
from harness.config.profiles import Profile
from harness.config.scaling import Scaling, cruise_altitude_m, physical_scenario, scaling_of
from harness.config.scenario import HALF_HEIGHT_PER_RADIUS, MODES, WORLDS, Scenario
from harness.config.schema import ConfigError, Problem
from harness.config.volumes import CheckedVolume, checked_volumes
from harness.sim import kernels


@dataclass(frozen=True)
class Rates:
    """Integer rates: every one divides the tick rate; time is ``tick / tick_hz``, never summed."""

    tick_hz: int
    law_hz: int
    autopilot_hz: int | None  # 6-DOF only
    duration_ticks: int

    @property
    def dt_s(self) -> float:
        return 1.0 / self.tick_hz

    @property
    def law_every_ticks(self) -> int:
        return self.tick_hz // self.law_hz

    @property
    def autopilot_every_ticks(self) -> int:
        return self.tick_hz // self.autopilot_hz

    def time_s(self, tick) -> float:
        return float(tick) / self.tick_hz

    def law_ticks(self) -> range:
        """The ticks of every law step, the first at 0, the last at the end of the duration."""
        return range(0, self.duration_ticks + 1, self.law_every_ticks)


@dataclass(frozen=True, eq=False)
class AgentArrays:
    """The agents of the flown scenario as arrays, in the paper's frame (theta CCW from east)."""

    ids: tuple[str, ...]
    aircraft: tuple[str, ...]  # profile names (flown in 6-DOF)
    start_m: np.ndarray  # (N, 2)
    theta0_rad: np.ndarray  # (N,)
    waypoints_m: np.ndarray  # (N, W, 2), padded with the last waypoint
    n_waypoints: np.ndarray  # (N,)
    radius_m: np.ndarray
    v_min_mps: np.ndarray
    v_max_mps: np.ndarray
    turn_rate_max_rad_s: np.ndarray  # a fixed limit; inf where none
    lateral_accel_max_mps2: np.ndarray  # g tan(bank limit); inf where none
    accept_radius_m: np.ndarray  # waypoint acceptance, at least the turn radius (see README)
    # the third dimension
    altitude0_m: np.ndarray  # start altitude: the unicycle's altitude state; an aircraft's above the ellipsoid
    climb_max_mps: np.ndarray  # a climb command is clipped to [-descent_max, climb_max]
    descent_max_mps: np.ndarray
    half_height_m: np.ndarray  # the protected cylinder's half-height (its radius: radius_m; unicycles by default HALF_HEIGHT_PER_RADIUS of it)

    @property
    def n(self) -> int:
        return len(self.ids)

    @property
    def route_length_m(self) -> np.ndarray:
        """Length of the straight route start -> waypoints -> destination."""
        pts = np.concatenate((self.start_m[:, None, :], self.waypoints_m), axis=1)
        legs = np.linalg.norm(np.diff(pts, axis=1), axis=2)
        return legs.sum(axis=1)  # padding repeats the last point, adding 0


def heading_to_theta(heading_deg):
    """Compass heading (CW from north, deg) to the paper's theta (CCW from east, rad)."""
    return np.pi / 2 - np.radians(heading_deg)


def agent_arrays(scenario: Scenario, cruise_altitude_m: float | None = None) -> AgentArrays:
    """The runtime view; each agent's acceptance radius is at least its largest turn radius
    (``Vmax / u_max``, ``Vmax^2 / (g tan(phi_max))``): a turn-limited agent cannot hit a
    point inside its turn circle and would orbit its destination for ever.

    ``cruise_altitude_m`` (aircraft fly; ``scenario`` is the flown, physical one): every
    agent's ``altitude_m`` is an offset above it, its climb and descent limits the smaller
    of its own and its profile's, its half-height (when absent) its profile's. Without it
    (unicycles) the altitude is the agent's own, the half-height defaults to
    ``HALF_HEIGHT_PER_RADIUS`` x the radius, the proportions of the shipped aircraft profiles, so
    one file at several altitudes intrudes alike in both worlds."""
    agents = scenario.agents
    aircraft = cruise_altitude_m is not None
    climb = np.array([a.climb_max_mps for a in agents], dtype=float)
    descent = climb.copy()
    if aircraft:
        climb = np.minimum(climb, [a.flown_profile.envelope.climb_max_mps for a in agents])
        descent = np.minimum(descent, [a.flown_profile.envelope.descent_max_mps for a in agents])
    half_height = np.array([
        a.half_height_m if a.half_height_m is not None else (a.flown_profile.defaults.half_height_m if aircraft else HALF_HEIGHT_PER_RADIUS * a.radius_m) for a in agents
    ], dtype=float)
    altitude0 = np.array([a.altitude_m for a in agents], dtype=float)
    if aircraft:
        altitude0 = cruise_altitude_m + altitude0
    width = max(len(a.waypoints_m) for a in agents)
    waypoints = np.array([list(a.waypoints_m) + [a.waypoints_m[-1]] * (width - len(a.waypoints_m)) for a in agents], dtype=float)
    turn_max = np.array([math.inf if a.turn_rate_limit_dps is None else math.radians(a.turn_rate_limit_dps) for a in agents])
    accel_max = lateral_accel_max_mps2([math.nan if a.bank_limit_deg is None else math.radians(a.bank_limit_deg) for a in agents])
    v_max = np.array([a.v_max_mps for a in agents], dtype=float)
    turn_radius = np.maximum(v_max / turn_max, v_max**2 / accel_max)
    return AgentArrays(
        ids=tuple(a.id for a in agents),
        aircraft=tuple(a.aircraft for a in agents),
        start_m=np.array([a.start_m for a in agents], dtype=float),
        theta0_rad=heading_to_theta(np.array([a.heading_deg for a in agents], dtype=float)),
        waypoints_m=waypoints,
        n_waypoints=np.array([len(a.waypoints_m) for a in agents]),
        radius_m=np.array([a.radius_m for a in agents], dtype=float),
        v_min_mps=np.array([a.v_min_mps for a in agents], dtype=float),
        v_max_mps=v_max,
        turn_rate_max_rad_s=turn_max,
        lateral_accel_max_mps2=accel_max,
        accept_radius_m=np.maximum(scenario.law.waypoint_accept_m, turn_radius),
        altitude0_m=altitude0,
        climb_max_mps=climb,
        descent_max_mps=descent,
        half_height_m=half_height,
    )


@dataclass(frozen=True, eq=False)
class LawSetup:
    """The law a run flies: its function (resolved from the kind), its own parameters as
    flown, and what the harness gives every law (navigation gains, sensor footprint)."""

    kind: str
    resolved: ResolvedLaw
    params: object  # the law's declared parameters dataclass (in 6-DOF, scaled like every other key)
    navigation: NavigationGains
    sensor: SensorParams


@dataclass(frozen=True, eq=False)
class RunSetup:
    """One run: the scenario as given and as flown, and all that follows from it."""

    mode: str
    source: str
    overrides: tuple[str, ...]
    scenario: Scenario  # as given (paper units, say)
    flown: Scenario  # as flown: SI for the aircraft; the scenario itself in unicycle mode
    scaling: Scaling | None  # 6-DOF and twin
    agents: AgentArrays
    rates: Rates
    law: LawSetup
    sensor_errors: SensorErrors
    latency_steps: int  # the law acts on measurements this many sensor samples old
    altitude_m: float  # the aircraft's cruise altitude (each flies agents.altitude0_m, offset from it); 0 in a unicycle run
    profiles: tuple[Profile, ...] | None  # per agent, when aircraft fly: its profile with the scenario's overrides
    turbulence_seeds: np.ndarray  # per aircraft
    volumes: tuple[CheckedVolume, ...] = ()  # the named volumes the headed world checks, in its length unit

    @property
    def worlds(self) -> tuple[str, ...]:
        """The worlds this run flies, the one its summary heads first."""
        return {"unicycle": ("unicycle",), "6dof": ("6dof",), "twin": ("6dof", "unicycle")}[self.mode]

    @property
    def law_kind(self) -> str:
        return self.flown.law.kind

    @property
    def avoid_only_range_m(self) -> float | None:
        """The law's ``Ra_m`` when it declares one (the paper's avoidance-only range): an
        intrusion's approach is diagnosed from there, and recordings show pairs within it
        as "avoid only". None for a law without one."""
        ra = getattr(self.flown.law.params, "Ra_m", None)
        return None if ra is None else float(ra)

    @property
    def approach_m(self) -> float:
        """The surface distance from which an intrusion's approach is diagnosed: Ra, or the
        sensing range Rs for a law that declares no Ra (the whole sensed approach)."""
        ra = self.avoid_only_range_m
        return self.flown.sensing.Rs_m if ra is None else ra


def law_setup(scenario: Scenario) -> LawSetup:
    law, sensing = scenario.law, scenario.sensing
    return LawSetup(
        kind=law.kind,
        resolved=resolve_law(law.kind),
        params=law.params,
        navigation=NavigationGains(K_per_s=law.K_per_s, Kp=law.Kp, Rp_m=law.Rp_m),
        sensor=SensorParams(Rs_m=sensing.Rs_m, alpha_s_rad=math.radians(sensing.alpha_s_deg)),
    )


def _flown(scenario: Scenario, mode: str, source: str, scaling: Scaling | None) -> Scenario:
    """The scenario as the mode flies it, or a ConfigError with everything the mode cannot fly."""
    if mode == "unicycle":
        air = scenario.environment
        problems = [
            Problem(f"environment.{key}", getattr(air, key), "0 in unicycle mode (the paper's model flies in still air): fly wind and turbulence with --mode 6dof or twin")
            for key in ("wind_east_mps", "wind_north_mps", "turbulence_severity") if getattr(air, key)
        ]
        if problems:
            raise ConfigError(source, problems)
        return scenario
    problems = list(scenario.sixdof_checks())
    flown = physical_scenario(scenario, problems, scaling)
    if problems:
        raise ConfigError(source, problems)
    return flown


def prepare_run(scenario: Scenario, mode: str = "unicycle", source: str = "", overrides=()) -> RunSetup:
    """Validate ``scenario`` for ``mode`` and derive the run; raise ConfigError on what it cannot fly."""
    if mode not in MODES:
        raise ValueError(f"mode {mode!r}: expected one of {', '.join(MODES)}")
    kernels.path()  # a bad HARNESS_KERNELS is refused here, before anything is written
    aircraft = mode != "unicycle"
    scaling = scaling_of(scenario) if aircraft else None
    flown = _flown(scenario, mode, source or scenario.name, scaling)
    cruise_m = cruise_altitude_m(flown) if aircraft else None
    agents = agent_arrays(flown, cruise_m)
    sim, sensing = flown.simulation, flown.sensing
    rates = Rates(
        tick_hz=sim.tick_rate_hz,
        law_hz=sensing.rate_hz,
        autopilot_hz=flown.sixdof.autopilot_rate_hz if aircraft else None,
        duration_ticks=round(sim.duration_s * sim.tick_rate_hz),
    )
    volumes = _volumes(scenario, flown, mode, source or scenario.name)
    errors = SensorErrors(
        range_noise_m=sensing.range_noise_m, bearing_noise_rad=math.radians(sensing.bearing_noise_deg),
        dropout_probability=sensing.dropout_probability, seed=flown.seed,
    )
    return RunSetup(
        mode=mode,
        source=source,
        overrides=tuple(overrides),
        scenario=scenario,
        flown=flown,
        scaling=scaling,
        agents=agents,
        rates=rates,
        law=law_setup(flown),
        sensor_errors=errors,
        latency_steps=round(sensing.latency_s * sensing.rate_hz),
        altitude_m=cruise_m if aircraft else 0.0,
        profiles=tuple(a.flown_profile for a in flown.agents) if aircraft else None,
        # turbulence seeds, one per aircraft (JSBSim seeds every instance with 0 unless told)
        turbulence_seeds=np.random.default_rng(flown.seed).integers(1, 2**31 - 1, size=agents.n),
        volumes=volumes,
    )


def _volumes(scenario: Scenario, flown: Scenario, mode: str, source: str) -> tuple[CheckedVolume, ...]:
    """The volumes the world heading the summary checks (a unicycle's scaled from the scenario as
    given, an aircraft's in metres), and a ConfigError for an ``[expect] clear_volumes`` it does not check."""
    world = "unicycle" if mode == "unicycle" else "6dof"
    volumes = checked_volumes(scenario if world == "unicycle" else flown, world, source)
    checked = [v.name for v in volumes]
    key = "expect.sixdof.clear_volumes" if world == "6dof" and flown.expect.sixdof is not None and flown.expect.sixdof.clear_volumes else "expect.clear_volumes"
    wanted = flown.expect.for_world(world).clear_volumes or ()
    problems = [
        Problem(f"{key}[{n}]", name, f"a volume this {mode} run checks ({', '.join(checked) or 'none'}): add it to `volumes`"
                + (" (a unicycle run checks none unless told)" if world == "unicycle" and scenario.volumes is None else ""))
        for n, name in enumerate(wanted) if name not in checked
    ]
    if problems:
        raise ConfigError(source, problems)
    return volumes
