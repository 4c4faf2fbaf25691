"""Generated encounters and a real sensor's imperfections (noise, dropout, latency)."""

import math

import numpy as np
import pytest

from controllers.sensing import Perception, SensorErrors, degrade
from harness.config.scenario import load_scenario, scenario_from_table
from harness.config.schema import ConfigError
from harness.sim.setup import agent_arrays

from conftest import CROSSING, flown_world


def _encounter(seed=3, **encounter):
    return scenario_from_table({"name": "e", "seed": seed, "simulation": {"duration_s": 10.0}, "encounter": encounter})


@pytest.mark.parametrize("angle", [20.0, 45.0, 90.0, 135.0, 180.0])
def test_crossing_tracks_meet_at_the_angle_and_at_the_same_time(angle):
    f = agent_arrays(_encounter(kind="crossing", angle_deg=angle, distance_m=40.0))
    between = abs((math.degrees(f.theta0_rad[1] - f.theta0_rad[0]) + 180.0) % 360.0 - 180.0)
    assert between == pytest.approx(angle, abs=1e-9)  # degrees through radians and back: rounding only (~1e-14)
    # both 40 m from the meeting point, which is each one's midway waypoint line
    assert np.linalg.norm(f.start_m, axis=1) == pytest.approx([40.0, 40.0])
    assert np.linalg.norm(f.waypoints_m[:, -1] + f.start_m, axis=1) == pytest.approx([0.0, 0.0], abs=1e-9)  # trigonometry rounding


def test_other_encounters_have_their_geometry():
    head_on = agent_arrays(_encounter(kind="head_on", distance_m=30.0))
    assert np.linalg.norm(head_on.start_m[0] - head_on.start_m[1]) == pytest.approx(60.0)
    over = _encounter(kind="overtaking", speed_difference=0.25)
    assert over.agents[1].v_max_mps == pytest.approx(0.75 * over.agents[0].v_max_mps)
    assert over.agents[1].v_min_mps == pytest.approx(0.75 * over.agents[0].v_min_mps)
    circle = agent_arrays(_encounter(kind="circle", n_agents=6, distance_m=20.0))
    assert np.linalg.norm(circle.start_m, axis=1) == pytest.approx([20.0] * 6)
    assert circle.waypoints_m[:, -1] == pytest.approx(-circle.start_m)
    assert len(_encounter(kind="random_airspace", n_agents=7).agents) == 7


def test_encounter_jitter_is_seeded():
    a = agent_arrays(_encounter(kind="head_on", jitter_m=2.0, heading_jitter_deg=3.0)).start_m
    b = agent_arrays(_encounter(kind="head_on", jitter_m=2.0, heading_jitter_deg=3.0)).start_m
    c = agent_arrays(_encounter(seed=4, kind="head_on", jitter_m=2.0)).start_m
    assert np.array_equal(a, b) and not np.array_equal(a, c)


def test_encounter_problems_name_their_key():
    with pytest.raises(ConfigError) as err:
        load_scenario(CROSSING, ["encounter.angle_deg=0"])  # both start at the same point
    assert err.value.problems[0].key == "encounter.angle_deg"
    with pytest.raises(ConfigError) as err:
        load_scenario(CROSSING, ["encounter.kind=spiral"])
    assert err.value.problems[0].key == "encounter.kind"


# -- sensor imperfections ---------------------------------------------------

def _perception(n):
    i = np.repeat(np.arange(n), n - 1)
    j = np.array([t for s in range(n) for t in range(n) if t != s])
    return Perception(i, j, np.zeros(len(i)), np.full(len(i), 10.0))


def test_sensor_noise_is_a_function_of_the_pair_and_the_step_alone():
    errors = SensorErrors(range_noise_m=0.5, bearing_noise_rad=0.05, dropout_probability=0.2, seed=9)
    full = degrade(_perception(6), errors, step=17)
    # agent 2's view of agent 4, measured alone, reads the same as within the whole fleet
    alone = degrade(Perception(np.array([2]), np.array([4]), np.zeros(1), np.full(1, 10.0)), errors, step=17)
    k = np.nonzero((full.i == 2) & (full.j == 4))[0]
    assert len(k) == len(alone.i) == 1  # kept at this seed and step: the comparison below is not vacuous
    assert full.distance_m[k[0]] == alone.distance_m[0] and full.bearing_rad[k[0]] == alone.bearing_rad[0]
    # and the next step draws anew: the pairs kept at both steps read differently
    later = degrade(_perception(6), errors, step=18)
    now = {(a, b): d for a, b, d in zip(full.i, full.j, full.distance_m)}
    both = [(now[(a, b)], d) for a, b, d in zip(later.i, later.j, later.distance_m) if (a, b) in now]
    assert both and all(x != y for x, y in both)


def test_sensor_noise_and_dropout_have_their_statistics():
    n_steps, p, sigma = 400, 0.3, 0.5
    errors = SensorErrors(range_noise_m=sigma, dropout_probability=p, seed=1)
    kept, residual = 0, []
    for step in range(n_steps):
        out = degrade(_perception(8), errors, step)
        kept += len(out.i)
        residual.append(out.distance_m - 10.0)
    trials = n_steps * 56
    # binomial: 4 standard deviations, a false alarm once in 16 000 runs
    assert abs(1 - kept / trials - p) < 4 * math.sqrt(p * (1 - p) / trials)
    residual = np.concatenate(residual)
    assert abs(residual.mean()) < 4 * sigma / math.sqrt(len(residual))
    assert residual.std() == pytest.approx(sigma, rel=0.03)  # ~16 000 samples: the std's std is 0.6 %


def test_noise_for_the_largest_seed_is_drawn():
    errors = SensorErrors(range_noise_m=0.5, seed=2**63 - 1)  # the schema's largest seed
    assert np.isfinite(degrade(_perception(3), errors, step=1).distance_m).all()


def test_latency_delays_the_avoidance():
    def first_avoidance_s(latency):
        run = flown_world("paper_head_on", "unicycle", f"sensing.latency_s={latency}")
        trace = run.trace
        k = int(np.argmax(trace.w_max.max(axis=1) > 0))
        return trace.tick[k] / run.setup.rates.tick_hz

    assert first_avoidance_s(1.0) - first_avoidance_s(0.0) == pytest.approx(1.0, abs=1e-9)  # whole ticks over the rate: rounding only


# -- large fleets -------------------------------------------------------------

def _placed_by_every_pair(seed, n_agents, arena_m, radius_m=1.0, min_start_gap_m=4.0):
    """The placement rule, as the specification: each draw kept if no start already kept is
    closer than the minimum centre distance, every pair compared (O(N^2))."""
    rng = np.random.default_rng(seed)
    starts = []
    min_centre_m = min_start_gap_m + 2.0 * radius_m
    while len(starts) < n_agents:
        p = rng.uniform(-arena_m / 2, arena_m / 2, size=2)
        if all(np.hypot(*(p - s)) >= min_centre_m for s in starts):
            starts.append(p)
    return [[round(float(s[0]), 3), round(float(s[1]), 3)] for s in starts]


@pytest.mark.parametrize("seed, n_agents, arena_m", [(1, 6, 60.0), (7, 40, 60.0), (3, 300, 200.0), (11, 100, 90.0)])
def test_random_airspace_places_what_comparing_every_pair_places(seed, n_agents, arena_m):
    from harness.config.encounters import random_airspace

    agents = random_airspace(seed, n_agents, arena_m=arena_m)["agents"]
    assert [a["start_m"] for a in agents] == _placed_by_every_pair(seed, n_agents, arena_m)  # exactly: same draws, same test


def test_encounters_of_thousands_of_agents_are_generated():
    from harness.config.encounters import MAX_ENCOUNTER_AGENTS, Encounter, closest_gap_within, generate_agents, random_airspace

    n = MAX_ENCOUNTER_AGENTS
    problems = []
    circle = generate_agents(Encounter(kind="circle", n_agents=n, distance_m=10_000.0), 1, 1.0, 0.8, 1.0, problems)
    assert problems == [] and len(circle) == n  # 3.1 m between neighbours: no start touches another
    start = np.array([a["start_m"] for a in circle])
    # on the circle: pytest's default rel 1e-6, as cos and sin of the track round the radius by an ulp or two
    assert np.linalg.norm(start, axis=1) == pytest.approx(np.full(n, 10_000.0))
    generate_agents(Encounter(kind="circle", n_agents=n, distance_m=40.0), 1, 1.0, 0.8, 1.0, problems)
    assert [p.key for p in problems] == ["encounter.n_agents"] and "apart" in problems[0].expected  # 1.3 cm apart
    airspace = np.array([a["start_m"] for a in random_airspace(1, 5000, arena_m=1434.0)["agents"]])  # the benchmark's density
    assert len(airspace) == 5000 and np.abs(airspace).max() <= 717.0
    assert closest_gap_within(airspace, 5.999) is None  # 6 m between centres, less the starts' rounding to 1 mm
    with pytest.raises(ConfigError) as err:
        _encounter(kind="circle", n_agents=n + 1)
    assert err.value.problems[0].key == "encounter.n_agents" and str(n) in err.value.problems[0].expected


@pytest.mark.parametrize("seed", range(4))
def test_the_closest_gap_is_the_smallest_of_all_pairs(seed):
    from harness.config.encounters import closest_gap_within

    rng = np.random.default_rng(seed)
    points = rng.uniform(0, 100, (400, 2))
    points[:10, 0] = points[0, 0]  # ties in x
    gaps = np.linalg.norm(points[:, None] - points[None], axis=2)[np.triu_indices(len(points), k=1)]
    for limit in (0.5, 2.0, 10.0, 200.0):
        expected = gaps.min() if gaps.min() < limit else None
        assert closest_gap_within(points, limit) == expected  # exactly: the same arithmetic on the same pairs
