"""Scenario files: schema, loading, command-line overrides, and the runtime view.

A scenario is one TOML file (see the README's reference, generated from the
declarations below). Lengths in metres, speeds in m/s, angles in degrees in
the file; the runtime view converts to radians and the paper's frame once.
"""

import copy
import json
import math
import tomllib
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from harness.encounters import Encounter, generate_agents
from harness.profiles import available_profiles
from harness.schema import ABSENT, ConfigError, Problem, build, setting

NAME_PATTERN = r"[A-Za-z0-9][A-Za-z0-9_.-]*"
DEFAULT_AIRCRAFT = "aerosonde"


@dataclass(frozen=True, kw_only=True)
class Simulation:
    duration_s: float = setting(gt=0, le=86400, unit="s", doc="simulated time")
    tick_rate_hz: int = setting(
        120, gt=0, le=10000, unit="Hz", doc="base tick rate: plant steps and separation samples; every other rate divides it"
    )


@dataclass(frozen=True, kw_only=True)
class Sensing:
    rate_hz: int = setting(20, gt=0, unit="Hz", doc="sensor rate, at which the law also runs; divides `simulation.tick_rate_hz`")
    Rs_m: float = setting(30.0, gt=0, unit="m", doc="sensing range Rs, on the surface distance d_ij")
    alpha_s_deg: float = setting(112.5, ge=90, lt=180, unit="deg", doc="half field of view alpha_s (paper: 5pi/8)")
    range_noise_m: float = setting(0.0, ge=0, unit="m", doc="standard deviation of the measured distance's error (seeded per agent)")
    bearing_noise_deg: float = setting(0.0, ge=0, le=90, unit="deg", doc="standard deviation of the measured bearing's error (seeded per agent)")
    dropout_probability: float = setting(0.0, ge=0, lt=1, doc="probability that a detection is lost, each pair and sample independently")
    latency_s: float = setting(0.0, ge=0, le=60, unit="s", doc="age of the measurements the law acts on, rounded to whole sensor periods")


@dataclass(frozen=True, kw_only=True)
class Law:
    kind: str = setting(
        "roelofsen2015",
        choices=("roelofsen2015", "navigation_only"),
        doc="`roelofsen2015`: Eq. 7-8; `navigation_only`: Eq. 5-6, the no-avoidance reference",
    )
    K_per_s: float = setting(0.6, gt=0, unit="1/s", doc="heading gain K (Eq. 5, 7)")
    Kp: float = setting(20.0, ge=0, doc="cross-track weight Kp of the navigation function (Eq. 2)")
    Rp_m: float = setting(1.0, gt=0, unit="m", doc="radius Rp inside which the cross-track term fades out (Eq. 2)")
    Ra_m: float = setting(4.0, ge=0, unit="m", doc="avoidance-only range Ra (Eq. 10); must be < `sensing.Rs_m`")
    waypoint_accept_m: float = setting(1.0, gt=0, unit="m", doc="waypoint acceptance radius (see *Waypoint acceptance*)")


@dataclass(frozen=True, kw_only=True)
class Agent:
    id: str = setting(pattern=NAME_PATTERN, doc="unique name of the agent")
    start_m: tuple[float, float] = setting(unit="m", doc="start position [east, north] in the local frame")
    heading_deg: float = setting(ge=-360, le=360, unit="deg", doc="start heading, compass: clockwise from north")
    waypoints_m: tuple[tuple[float, float], ...] = setting(
        min_items=1, unit="m", doc="route [[east, north], ...]; the last one is the destination"
    )
    # The envelope: may also be given once for all agents in [agent_defaults].
    radius_m: float = setting(1.0, gt=0, unit="m", doc="collision radius r_i")
    v_min_mps: float = setting(0.8, gt=0, unit="m/s", doc="minimum speed Vmin")
    v_max_mps: float = setting(1.0, gt=0, unit="m/s", doc="maximum speed Vmax; >= v_min_mps")
    turn_rate_limit_dps: float | None = setting(
        None, gt=0, unit="deg/s", doc="turn-rate limit |u| <= u_max; absent: none (the paper's assumption)"
    )
    aircraft: str = setting(
        DEFAULT_AIRCRAFT, pattern=NAME_PATTERN, doc="aircraft profile flown in `6dof` and `twin` modes (`aircraft/profiles/`)"
    )

    def cross_checks(self):
        if self.v_max_mps < self.v_min_mps:
            yield "v_max_mps", self.v_max_mps, f"a number >= v_min_mps ({self.v_min_mps:g}) (m/s)"
        known = available_profiles()
        if self.aircraft not in known:
            yield "aircraft", self.aircraft, "one of " + ", ".join(f'"{k}"' for k in known)


def default_of(table, name: str):
    """A setting's default, as declared in its table's dataclass."""
    return next(f.default for f in fields(table) if f.name == name)


def agent_default(name: str):
    """An agent setting's default, as declared above."""
    return default_of(Agent, name)


ENVELOPE_KEYS = ("radius_m", "v_min_mps", "v_max_mps", "turn_rate_limit_dps", "aircraft")


@dataclass(frozen=True, kw_only=True)
class BlockedRule:
    """When an agent counts as blocked in the local minimum of Sec. V."""

    weight_min: float = setting(0.05, gt=0, le=1, doc="avoidance engaged: max_j w_ij at least this")
    heading_error_min_deg: float = setting(5.0, gt=0, lt=180, unit="deg", doc="|wrap(theta_t - theta)| at least this")
    turn_rate_max_dps: float = setting(0.5, gt=0, unit="deg/s", doc="|u| at most this: the agent has stopped correcting")
    hold_s: float = setting(5.0, ge=0, unit="s", doc="all three must hold without a break for at least this long")


@dataclass(frozen=True, kw_only=True)
class Expect:
    min_margin_m: float | None = setting(None, unit="m", doc="pass when `min_margin_m` >= this")
    max_intrusions: int | None = setting(None, ge=0, doc="pass when `intrusions` <= this")
    all_arrive_within_s: float | None = setting(None, gt=0, unit="s", doc="pass when every agent arrives by this time")
    max_blocked_s: float | None = setting(None, ge=0, unit="s", doc="pass when no agent is blocked longer than this")
    min_blocked_s: float | None = setting(
        None, ge=0, unit="s", doc="pass when some agent is blocked at least this long (demonstrates a deadlock)"
    )


@dataclass(frozen=True, kw_only=True)
class SixDof:
    """How the scenario is flown by JSBSim aircraft (`6dof` and `twin` modes)."""

    units: str = setting(
        "paper",
        choices=("paper", "physical"),
        doc="`paper`: lengths in collision radii and speeds in Vmax, scaled per aircraft (see *Scaling*); `physical`: as written",
    )
    length_scale_m: float | None = setting(
        None, gt=0, unit="m", doc="metres per scenario length unit; absent: the largest `collision_radius_m` of the fleet's aircraft"
    )
    autopilot_rate_hz: int = setting(40, gt=0, unit="Hz", doc="inner-loop rate; divides `simulation.tick_rate_hz` (the FDM rate)")
    altitude_m: float | None = setting(None, gt=0, unit="m", doc="altitude every aircraft holds; absent: the highest profile default")
    origin_lat_deg: float = setting(46.5, ge=-80, le=80, unit="deg", doc="geodetic latitude of the local frame's origin")
    origin_lon_deg: float = setting(6.6, ge=-180, le=180, unit="deg", doc="longitude of the local frame's origin")


@dataclass(frozen=True, kw_only=True)
class Environment:
    """The air the aircraft fly in (`6dof` and `twin` modes; the unicycle is the paper's still air)."""

    wind_east_mps: float = setting(0.0, ge=-100, le=100, unit="m/s", doc="steady wind towards the east (where the air moves to)")
    wind_north_mps: float = setting(0.0, ge=-100, le=100, unit="m/s", doc="steady wind towards the north")
    turbulence_severity: int = setting(
        0, ge=0, le=7, doc="MIL-F-8785C turbulence (JSBSim milspec): 0 none, 3 moderate, 7 severe; seeded per aircraft"
    )

    @property
    def calm(self) -> bool:
        return self.wind_east_mps == 0 and self.wind_north_mps == 0 and self.turbulence_severity == 0


@dataclass(frozen=True, kw_only=True)
class Scenario:
    name: str = setting(pattern=NAME_PATTERN, doc="run name: output goes to `OUT/<name>/`")
    description: str = setting("", doc="one line shown in the report")
    seed: int = setting(0, ge=0, doc="seed of the scenario's random generator")
    simulation: Simulation = setting(doc="")
    sensing: Sensing = setting(Sensing())
    law: Law = setting(Law())
    agents: tuple[Agent, ...] = setting(min_items=1, doc="")
    sixdof: SixDof = setting(SixDof())
    environment: Environment = setting(Environment())
    blocked: BlockedRule = setting(BlockedRule())
    expect: Expect = setting(Expect())

    def cross_checks(self):
        sim, sensing = self.simulation, self.sensing
        if sim.tick_rate_hz % sensing.rate_hz:
            yield "sensing.rate_hz", sensing.rate_hz, f"a divisor of simulation.tick_rate_hz ({sim.tick_rate_hz})"
        ticks = sim.duration_s * sim.tick_rate_hz
        if abs(ticks - round(ticks)) > 1e-6 * max(1.0, ticks):
            yield "simulation.duration_s", sim.duration_s, f"a whole number of ticks at {sim.tick_rate_hz} Hz"
        if self.law.Ra_m >= sensing.Rs_m:
            yield "law.Ra_m", self.law.Ra_m, f"a number < sensing.Rs_m ({sensing.Rs_m:g}) (m)"
        seen = set()
        for k, agent in enumerate(self.agents):
            if agent.id in seen:
                yield f"agents[{k}].id", agent.id, "an id not used by another agent"
            seen.add(agent.id)

    def sixdof_checks(self):
        """What only the 6-DOF world needs (a unicycle run may use any tick rate)."""
        sim, sensing, ap = self.simulation, self.sensing, self.sixdof.autopilot_rate_hz
        if sim.tick_rate_hz % ap or ap % sensing.rate_hz:
            yield Problem(
                "sixdof.autopilot_rate_hz",
                ap,
                f"a divisor of simulation.tick_rate_hz ({sim.tick_rate_hz}) and a multiple of sensing.rate_hz ({sensing.rate_hz})",
            )

    # -- derived values ----------------------------------------------------
    @property
    def n_ticks(self) -> int:
        return round(self.simulation.duration_s * self.simulation.tick_rate_hz)

    @property
    def dt_s(self) -> float:
        return 1.0 / self.simulation.tick_rate_hz

    @property
    def law_every_ticks(self) -> int:
        return self.simulation.tick_rate_hz // self.sensing.rate_hz


# -- loading --------------------------------------------------------------

def parse_key_path(path: str):
    """``law.K_per_s`` -> ["law", "K_per_s"]; ``agents[1].heading_deg`` or ``agents.1.heading_deg`` -> [.., 1, ..]."""
    tokens = []
    for part in path.replace("[", ".").replace("]", "").split("."):
        if not part:
            raise ValueError(path)
        tokens.append(int(part) if part.isdigit() else part)
    return tokens


def key_name(tokens) -> str:
    out = ""
    for t in tokens:
        out += f"[{t}]" if isinstance(t, int) else (f".{t}" if out else t)
    return out


def apply_overrides(raw: dict, overrides, problems: list[Problem]) -> frozenset[str]:
    """Apply ``key=value`` overrides in place; values are TOML literals (bare words read as strings)."""
    overridden = set()
    for text in overrides:
        key, sep, value_text = text.partition("=")
        try:
            tokens = parse_key_path(key.strip())
        except ValueError:
            tokens = []
        if not sep or not tokens or isinstance(tokens[0], int):
            problems.append(Problem("", ABSENT, f"--set {text!r}: expected KEY=VALUE with a key path such as law.K_per_s"))
            continue
        try:
            value = tomllib.loads(f"v = {value_text}")["v"]
        except tomllib.TOMLDecodeError:
            value = value_text
        node = raw
        for depth, token in enumerate(tokens[:-1]):
            nxt = tokens[depth + 1]
            if isinstance(token, int):
                if not isinstance(node, list) or token >= len(node):
                    size = len(node) if isinstance(node, list) else 0
                    problems.append(Problem("", ABSENT, f"--set {key}: {key_name(tokens[:depth + 1])} does not exist ({size} item(s))"))
                    node = None
                    break
                node = node[token]
            else:
                if not isinstance(node, dict):
                    node = None
                    break
                node = node.setdefault(token, [] if isinstance(nxt, int) else {})
        if node is None:
            continue
        last = tokens[-1]
        if isinstance(last, int):
            if not isinstance(node, list) or last >= len(node):
                problems.append(Problem("", ABSENT, f"--set {key}: index {last} does not exist"))
                continue
        elif not isinstance(node, dict):
            problems.append(Problem("", ABSENT, f"--set {key}: {key_name(tokens[:-1])} is not a table"))
            continue
        node[last] = value
        overridden.add(key_name(tokens))
    return frozenset(overridden)


def _parse_agents(raw: dict, problems: list[Problem]):
    defaults = raw.pop("agent_defaults", {})
    if not isinstance(defaults, dict):
        problems.append(Problem("agent_defaults", defaults, "a table"))
        defaults = {}
    for name in defaults:
        if name not in ENVELOPE_KEYS:
            problems.append(
                Problem(f"agent_defaults.{name}", defaults[name], f"; allowed keys: {', '.join(ENVELOPE_KEYS)}", unknown=True)
            )
    defaults = {k: v for k, v in defaults.items() if k in ENVELOPE_KEYS}
    agents = raw.get("agents", ABSENT)
    if agents is ABSENT:
        return None
    if not isinstance(agents, list) or not all(isinstance(a, dict) for a in agents) or not agents:
        problems.append(Problem("agents", agents, "one or more [[agents]] tables"))
        return ()
    reported = set()
    parsed = []
    for k, table in enumerate(agents):
        merged = {**defaults, **table}

        def key_of(name, table=table, k=k):
            from_defaults = name in ENVELOPE_KEYS and name not in table and name in defaults
            return f"agent_defaults.{name}" if from_defaults else f"agents[{k}].{name}"

        before = len(problems)
        agent = build(Agent, merged, "", problems, key_of=key_of)
        # A bad value in [agent_defaults] is reported once, not once per agent.
        fresh = [p for p in problems[before:] if (p.key, repr(p.value)) not in reported]
        reported.update((p.key, repr(p.value)) for p in fresh)
        problems[before:] = fresh
        parsed.append(agent)
    return tuple(parsed)


def parse_scenario(raw: dict, problems: list[Problem]) -> Scenario | None:
    raw = dict(raw)
    before = len(problems)
    agents = _parse_agents(raw, problems)
    raw.pop("agents", None)
    if agents is None:
        problems.append(Problem("agents", ABSENT, "one or more [[agents]] tables"))
    elif any(a is None for a in agents):
        agents = None
    # The agents merge [agent_defaults], so they are parsed above; the
    # generic builder checks every other table (and still reports its problems
    # when the agents had some).
    scenario = build(Scenario, raw, "", problems, provided={"agents": agents or ()}, also_allowed=("agent_defaults",))
    if agents is None or len(problems) > before:
        return None
    return scenario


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
    if encounter is None or not isinstance(seed, int) or not all(isinstance(v, (int, float)) for v in numbers.values()):
        return  # reported above, or by the scenario's own checks
    raw["agents"] = generate_agents(encounter, seed, problems=problems, **numbers)


def scenario_from_table(raw: dict, source: str = "<table>", overrides=()) -> Scenario:
    """Validate a scenario given as a table (a file, a generated encounter, a summary's copy)."""
    problems: list[Problem] = []
    raw = copy.deepcopy(raw)
    overridden = apply_overrides(raw, overrides, problems)
    if "encounter" in raw and not problems:
        expand_encounter(raw, problems)
    scenario = parse_scenario(raw, problems) if not problems else None
    if problems or scenario is None:
        raise ConfigError(source, problems, overridden)
    return scenario


def load_scenario(path, overrides=()) -> Scenario:
    """Read, override and validate a scenario file; raise ConfigError listing every problem."""
    source = str(path)
    try:
        with open(path, "rb") as fh:
            if Path(path).suffix == ".json":  # a summary.json carries its resolved scenario
                raw = json.load(fh).get("scenario")
                if not isinstance(raw, dict):
                    raise ConfigError(source, [Problem("scenario", ABSENT, "a summary.json with a \"scenario\" table")])
            else:
                raw = tomllib.load(fh)
    except FileNotFoundError:
        raise ConfigError(source, [Problem("", ABSENT, "no such file")]) from None
    except IsADirectoryError:
        raise ConfigError(source, [Problem("", ABSENT, "is a directory, expected a scenario .toml file")]) from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(source, [Problem("", ABSENT, f"not valid TOML: {exc}")]) from None
    except json.JSONDecodeError as exc:
        raise ConfigError(source, [Problem("", ABSENT, f"not valid JSON: {exc}")]) from None
    except UnicodeDecodeError:
        raise ConfigError(source, [Problem("", ABSENT, "not valid TOML: not UTF-8 text")]) from None
    return scenario_from_table(raw, source, overrides)


# -- runtime view ---------------------------------------------------------

@dataclass(frozen=True, eq=False)
class Fleet:
    """The agents of a scenario as arrays, in the paper's frame (theta CCW from east)."""

    ids: tuple[str, ...]
    start_m: np.ndarray  # (N, 2)
    theta0_rad: np.ndarray  # (N,)
    waypoints_m: np.ndarray  # (N, W, 2), padded with the last waypoint
    n_waypoints: np.ndarray  # (N,)
    radius_m: np.ndarray
    v_min_mps: np.ndarray
    v_max_mps: np.ndarray
    turn_rate_max_rad_s: np.ndarray  # inf where unlimited
    accept_radius_m: np.ndarray  # waypoint acceptance, at least the turn radius (see README)

    @property
    def route_length_m(self) -> np.ndarray:
        """Length of the straight route start -> waypoints -> destination."""
        pts = np.concatenate((self.start_m[:, None, :], self.waypoints_m), axis=1)
        legs = np.linalg.norm(np.diff(pts, axis=1), axis=2)
        return legs.sum(axis=1)  # padding repeats the last point, adding 0


def heading_to_theta(heading_deg):
    """Compass heading (CW from north, deg) to the paper's theta (CCW from east, rad)."""
    return np.pi / 2 - np.radians(heading_deg)


def fleet_of(scenario: Scenario) -> Fleet:
    """The runtime view; each agent's acceptance radius is at least its turn radius
    ``Vmax / u_max``: a turn-limited agent cannot hit a point inside its turn circle
    and would orbit its destination for ever."""
    agents = scenario.agents
    width = max(len(a.waypoints_m) for a in agents)
    waypoints = np.array([list(a.waypoints_m) + [a.waypoints_m[-1]] * (width - len(a.waypoints_m)) for a in agents], dtype=float)
    turn_max = np.array([math.inf if a.turn_rate_limit_dps is None else math.radians(a.turn_rate_limit_dps) for a in agents])
    v_max = np.array([a.v_max_mps for a in agents], dtype=float)
    return Fleet(
        ids=tuple(a.id for a in agents),
        start_m=np.array([a.start_m for a in agents], dtype=float),
        theta0_rad=heading_to_theta(np.array([a.heading_deg for a in agents], dtype=float)),
        waypoints_m=waypoints,
        n_waypoints=np.array([len(a.waypoints_m) for a in agents]),
        radius_m=np.array([a.radius_m for a in agents], dtype=float),
        v_min_mps=np.array([a.v_min_mps for a in agents], dtype=float),
        v_max_mps=v_max,
        turn_rate_max_rad_s=turn_max,
        accept_radius_m=np.maximum(scenario.law.waypoint_accept_m, v_max / turn_max),
    )


def scenario_path_name(path) -> str:
    return Path(path).stem
