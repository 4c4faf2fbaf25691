"""From a run's monitors to its typed summary (built once, complete: nothing is added after)."""

from dataclasses import fields

import numpy as np

from harness.config.profiles import ProfileRecord
from harness.config.schema import to_table
from harness.results.expect import evaluate
from harness.results.summary import (
    SCHEMA, AgentRecord, Divergence, SeparationDifference, Summary, Time, Twin, WorldResult,
)

INTEGRATORS = {
    "unicycle": "exact unicycle arc per tick under zero-order-hold commands",
    "6dof": "JSBSim's own integration at the tick rate, the autopilot inside each FDM at its rate, the law's commands held between law steps",
}


def world_result(run) -> WorldResult:
    """The headline, pairs and agents of one world's flight (a :class:`harness.sim.loop.WorldRun`)."""
    setup, agents, a = run.setup, run.agents, run.setup.agents
    hz = setup.rates.tick_hz
    pairs = run.separation.pair_records()
    route = a.route_length_m
    inner = run.world_metrics.records() if run.world_metrics is not None else None
    records = []
    for k, agent_id in enumerate(a.ids):
        arrived = bool(agents.arrival_tick[k] >= 0)
        low, high = float(agents.limit_low_rad_s[k]), float(agents.limit_high_rad_s[k])
        records.append(AgentRecord(
            id=agent_id,
            aircraft=a.aircraft[k] if run.kind == "6dof" else None,
            arrived=arrived,
            arrival_time_s=int(agents.arrival_tick[k]) / hz if arrived else None,
            path_length_m=float(agents.path_length_m[k]),
            route_length_m=float(route[k]),
            path_ratio=float(agents.path_length_m[k] / route[k]) if arrived and route[k] > 0 else None,
            max_turn_rate_rad_s=float(agents.max_turn_rate_rad_s[k]),
            turn_rate_limited_s=int(agents.limited_ticks[k]) / hz,
            turn_rate_limit_range_rad_s=(low, high) if np.isfinite(high) and low <= high else None,
            turn_command_reversals=int(agents.reversals[k]),
            turn_command_reversals_at_fov_edge=int(agents.edge_reversals[k]),
            blocked_s=float(agents.blocked_s[k]),
            max_avoidance_weight=float(agents.max_avoidance_weight[k]),
            inner=inner[k] if inner is not None else None,
        ))
    failure = run.failure
    return WorldResult(
        status="completed" if failure is None else "failed",
        failure=failure,
        min_separation_m=min((p.min_distance_m for p in pairs), default=None),
        min_margin_m=pairs[0].min_margin_m if pairs else None,
        closest_pair=pairs[0].pair if pairs else None,
        intrusions=len(run.separation.intrusions),
        all_arrived=all(r.arrived for r in records),
        pairs=tuple(pairs),
        agents=tuple(records),
        volumes=run.volumes.records() if run.volumes is not None else None,
    )


def divergence(sixdof, uni, sixdof_result: WorldResult, uni_result: WorldResult) -> Divergence:
    """Max horizontal position difference per agent (while both fly) and min-separation differences per pair."""
    a, b = sixdof.trace, uni.trace
    steps = min(len(a.tick), len(b.tick))  # a failed or finished run stops early
    gap = np.zeros((steps, len(sixdof.setup.agents.ids)))
    if steps:
        both = a.active[:steps] & b.active[:steps]
        gap = np.where(both, np.linalg.norm(a.position_m[:steps] - b.position_m[:steps], axis=2), 0.0)
    uni_pairs = {p.pair: p for p in uni_result.pairs}
    return Divergence(
        max_position_difference_m={agent: float(gap[:, k].max(initial=0.0)) for k, agent in enumerate(sixdof.setup.agents.ids)},
        min_separation_difference_m=tuple(
            SeparationDifference(p.pair, p.min_distance_m, uni_pairs[p.pair].min_distance_m, p.min_distance_m - uni_pairs[p.pair].min_distance_m)
            for p in sixdof_result.pairs if p.pair in uni_pairs
        ),
    )


def build_summary(setup, runs: list) -> Summary:
    """The summary of a run: ``runs`` its worlds' flights, the headed one first (twin: 6-DOF, then unicycle)."""
    head = runs[0]
    result = world_result(head)
    flown, rates = setup.flown, setup.rates
    twin = None
    if len(runs) == 2:
        uni_result = world_result(runs[1])
        twin = Twin(uni_result, divergence(head, runs[1], result, uni_result))
    return Summary(
        schema=SCHEMA,
        name=flown.name,
        description=flown.description,
        source=setup.source,
        mode=setup.mode,
        seed=flown.seed,
        law=flown.law.kind,
        overrides=tuple(setup.overrides),
        time=Time(
            duration_s=flown.simulation.duration_s,
            tick_rate_hz=rates.tick_hz,
            law_rate_hz=rates.law_hz,
            ticks=rates.duration_ticks,
            ended_s=rates.time_s(head.ended_tick),
            ended_by=head.ended_by,
            integrator=INTEGRATORS[head.kind],
            autopilot_rate_hz=rates.autopilot_hz,
        ),
        **{f.name: getattr(result, f.name) for f in fields(WorldResult)},  # the headed world's result, flat
        expect=evaluate(flown.expect.for_world(head.kind), result),
        scenario=to_table(setup.scenario),
        flown_scenario=to_table(flown) if setup.mode != "unicycle" else None,
        # every mode: loading resolves every agent's profile, so a rerun needs them (or their files) in any mode
        aircraft={t: ProfileRecord.of(p) for t, p in setup.scenario.aircraft_profiles.items()},
        scaling=setup.scaling,
        twin=twin,
    )
