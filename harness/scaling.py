"""From the paper's units to an aircraft's: one length scale, one speed scale per aircraft.

The paper's parameters are for an agent of radius 1 and speed Vmax = 1
("lengths are in units of the radius and speed in units of Vmax"). With
``sixdof.units = "paper"`` a scenario is flown by aircraft after mapping

    lengths  x L        L = sixdof.length_scale_m, default the largest
                        collision_radius_m among the fleet's aircraft
    speeds   x S_i      S_i = cruise_mps of agent i's aircraft (the wind: x S)
    times    x L / S    S = the slowest S_i (durations, hold times, sensor latency)
    rates    x S / L    (K, turn-rate thresholds)

so positions, waypoints, r, Rs, Ra, Rp, the range noise and the acceptance radius scale by L,
each agent's Vmin and Vmax by its own S_i, K by S / L. Each agent's turn
rate is then limited by its aircraft, g tan(phi_max) / Vmax_i (the unicycle
twin uses the same limit, so a twin run isolates the dynamics).
"""

import dataclasses
import math

from harness.profiles import load_profile
from harness.scenario import Scenario
from harness.schema import Problem


def cruise_altitude_m(scenario: Scenario) -> float:
    """The one altitude every aircraft holds (the law is 2-D): the scenario's, or the highest profile default."""
    return scenario.sixdof.altitude_m or max(load_profile(a.aircraft).defaults.altitude_m for a in scenario.agents)


def scale_factors(scenario: Scenario):
    """(L, S_i per agent, S) in m and m/s; identity scaling for physical units."""
    profiles = [load_profile(a.aircraft) for a in scenario.agents]
    if scenario.sixdof.units == "physical":
        return 1.0, [1.0] * len(profiles), 1.0
    length = scenario.sixdof.length_scale_m or max(p.defaults.collision_radius_m for p in profiles)
    speeds = [p.envelope.cruise_mps for p in profiles]
    return length, speeds, min(speeds)


def physical_scenario(scenario: Scenario, problems: list[Problem]) -> Scenario:
    """The scenario in SI units for aircraft; envelope violations go to ``problems``."""
    length, speeds, speed = scale_factors(scenario)
    time = length / speed
    rate = speed / length
    sim = scenario.simulation
    ticks = max(1, round(sim.duration_s * time * sim.tick_rate_hz))
    agents = []
    for k, (agent, s_i) in enumerate(zip(scenario.agents, speeds)):
        profile = load_profile(agent.aircraft)
        v_min, v_max = agent.v_min_mps * s_i, agent.v_max_mps * s_i
        env = profile.envelope
        for key, value in (("v_min_mps", v_min), ("v_max_mps", v_max)):
            if not env.v_min_mps - 1e-9 <= value <= env.v_max_mps + 1e-9:
                problems.append(
                    Problem(
                        f"agents[{k}].{key}",
                        getattr(agent, key),
                        f"a speed that scales into {profile.name}'s envelope [{env.v_min_mps:g}, {env.v_max_mps:g}] m/s (it scales to {value:.2f} m/s)",
                    )
                )
        aircraft_limit = math.degrees(profile.turn_rate_limit_rad_s(v_max))
        own = None if agent.turn_rate_limit_dps is None else agent.turn_rate_limit_dps * s_i / length
        agents.append(
            dataclasses.replace(
                agent,
                start_m=tuple(c * length for c in agent.start_m),
                waypoints_m=tuple(tuple(c * length for c in wp) for wp in agent.waypoints_m),
                radius_m=agent.radius_m * length,
                v_min_mps=v_min,
                v_max_mps=v_max,
                turn_rate_limit_dps=aircraft_limit if own is None else min(own, aircraft_limit),
            )
        )
    law, sensing, blocked, expect = scenario.law, scenario.sensing, scenario.blocked, scenario.expect

    def times(value):
        return None if value is None else value * time

    return dataclasses.replace(
        scenario,
        simulation=dataclasses.replace(sim, duration_s=ticks / sim.tick_rate_hz),
        sensing=dataclasses.replace(sensing, Rs_m=sensing.Rs_m * length, range_noise_m=sensing.range_noise_m * length, latency_s=sensing.latency_s * time),
        law=dataclasses.replace(
            law,
            K_per_s=law.K_per_s * rate,
            Rp_m=law.Rp_m * length,
            Ra_m=law.Ra_m * length,
            waypoint_accept_m=law.waypoint_accept_m * length,
        ),
        agents=tuple(agents),
        blocked=dataclasses.replace(blocked, turn_rate_max_dps=blocked.turn_rate_max_dps * rate, hold_s=blocked.hold_s * time),
        expect=dataclasses.replace(
            expect,
            min_margin_m=None if expect.min_margin_m is None else expect.min_margin_m * length,
            all_arrive_within_s=times(expect.all_arrive_within_s),
            max_blocked_s=times(expect.max_blocked_s),
            min_blocked_s=times(expect.min_blocked_s),
        ),
        sixdof=dataclasses.replace(scenario.sixdof, units="physical", length_scale_m=None),
        environment=dataclasses.replace(
            scenario.environment,
            wind_east_mps=scenario.environment.wind_east_mps * speed,
            wind_north_mps=scenario.environment.wind_north_mps * speed,
        ),
    )


def scaling_report(scenario: Scenario) -> dict:
    length, speeds, speed = scale_factors(scenario)
    return {
        "units": scenario.sixdof.units,
        "length_scale_m": length,
        "speed_scale_mps": {a.id: s for a, s in zip(scenario.agents, speeds)},
        "time_scale_s": length / speed,
    }
