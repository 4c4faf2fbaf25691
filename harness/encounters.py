"""Seeded random encounters, as raw scenario tables (validated like any file).

``random_airspace`` places N agents in a square arena with collision-free,
well-separated starts (surface distance >= ``min_start_gap_m``, by default the
paper's Ra, so no agent starts already inside another's avoidance-only zone),
random headings, and one destination each, ``route_m`` away in a random
direction. Same seed, same encounter.
"""

import math

import numpy as np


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
    for _ in range(10_000):
        p = rng.uniform(-arena_m / 2, arena_m / 2, size=2)
        if all(np.hypot(*(p - s)) >= min_centre_m for s in starts):
            starts.append(p)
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
