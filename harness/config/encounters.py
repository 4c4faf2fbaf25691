"""Encounters: generated agents, as raw scenario tables (validated like any file).

A scenario file may give an ``[encounter]`` table instead of ``[[agents]]``
(see the README's reference): the agents are generated from it and the
scenario's ``seed`` when the file is loaded, after ``--set`` overrides, so
``--set encounter.angle_deg=45`` or ``--set seed=7`` changes the encounter.
Geometry in scenario units (the paper's, by default), east-north:

  head_on          two agents 2 d apart on one line, flying at each other
  crossing         two tracks meeting at ``angle_deg`` (0: same direction,
                   90: perpendicular, 180: head-on), both d from the point
  overtaking       one line; the rear agent d behind a front agent that flies
                   at (1 - speed_difference) of the rear's speed band
  circle           ``n_agents`` on a circle of radius d, each to its antipode
  random_airspace  ``n_agents`` in a square arena (below)

``miss_m`` offsets the second track sideways at the meeting point;
``jitter_m`` and ``heading_jitter_deg`` shift every start by seeded normal
noise (Monte Carlo over one geometry; ``random_airspace`` is random already
and ignores them).

``random_airspace`` places N agents in a square arena with collision-free,
well-separated starts (surface distance >= ``min_start_gap_m``, by default the
paper's Ra, so no agent starts already inside another's avoidance-only zone),
random headings, and one destination each, ``route_m`` away in a random
direction. Same seed, same encounter.
"""

import math
from dataclasses import dataclass

import numpy as np

from harness.config.schema import Problem, setting

KINDS = ("head_on", "crossing", "overtaking", "circle", "random_airspace")
# The largest generated fleet: memory per agent is bounded (the separation monitor keeps
# state per pair that came near, not per possible pair), and 20000 agents are generated in
# about a second and flown within a few hundred MiB (docs/large-fleets.md).
MAX_ENCOUNTER_AGENTS = 20_000
# random_airspace draws candidate starts until all are placed: at least this many draws,
# and this many per agent for large fleets (a packed arena fails in bounded time)
MIN_PLACEMENT_TRIES = 10_000
PLACEMENT_TRIES_PER_AGENT = 20


@dataclass(frozen=True, kw_only=True)
class Encounter:
    kind: str = setting(choices=KINDS, doc="the geometry (see *Encounters*)")
    n_agents: int = setting(8, ge=2, le=MAX_ENCOUNTER_AGENTS, doc="`circle` and `random_airspace`: how many agents")
    distance_m: float = setting(40.0, gt=0, le=1e6, unit="m", scale="length", doc="start distance from the meeting point (`overtaking`: start gap; `circle`: radius)")
    angle_deg: float = setting(90.0, ge=0, le=180, unit="deg", doc="`crossing`: angle between the two tracks")
    speed_difference: float = setting(0.2, gt=0, lt=1, doc="`overtaking`: the front agent's speeds are (1 - this) times the rear's")
    miss_m: float = setting(
        0.0, ge=-1e6, le=1e6, unit="m", scale="length",
        doc="`head_on`, `crossing`: sideways offset of the second track at the meeting point (positive: to the first agent's left; negative: to the right)",
    )
    jitter_m: float = setting(0.0, ge=0, le=1e6, unit="m", scale="length", doc="standard deviation of a seeded shift of every start position")
    heading_jitter_deg: float = setting(0.0, ge=0, le=45, unit="deg", doc="standard deviation of a seeded change of every start heading")
    arena_m: float = setting(80.0, gt=0, le=1e6, unit="m", scale="length", doc="`random_airspace`: side of the square arena")


def _agent(k, start, direction_rad, goal):
    """An agent starting at ``start`` moving along ``direction_rad`` (east = 0, CCW) towards ``goal``."""
    return {
        "id": f"a{k}",
        "start_m": [float(start[0]), float(start[1])],
        "heading_deg": round((90.0 - math.degrees(direction_rad)) % 360.0, 9),
        "waypoints_m": [[float(goal[0]), float(goal[1])]],
    }


def generate_agents(e: Encounter, seed: int, radius_m: float, v_min_mps: float, v_max_mps: float, problems: list[Problem]) -> list[dict]:
    """The agents of an encounter; geometry problems go to ``problems`` (keys under ``encounter.``)."""
    d = e.distance_m
    if e.kind == "random_airspace":
        try:
            return random_airspace(seed, e.n_agents, arena_m=e.arena_m, radius_m=radius_m)["agents"]
        except ValueError as exc:
            problems.append(Problem("encounter.arena_m", e.arena_m, f"room for {e.n_agents} agents ({exc})"))
            return []
    if e.kind == "circle":
        tracks = [(2 * math.pi * k / e.n_agents) for k in range(e.n_agents)]
        agents = [_agent(k, (d * math.cos(a), d * math.sin(a)), a + math.pi, (-d * math.cos(a), -d * math.sin(a))) for k, a in enumerate(tracks)]
    elif e.kind == "overtaking":
        far = 10.0 * d
        agents = [_agent(0, (-d, 0.0), 0.0, (far, 0.0)), _agent(1, (0.0, 0.0), 0.0, (far + d, 0.0))]
        slow = 1.0 - e.speed_difference
        agents[1]["v_min_mps"], agents[1]["v_max_mps"] = v_min_mps * slow, v_max_mps * slow
    else:
        phi = math.pi if e.kind == "head_on" else math.radians(e.angle_deg)
        meet = np.array([0.0, e.miss_m])
        u = np.array([math.cos(phi), math.sin(phi)])
        agents = [_agent(0, (-d, 0.0), 0.0, (d, 0.0)), _agent(1, meet - d * u, phi, meet + d * u)]
    rng = np.random.default_rng(seed)
    for a in agents:
        if e.jitter_m:
            a["start_m"] = [float(c) for c in np.asarray(a["start_m"]) + rng.normal(0.0, e.jitter_m, 2)]
        if e.heading_jitter_deg:
            a["heading_deg"] = float((a["heading_deg"] + rng.normal(0.0, e.heading_jitter_deg)) % 360.0)
    closest = closest_gap_within(np.array([a["start_m"] for a in agents]), 2.0 * radius_m)
    if closest is not None:
        key = {"crossing": "angle_deg", "circle": "n_agents"}.get(e.kind, "distance_m")
        problems.append(Problem(f"encounter.{key}", getattr(e, key), f"a geometry whose starts do not touch (two start {closest:.2f} m apart, radius {radius_m:g} m)"))
    return agents


def closest_gap_within(points: np.ndarray, limit_m: float) -> float | None:
    """The smallest distance between two of ``points`` (k, 2) if it is below ``limit_m``, else None.

    Sort and sweep: sorted by x, each point is compared with the next ones while their
    x differs by less than the limit and than the closest gap found so far (all points at
    once, one offset at a time), so well-separated starts cost O(N log N), not the
    N^2 / 2 distances."""
    order = np.argsort(points[:, 0], kind="stable")
    p = points[order]
    closest = math.inf
    rows = np.arange(len(p))
    for offset in range(1, len(p)):
        rows = rows[rows + offset < len(p)]
        rows = rows[p[rows + offset, 0] - p[rows, 0] < min(limit_m, closest)]
        if len(rows) == 0:
            break
        # each distance as np.linalg.norm computes it over the pair's two coordinates
        delta = p[rows + offset] - p[rows]
        closest = min(closest, float(np.sqrt((delta * delta).sum(axis=1)).min()))
    return closest if closest < limit_m else None


def random_airspace(
    seed: int,
    n_agents: int,
    *,
    arena_m: float = 80.0,
    route_m: tuple[float, float] = (40.0, 80.0),
    radius_m: float = 1.0,
    min_start_gap_m: float = 4.0,
    duration_s: float = 150.0,
    tick_rate_hz: int = 120,
    turn_rate_limit_dps: float | None = None,
) -> dict:
    rng = np.random.default_rng(seed)
    starts: list[np.ndarray] = []
    min_centre_m = min_start_gap_m + 2.0 * radius_m
    # the starts placed so far, by square cells a little wider than min_centre_m: a start
    # closer than that to a candidate is in the candidate's cell or in one adjacent to it
    cell_m = min_centre_m * (1.0 + 1e-6)
    grid: dict[tuple[int, int], list[np.ndarray]] = {}
    for _ in range(max(MIN_PLACEMENT_TRIES, PLACEMENT_TRIES_PER_AGENT * n_agents)):
        p = rng.uniform(-arena_m / 2, arena_m / 2, size=2)
        cx, cy = math.floor(p[0] / cell_m), math.floor(p[1] / cell_m)
        near = (s for dx in (-1, 0, 1) for dy in (-1, 0, 1) for s in grid.get((cx + dx, cy + dy), ()))
        if all(np.hypot(*(p - s)) >= min_centre_m for s in near):
            starts.append(p)
            grid.setdefault((cx, cy), []).append(p)
            if len(starts) == n_agents:
                break
    else:
        raise ValueError(f"cannot place {n_agents} agents {min_centre_m} m apart in a {arena_m} m arena")
    agents = []
    for k, start in enumerate(starts):
        heading = float(rng.uniform(0.0, 360.0))
        course = rng.uniform(0.0, 2.0 * math.pi)
        length = rng.uniform(*route_m)
        dest = start + length * np.array([math.sin(course), math.cos(course)])
        agent = {
            "id": f"a{k}",
            "start_m": [round(float(start[0]), 3), round(float(start[1]), 3)],
            "heading_deg": round(heading, 3),
            "waypoints_m": [[round(float(dest[0]), 3), round(float(dest[1]), 3)]],
        }
        agents.append(agent)
    defaults = {"radius_m": radius_m, "v_min_mps": 0.8, "v_max_mps": 1.0}
    if turn_rate_limit_dps is not None:
        defaults["turn_rate_limit_dps"] = turn_rate_limit_dps
    return {
        "name": f"random_airspace_n{n_agents}_s{seed}",
        "description": f"random airspace: {n_agents} agents, seed {seed}",
        "seed": seed,
        "simulation": {"duration_s": duration_s, "tick_rate_hz": tick_rate_hz},
        "agent_defaults": defaults,
        "agents": agents,
    }
