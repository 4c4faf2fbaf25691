"""The run summary: one JSON document per run, and its table on the console."""

import math

from harness.expect import evaluate
from harness.scenario import Scenario
from harness.schema import to_table
from harness.simulation import INTEGRATOR
from harness.tables import cell, text_table

SCHEMA = "deconfliction-harness/summary/1"


def headline(summary: dict) -> dict:
    keys = ("status", "failure", "min_separation_m", "min_margin_m", "closest_pair", "intrusions", "all_arrived")
    return {k: summary[k] for k in keys}


def build_summary(scenario: Scenario, source: str, mode: str, overrides, result, original: Scenario | None = None) -> dict:
    """``scenario`` is what was flown (SI); ``original`` the file's scenario when it was scaled."""
    separation, agents, fleet, failure = result.separation, result.agents, result.fleet, result.failure
    pairs = separation.pair_records()
    dt = scenario.dt_s
    route = fleet.route_length_m
    agent_records = []
    inner = result.inner.records() if result.inner is not None else None
    for k, agent_id in enumerate(fleet.ids):
        arrived = bool(agents.arrival_tick[k] >= 0)
        agent_records.append(
            {
                "id": agent_id,
                "aircraft": scenario.agents[k].aircraft if mode != "unicycle" else None,
                "arrived": arrived,
                "arrival_time_s": int(agents.arrival_tick[k]) * dt if arrived else None,
                "path_length_m": float(agents.path_length_m[k]),
                "route_length_m": float(route[k]),
                "path_ratio": float(agents.path_length_m[k] / route[k]) if arrived and route[k] > 0 else None,
                "max_turn_rate_rad_s": float(agents.max_turn_rate_rad_s[k]),
                "turn_rate_limited_s": int(agents.limited_ticks[k]) * dt,
                "blocked_s": float(agents.blocked_s[k]),
                "max_avoidance_weight": float(agents.max_avoidance_weight[k]),
                "turn_rate_limit_rad_s": None if math.isinf(fleet.turn_rate_max_rad_s[k]) else float(fleet.turn_rate_max_rad_s[k]),
                **(inner[k] if inner is not None else {}),
            }
        )
    summary = {
        "schema": SCHEMA,
        "name": scenario.name,
        "description": scenario.description,
        "source": source,
        "mode": mode,
        "status": "completed" if failure is None else "failed",
        "failure": None if failure is None else {"agent": failure.agent, "time_s": failure.time_s, "cause": failure.cause},
        "seed": scenario.seed,
        "law": scenario.law.kind,
        "overrides": list(overrides),
        "time": {
            "duration_s": scenario.simulation.duration_s,
            "tick_rate_hz": scenario.simulation.tick_rate_hz,
            "law_rate_hz": scenario.sensing.rate_hz,
            "ticks": scenario.n_ticks,
            "integrator": INTEGRATOR,
        },
        "min_separation_m": min((p["min_distance_m"] for p in pairs), default=None),
        "min_margin_m": pairs[0]["min_margin_m"] if pairs else None,
        "closest_pair": pairs[0]["pair"] if pairs else None,
        "intrusions": len(separation.intrusions),
        "all_arrived": all(a["arrived"] for a in agent_records),
        "pairs": pairs,
        "agents": agent_records,
        "scenario": to_table(original or scenario),
    }
    if original is not None:
        summary["flown_scenario"] = to_table(scenario)
    summary["expect"] = evaluate(scenario.expect, summary)
    return summary


def _fmt(value, digits=3) -> str:
    if isinstance(value, bool):
        return "yes" if value else "no"
    return cell(value, f".{digits}f")


def render(summary: dict, max_pairs: int = 10) -> str:
    out = [f"{summary['name']}  [{summary['mode']}, law {summary['law']}, seed {summary['seed']}]"]
    if summary["description"]:
        out.append(summary["description"])
    if summary["failure"]:
        f = summary["failure"]
        out.append(f"RUN FAILED: agent {f['agent']} at t = {f['time_s']:.3f} s: {f['cause']}")
    out.append(
        f"min separation {_fmt(summary['min_separation_m'])} m   min margin {_fmt(summary['min_margin_m'])} m"
        f"   intrusions {summary['intrusions']}   all arrived {_fmt(summary['all_arrived'])}"
    )
    out.append("")
    pairs = summary["pairs"][:max_pairs]
    title = "closest pairs" + (f" ({max_pairs} of {len(summary['pairs'])})" if len(summary["pairs"]) > max_pairs else "")
    out.append(title)
    out += text_table(
        ["pair", "min dist m", "margin m", "t_CPA s", "intrusions"],
        [
            [" - ".join(p["pair"]), _fmt(p["min_distance_m"]), _fmt(p["min_margin_m"]), _fmt(p["time_of_closest_approach_s"], 2), str(len(p["intrusions"]))]
            for p in pairs
        ],
    )
    out.append("")
    out += text_table(
        ["agent", "arrived s", "path/route", "max |u| deg/s", "limited s", "blocked s"],
        [
            [
                a["id"],
                _fmt(a["arrival_time_s"], 2),
                _fmt(a["path_ratio"]),
                _fmt(math.degrees(a["max_turn_rate_rad_s"]), 1),
                _fmt(a["turn_rate_limited_s"], 2),
                _fmt(a["blocked_s"], 2),
            ]
            for a in summary["agents"]
        ],
    )
    expect = summary["expect"]
    if expect["checks"]:
        out.append("")
        out.append("expect: " + ("PASS" if expect["passed"] else "FAIL"))
        for c in expect["checks"]:
            out.append(f"  {'ok  ' if c['passed'] else 'FAIL'} {c['name']}: {_fmt(c['actual'])} (required {c['required']})")
    return "\n".join(out)
