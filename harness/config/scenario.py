"""Scenario files: the schema, and loading with command-line overrides.

A scenario is one TOML file (see the README's reference, generated from the
declarations below). Lengths in metres, speeds in m/s, angles in degrees in
the file; :mod:`harness.sim.setup` converts to radians and the paper's frame
once, for the run.
"""

import copy
import difflib
import math
from dataclasses import dataclass, fields, replace
from pathlib import Path

import numpy as np

from controllers.deconfliction import Roelofsen2015
from controllers.lawkit import NoParameters
from controllers.sensing import SensorParams
from harness.config.encounters import MAX_ENCOUNTER_AGENTS, Encounter, generate_agents
from harness.config.files import is_json, read_table
from harness.config.laws import DEFAULT_LAW, LawNotFound, resolve_law
from harness.config.overrides import apply_overrides
from harness.config.fleet import resolve_fleet
from harness.config.profiles import HALF_HEIGHT_PER_RADIUS, Profile
from harness.config.schema import ABSENT, INT64, NAME_DOC, NAME_PATTERN, ConfigError, Problem, build, setting
from harness.config.search import search_path
from harness.config.volumes import DEFAULT_AIRCRAFT_VOLUMES, STANDARD_VOLUMES, CustomVolume, custom_volume_problems, volume_problems

# Agent ids: no "-", which joins the two ids of a pair in recordings (a-b)
ID_PATTERN = r"[A-Za-z0-9][A-Za-z0-9_.]*"
ID_DOC = "letters, digits, _ . (no -, which joins pair names)"
DEFAULT_AIRCRAFT = "aerosonde"
MODES = ("unicycle", "6dof", "twin")  # unicycle: as written; 6dof: mapped onto aircraft; twin: both
WORLDS = ("unicycle", "6dof")  # what a mode flies: twin flies both
# Bounds that keep every figure finite: 1000 km, 10 km/s, a day (an aircraft's own airspeed
# bound is the profile's, harness.config.profiles.AIRSPEED_MAX_MPS).
FAR_M = 1e6
SPEED_MAX_MPS = 1e4
# The largest fleet, written or generated (the largest measured); a run's peak memory grows by
# about AGENT_BYTES per agent (measured 11 kB at 5000 and at 20000 agents: docs/large-fleets.md).
MAX_AGENTS = MAX_ENCOUNTER_AGENTS
AGENT_BYTES = 12_000


@dataclass(frozen=True, kw_only=True)
class Simulation:
    duration_s: float = setting(
        gt=0, le=86400, unit="s", scale="time", doc="simulated time; a whole number of law periods (`1 / sensing.rate_hz`)"
    )
    tick_rate_hz: int = setting(
        120, gt=0, le=10000, unit="Hz", doc="base tick rate: plant steps and separation samples; every other rate divides it"
    )


@dataclass(frozen=True, kw_only=True)
class Sensing:
    rate_hz: int = setting(20, gt=0, le=10000, unit="Hz", doc="sensor rate, at which the law also runs; divides `simulation.tick_rate_hz`")
    Rs_m: float = setting(30.0, gt=0, le=FAR_M, unit="m", scale="length", doc="sensing range Rs, on the surface distance d_ij")
    alpha_s_deg: float = setting(112.5, ge=90, lt=180, unit="deg", doc="half field of view alpha_s (paper: 5pi/8)")
    range_noise_m: float = setting(0.0, ge=0, le=FAR_M, unit="m", scale="length", doc="standard deviation of the measured distance's error (seeded per agent)")
    bearing_noise_deg: float = setting(0.0, ge=0, le=90, unit="deg", doc="standard deviation of the measured bearing's error (seeded per agent)")
    dropout_probability: float = setting(0.0, ge=0, lt=1, doc="probability that a detection is lost, each pair and sample independently")
    latency_s: float = setting(0.0, ge=0, le=60, unit="s", scale="time", doc="age of the measurements the law acts on, rounded to whole sensor periods")


@dataclass(frozen=True, kw_only=True)
class Law:
    """The ``[law]`` table: the law's kind, the keys every law shares (navigation), and the law's own."""

    kind: str = setting(
        DEFAULT_LAW,
        doc="the law flown (`harness reference laws`); shipped: `roelofsen2015` (Eq. 7-8) and `navigation_only` "
        "(Eq. 5-6, the no-avoidance reference)",
    )
    K_per_s: float = setting(0.6, gt=0, le=1000, unit="1/s", scale="rate", doc="heading gain K (Eq. 5, 7)")
    Kp: float = setting(20.0, ge=0, le=1e6, doc="cross-track weight Kp of the navigation function (Eq. 2)")
    Rp_m: float = setting(1.0, gt=0, le=FAR_M, unit="m", scale="length", doc="radius Rp inside which the cross-track term fades out (Eq. 2)")
    # The chosen law's own parameters (its declared dataclass), written in the same table.
    params: object = setting(Roelofsen2015(), rest=True, doc="see `harness reference --law KIND`")
    waypoint_accept_m: float = setting(1.0, gt=0, le=FAR_M, unit="m", scale="length", doc="waypoint acceptance radius (see *Waypoint acceptance*)")

    def __getattr__(self, name):
        # law.Ra_m and the like: the law's own parameters read as the table's keys
        if name != "params" and "params" in self.__dict__ and hasattr(self.params, name):
            return getattr(self.params, name)
        raise AttributeError(f"{type(self).__name__} of kind {self.__dict__.get('kind')!r} has no key {name!r}")


SHARED_LAW_KEYS = tuple(f.name for f in fields(Law) if f.name != "params")


@dataclass(frozen=True, kw_only=True)
class Agent:
    id: str = setting(pattern=ID_PATTERN, pattern_doc=ID_DOC, max_length=40, doc="unique name of the agent")
    start_m: tuple[float, float] = setting(ge=-FAR_M, le=FAR_M, unit="m", scale="length", doc="start position [east, north] in the local frame")
    heading_deg: float = setting(ge=-360, le=360, unit="deg", doc="start heading, compass: clockwise from north")
    waypoints_m: tuple[tuple[float, float], ...] = setting(
        min_items=1, max_items=10000, ge=-FAR_M, le=FAR_M, unit="m", scale="length", doc="route [[east, north], ...]; the last one is the destination"
    )
    # The envelope: may also be given once for all agents in [agent_defaults].
    radius_m: float = setting(1.0, gt=0, le=1e5, unit="m", scale="length", doc="collision radius r_i")
    v_min_mps: float = setting(0.8, gt=0, le=SPEED_MAX_MPS, unit="m/s", scale="speed", doc="minimum speed Vmin")
    v_max_mps: float = setting(1.0, gt=0, le=SPEED_MAX_MPS, unit="m/s", scale="speed", doc="maximum speed Vmax; >= v_min_mps")
    turn_rate_limit_dps: float | None = setting(
        None, gt=0, le=1e5, unit="deg/s", scale="rate", doc="turn-rate limit |u| <= u_max; absent: none (the paper's assumption)"
    )
    bank_limit_deg: float | None = setting(
        None, gt=0, lt=90, unit="deg",
        doc="bank-limited turning: |u| <= g tan(bank_limit) / v at the speed flown (g = 9.80665 m/s^2, so physical units); "
        "absent: none. The 6-DOF mapping sets it from the aircraft's bank limit (see *Scaling*)",
    )
    # The third dimension: a start altitude, a climb-rate limit and the protected cylinder's half-height.
    altitude_m: float = setting(
        0.0, ge=-1e5, le=1e5, unit="m", scale="length",
        doc="start altitude: unicycles, of the altitude state; aircraft, above the run's cruise altitude (`sixdof.altitude_m`)",
    )
    climb_max_mps: float = setting(
        0.1, gt=0, le=SPEED_MAX_MPS, unit="m/s", scale="speed",
        doc="largest vertical speed, up or down, a law's climb command is clipped to (0.1 Vmax: a 6 deg flight path); "
        "aircraft fly at most their profile's `envelope.climb_max_mps` / `descent_max_mps`",
    )
    half_height_m: float | None = setting(
        None, gt=0, le=1e5, unit="m", scale="length",
        doc="half-height h_i of the protected cylinder (radius `radius_m`): a pair is in loss of separation when closer than "
        f"r_i + r_j horizontally and h_i + h_j vertically; absent: {HALF_HEIGHT_PER_RADIUS:g} x `radius_m` for unicycles "
        "(NMAC's proportions, 100 ft over 500 ft, as the shipped aircraft profiles), the profile's "
        "`defaults.collision_half_height_m` for aircraft",
    )
    aircraft: str = setting(
        DEFAULT_AIRCRAFT, pattern=NAME_PATTERN, pattern_doc=NAME_DOC, max_length=100,
        doc="aircraft profile flown in `6dof` and `twin` modes: `D/profiles/NAME.toml` in the first directory D of the search path "
        "that holds one (the scenario's folder, `--aircraft-path`, `HARNESS_AIRCRAFT_PATH`, the package's `aircraft/`)",
    )
    profile: dict[str, dict] = setting(
        {}, doc="this agent's own overrides of its profile, `[agents.profile.<table>]` (e.g. `[agents.profile.gains]`): "
        "as `profiles.*`, and over its type's",
    )
    flown_profile: Profile | None = setting(None, derived=True)  # its aircraft's profile with every override

    def cross_checks(self):
        if self.v_max_mps < self.v_min_mps:
            yield "v_max_mps", self.v_max_mps, f"a number >= v_min_mps ({self.v_min_mps:g}) (m/s)"


def default_of(table, name: str):
    """A setting's default, as declared in its table's dataclass."""
    return next(f.default for f in fields(table) if f.name == name)


def agent_default(name: str):
    """An agent setting's default, as declared above."""
    return default_of(Agent, name)


ENVELOPE_KEYS = ("radius_m", "v_min_mps", "v_max_mps", "turn_rate_limit_dps", "bank_limit_deg", "altitude_m", "climb_max_mps", "half_height_m", "aircraft")


@dataclass(frozen=True, kw_only=True)
class BlockedRule:
    """When an agent counts as blocked in the local minimum of Sec. V."""

    weight_min: float = setting(0.05, gt=0, le=1, doc="avoidance engaged: max_j w_ij at least this")
    heading_error_min_deg: float = setting(5.0, gt=0, lt=180, unit="deg", doc="|wrap(theta_t - theta)| at least this")
    turn_rate_max_dps: float = setting(0.5, gt=0, le=1e5, unit="deg/s", scale="rate", doc="|u| at most this: the agent has stopped correcting")
    hold_s: float = setting(5.0, ge=0, le=86400, unit="s", scale="time", doc="all three must hold without a break for at least this long")


@dataclass(frozen=True, kw_only=True)
class Criteria:
    min_margin_m: float | None = setting(None, ge=-1e7, le=1e7, unit="m", scale="length", doc="pass when `min_margin_m` >= this")
    max_intrusions: int | None = setting(None, ge=0, doc="pass when `intrusions` <= this")
    all_arrive_within_s: float | None = setting(None, gt=0, le=1e7, unit="s", scale="time", doc="pass when every agent arrives by this time")
    max_blocked_s: float | None = setting(None, ge=0, le=1e7, unit="s", scale="time", doc="pass when no agent is blocked longer than this")
    min_blocked_s: float | None = setting(
        None, ge=0, le=1e7, unit="s", scale="time", doc="pass when some agent is blocked at least this long (demonstrates a deadlock)"
    )
    clear_volumes: tuple[str, ...] | None = setting(
        None, min_items=1, doc="pass when no pair entered any of these volumes (each one checked by the run: see `volumes`)",
    )


@dataclass(frozen=True, kw_only=True)
class Expect(Criteria):
    sixdof: Criteria | None = setting(
        None, doc="criteria for the aircraft (`6dof`, and the aircraft of `twin`): each key given here replaces the one above"
    )
    modes: tuple[str, ...] | None = setting(
        None, min_items=1,
        doc='the worlds `harness baseline` and the pytest plugin check this scenario in, of "unicycle", "6dof"; absent: both',
    )

    def cross_checks(self):
        for n, mode in enumerate(self.modes or ()):
            if mode not in WORLDS:
                yield f"modes[{n}]", mode, "one of " + ", ".join(f'"{w}"' for w in WORLDS)
            elif mode in self.modes[:n]:
                yield f"modes[{n}]", mode, "a world not already listed"

    def for_world(self, world: str) -> Criteria:
        """The criteria a world's run is judged by."""
        own = Criteria(**{f.name: getattr(self, f.name) for f in fields(Criteria)})
        if world != "6dof" or self.sixdof is None:
            return own
        return replace(own, **{f.name: getattr(self.sixdof, f.name) for f in fields(Criteria) if getattr(self.sixdof, f.name) is not None})


@dataclass(frozen=True, kw_only=True)
class SixDof:
    """How the scenario is flown by JSBSim aircraft (`6dof` and `twin` modes)."""

    units: str = setting(
        "paper",
        choices=("paper", "physical"),
        doc="`paper`: lengths in collision radii and speeds in Vmax, scaled per aircraft (see *Scaling*); `physical`: as written",
    )
    length_scale_m: float | None = setting(
        None, gt=0, le=1e5, unit="m", doc="metres per scenario length unit; absent: the largest `collision_radius_m` of the fleet's aircraft"
    )
    autopilot_rate_hz: int = setting(40, gt=0, le=10000, unit="Hz", doc="inner-loop rate; divides `simulation.tick_rate_hz` (the FDM rate)")
    altitude_m: float | None = setting(None, gt=0, le=30000, unit="m", doc="altitude every aircraft holds; absent: the highest profile default")
    origin_lat_deg: float = setting(46.5, ge=-80, le=80, unit="deg", doc="geodetic latitude of the local frame's origin")
    origin_lon_deg: float = setting(6.6, ge=-180, le=180, unit="deg", doc="longitude of the local frame's origin")


@dataclass(frozen=True, kw_only=True)
class Environment:
    """The air the aircraft fly in (`6dof` and `twin` modes; the unicycle is the paper's still air)."""

    wind_east_mps: float = setting(0.0, ge=-100, le=100, unit="m/s", scale="speed", doc="steady wind towards the east (where the air moves to)")
    wind_north_mps: float = setting(0.0, ge=-100, le=100, unit="m/s", scale="speed", doc="steady wind towards the north")
    turbulence_severity: int = setting(
        0, ge=0, le=7, doc="MIL-F-8785C turbulence (JSBSim milspec): 0 none, 3 moderate, 7 severe; seeded per aircraft"
    )

    @property
    def calm(self) -> bool:
        return self.wind_east_mps == 0 and self.wind_north_mps == 0 and self.turbulence_severity == 0


@dataclass(frozen=True, kw_only=True)
class Scenario:
    name: str = setting(pattern=NAME_PATTERN, pattern_doc=NAME_DOC, max_length=100, doc="run name: output goes to `OUT/<name>/`")
    description: str = setting("", max_length=1000, doc="one line shown in the report")
    seed: int = setting(0, ge=0, lt=INT64, doc="seed of the scenario's random generator")
    simulation: Simulation = setting(doc="")
    sensing: Sensing = setting(Sensing())
    law: Law = setting(Law())
    agents: tuple[Agent, ...] = setting(min_items=1, doc="")
    profiles: dict[str, dict] = setting(
        {}, doc="`[profiles.<aircraft>.<table>]`: overrides of that aircraft's profile for every agent flying it, "
        "e.g. `[profiles.aerosonde.gains]` `roll_kp = 0.7`; any key of `harness reference profile` but `name` and `model`",
    )
    aircraft_profiles: dict | None = setting(None, derived=True)  # per aircraft type: its profile with [profiles.TYPE]
    sixdof: SixDof = setting(SixDof())
    environment: Environment = setting(Environment())
    blocked: BlockedRule = setting(BlockedRule())
    volumes: tuple[str, ...] | None = setting(
        None, max_items=100,
        doc=f"the named separation volumes checked besides the collision radius, of {', '.join(STANDARD_VOLUMES)} and "
        f"`custom_volumes`; absent: {', '.join(DEFAULT_AIRCRAFT_VOLUMES)} for aircraft (`6dof`, and the aircraft of `twin`), "
        "none for unicycles (a unicycle run in paper units checks them divided by the 6-DOF length scale)",
    )
    custom_volumes: dict[str, CustomVolume] = setting(
        {}, doc="`[custom_volumes.NAME]`: a volume of your own (NAME: letters, digits, _), checked when `volumes` names it",
    )
    expect: Expect = setting(Expect())

    def cross_checks(self):
        sim, sensing = self.simulation, self.sensing
        yield from custom_volume_problems(self.custom_volumes)
        yield from volume_problems(self.volumes, self.custom_volumes)
        for prefix, criteria in (("expect", self.expect), ("expect.sixdof", self.expect.sixdof)):
            if criteria is not None and criteria.clear_volumes is not None:
                yield from volume_problems(criteria.clear_volumes, self.custom_volumes, f"{prefix}.clear_volumes")
        if sim.tick_rate_hz % sensing.rate_hz:
            yield "sensing.rate_hz", sensing.rate_hz, f"a divisor of simulation.tick_rate_hz ({sim.tick_rate_hz})"
        else:
            periods = sim.duration_s * sensing.rate_hz
            if round(periods) < 1 or abs(periods - round(periods)) > 1e-9 * max(1.0, periods):
                yield "simulation.duration_s", sim.duration_s, (
                    f"a whole number (>= 1) of law periods of {1 / sensing.rate_hz:g} s (sensing.rate_hz = {sensing.rate_hz}) (s)"
                )
        # the law's own constraints against the sensor footprint (roelofsen2015: Ra < Rs)
        footprint = SensorParams(Rs_m=sensing.Rs_m, alpha_s_rad=math.radians(sensing.alpha_s_deg))
        for name, value, expected in getattr(self.law.params, "checks", lambda sensor: ())(footprint):
            yield f"law.{name}", value, expected
        seen = set()
        for k, agent in enumerate(self.agents):
            if agent.id in seen:
                yield f"agents[{k}].id", agent.id, "an id not used by another agent"
            seen.add(agent.id)
        for a, b, gap in touching_starts(self.agents):
            yield (
                f"agents[{b}].start_m", list(self.agents[b].start_m),
                f"a start clear of agents[{a}] ({self.agents[a].id}): centres {gap:.3g} m apart, closer than r_i + r_j "
                f"({self.agents[a].radius_m + self.agents[b].radius_m:g} m): they would start in collision",
            )

    def sixdof_checks(self):
        """What only the 6-DOF world needs (a unicycle run may use any tick rate)."""
        sim, sensing, ap = self.simulation, self.sensing, self.sixdof.autopilot_rate_hz
        if sim.tick_rate_hz % ap or ap % sensing.rate_hz:
            yield Problem(
                "sixdof.autopilot_rate_hz",
                ap,
                f"a divisor of simulation.tick_rate_hz ({sim.tick_rate_hz}) and a multiple of sensing.rate_hz ({sensing.rate_hz})",
            )
        for k, agent in enumerate(self.agents):
            if agent.bank_limit_deg is not None:
                yield Problem(
                    f"agents[{k}].bank_limit_deg", agent.bank_limit_deg,
                    "absent in 6dof and twin modes: the aircraft fly their profile's bank limit (envelope.bank_max_deg)",
                )


def touching_starts(agents):
    """(a, b, centre distance) of agents whose start discs overlap (a < b)."""
    start = np.array([a.start_m for a in agents], dtype=float)
    radius = np.array([a.radius_m for a in agents], dtype=float)
    if len(agents) < 2:
        return []
    if len(agents) <= 64:  # every pair of a small fleet, without importing scipy (a quarter of a second)
        pairs = np.transpose(np.triu_indices(len(agents), 1))
    else:
        from scipy.spatial import cKDTree

        pairs = cKDTree(start).query_pairs(2.0 * float(radius.max()), output_type="ndarray")
    out = []
    for a, b in sorted(map(tuple, pairs)):
        gap = float(np.hypot(*(start[b] - start[a])))
        if gap < radius[a] + radius[b]:
            out.append((int(a), int(b), gap))
    return out


def fleet_size_limit(n: int) -> str:
    return (f"at most {MAX_AGENTS} agents, the largest fleet measured (about {AGENT_BYTES / 1000:.0f} kB per agent: "
            f"{MAX_AGENTS * AGENT_BYTES / 1e9:.2g} GB at the limit, {n * AGENT_BYTES / 1e9:.3g} GB for {n} agents)")


# -- loading --------------------------------------------------------------

def _parse_agents(raw: dict, problems: list[Problem]):
    """(agents, the key path naming each agent's aircraft); agents is None when absent."""
    defaults = raw.pop("agent_defaults", {})
    if not isinstance(defaults, dict):
        problems.append(Problem("agent_defaults", defaults, "a table"))
        defaults = {}
    for name in defaults:
        if name not in ENVELOPE_KEYS:
            close = difflib.get_close_matches(name, ENVELOPE_KEYS, n=1, cutoff=0.5)
            hint = f' (did you mean "{close[0]}"?)' if close else ""
            problems.append(
                Problem(f"agent_defaults.{name}", defaults[name], f"{hint}; allowed keys: {', '.join(ENVELOPE_KEYS)}", unknown=True)
            )
    defaults = {k: v for k, v in defaults.items() if k in ENVELOPE_KEYS}
    agents = raw.get("agents", ABSENT)
    if agents is ABSENT:
        return None, ()
    if not isinstance(agents, list) or not all(isinstance(a, dict) for a in agents) or not agents:
        problems.append(Problem("agents", agents, "one or more [[agents]] tables"))
        return (), ()
    if len(agents) > MAX_AGENTS:
        problems.append(Problem("agents", f"{len(agents)} agents", fleet_size_limit(len(agents))))
        return (), ()
    reported = set()
    parsed, aircraft_keys = [], []
    for k, table in enumerate(agents):
        merged = {**defaults, **table}
        # the profile overrides are checked against the agent's profile, once it is found
        overrides = merged.pop("profile", {})

        def key_of(name, table=table, k=k):
            from_defaults = name in ENVELOPE_KEYS and name not in table and name in defaults
            return f"agent_defaults.{name}" if from_defaults else f"agents[{k}].{name}"

        before = len(problems)
        agent = build(Agent, merged, "", problems, key_of=key_of, provided={"profile": overrides})
        # A bad value in [agent_defaults] is reported once, not once per agent.
        fresh = [p for p in problems[before:] if (p.key, repr(p.value)) not in reported]
        reported.update((p.key, repr(p.value)) for p in fresh)
        problems[before:] = fresh
        parsed.append(agent)
        aircraft_keys.append(key_of("aircraft"))
    return tuple(parsed), tuple(aircraft_keys)


def _parse_law(table, problems: list[Problem]) -> Law | None:
    """The ``[law]`` table: its kind names the law, whose declaration says which other keys it takes."""
    if not isinstance(table, dict):
        problems.append(Problem("law", table, "a table"))
        return None
    shared = {k: v for k, v in table.items() if k in SHARED_LAW_KEYS}
    own = {k: v for k, v in table.items() if k not in SHARED_LAW_KEYS}
    kind = table.get("kind", DEFAULT_LAW)
    params = None
    if isinstance(kind, str):
        try:
            resolved = resolve_law(kind)
        except LawNotFound as exc:
            problems.append(Problem("law.kind", kind, exc.expected))
        else:
            declared = [f.name for f in fields(resolved.params)]
            allowed = list(SHARED_LAW_KEYS) + declared
            if clash := [k for k in declared if k in SHARED_LAW_KEYS]:
                problems.append(Problem("law.kind", kind, f"a law whose own parameters do not redeclare the keys every law shares ({kind} declares {', '.join(clash)})"))
                return None
            for name in own:
                if name not in declared:
                    close = difflib.get_close_matches(name, allowed, n=1, cutoff=0.5)
                    hint = f' (did you mean "{close[0]}"?)' if close else ""
                    problems.append(Problem(
                        f"law.{name}", own[name],
                        f"{hint}; allowed keys: {', '.join(SHARED_LAW_KEYS)} and {kind}'s own: {', '.join(declared) or 'none'}",
                        unknown=True,
                    ))
            params = build(resolved.params, {k: v for k, v in own.items() if k in declared}, "law", problems)
    law = build(Law, shared, "law", problems, provided={"params": params})
    return law if params is not None else None


def parse_scenario(raw: dict, problems: list[Problem], search_dirs=None, recorded=None) -> Scenario | None:
    """Validate a scenario table; each agent's profile is found along ``search_dirs``
    (default ``search_path()``), or taken from ``recorded`` (a summary's ``aircraft`` table)."""
    raw = dict(raw)
    before = len(problems)
    agents, aircraft_keys = _parse_agents(raw, problems)
    raw.pop("agents", None)
    type_overrides = raw.pop("profiles", {})
    if agents is None:
        problems.append(Problem("agents", ABSENT, "one or more [[agents]] tables"))
    elif any(a is None for a in agents):
        agents = None
    law = _parse_law(raw.pop("law", {}), problems)
    # The agents merge [agent_defaults] and the law's keys depend on its kind, so both are
    # parsed above; the generic builder checks every other table (and still reports its
    # problems when those had some).
    scenario = build(
        Scenario, raw, "", problems,
        provided={"agents": agents or (), "law": law or Law(params=NoParameters()), "profiles": type_overrides},
        also_allowed=("agent_defaults",),
    )
    if agents:
        dirs = search_path() if search_dirs is None else tuple(search_dirs)
        agents, by_type = resolve_fleet(agents, aircraft_keys, type_overrides, dirs, recorded, problems)
    if agents is None or law is None or scenario is None or len(problems) > before:
        return None
    return replace(scenario, agents=agents, aircraft_profiles=by_type)


def expand_encounter(raw: dict, problems: list[Problem]) -> None:
    """Replace an ``[encounter]`` table by the agents it generates (in place)."""
    table = raw.pop("encounter")
    if "agents" in raw:
        problems.append(Problem("agents", ABSENT, "; [encounter] generates the agents, so give no [[agents]] tables", unknown=True))
        return
    if not isinstance(table, dict):
        problems.append(Problem("encounter", table, "a table"))
        return
    encounter = build(Encounter, table, "encounter", problems)
    seed = raw.get("seed", 0)
    defaults = raw.get("agent_defaults", {}) if isinstance(raw.get("agent_defaults", {}), dict) else {}
    numbers = {k: defaults.get(k, agent_default(k)) for k in ("radius_m", "v_min_mps", "v_max_mps")}
    finite = all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in numbers.values())
    if encounter is None or not isinstance(seed, int) or isinstance(seed, bool) or not 0 <= seed < INT64 or not finite:
        return  # reported above, or by the scenario's own checks
    raw["agents"] = generate_agents(encounter, seed, problems=problems, **numbers)


def scenario_from_table(raw: dict, source: str = "<table>", overrides=(), search_dirs=None, recorded=None) -> Scenario:
    """Validate a scenario given as a table (a file, a generated encounter, a summary's copy);
    its aircraft are found along ``search_dirs`` (default ``search_path()``) or in ``recorded``."""
    problems: list[Problem] = []
    raw = copy.deepcopy(raw)
    overridden = apply_overrides(raw, overrides, problems)
    if "encounter" in raw and not problems:
        expand_encounter(raw, problems)
    scenario = parse_scenario(raw, problems, search_dirs, recorded) if not problems else None
    if problems or scenario is None:
        raise ConfigError(source, problems, overridden)
    return scenario


def load_scenario(path, overrides=(), aircraft_path=()) -> Scenario:
    """Read, override and validate a scenario file; raise ConfigError listing every problem.

    Profiles are found along ``search_path(the file's folder, aircraft_path)``. A
    ``summary.json`` is accepted too: it carries its fully resolved scenario, and the
    profiles its aircraft flew (which it flies again, wherever their files are now)."""
    raw = read_table(path, "scenario (.toml) or summary (.json)")
    recorded = None
    if is_json(path):
        recorded = raw.get("aircraft")
        raw = raw.get("scenario")
        if not isinstance(raw, dict):
            raise ConfigError(str(path), [Problem("scenario", ABSENT, 'a summary.json with a "scenario" table')])
    dirs = search_path(Path(path).resolve().parent, aircraft_path)
    return scenario_from_table(raw, str(path), overrides, dirs, recorded)
