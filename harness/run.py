"""One scenario, start to summary, in any mode, for the CLI and for programmatic use.

``unicycle`` flies the scenario as written. ``6dof`` maps it onto the
aircraft (see :mod:`harness.scaling`) and flies JSBSim. ``twin`` flies the
mapped scenario in both worlds, the unicycle with each aircraft's turn-rate
limit, and reports how far they diverge.
"""

import numpy as np

from harness.scaling import physical_scenario, scaling_report
from harness.scenario import Scenario
from harness.schema import ConfigError
from harness.simulation import MODES, simulate
from harness.summary import build_summary, headline


def _physical(scenario: Scenario, source: str) -> Scenario:
    problems = list(scenario.sixdof_checks())
    physical = physical_scenario(scenario, problems)
    if problems:
        raise ConfigError(source, problems)
    return physical


def run_scenario(scenario: Scenario, mode: str = "unicycle", source: str = "", overrides=(), progress=None) -> dict:
    """Fly ``scenario`` and return its summary document."""
    if mode not in MODES:
        raise ValueError(f"mode {mode!r}: expected one of {', '.join(MODES)}")
    overrides = list(overrides)
    if mode == "unicycle":
        return build_summary(scenario, source, mode, overrides, simulate(scenario, "unicycle", progress=progress))
    physical = _physical(scenario, source)
    staged = None if progress is None else (lambda f: progress(f / 2))
    sixdof = simulate(physical, "6dof", progress=staged if mode == "twin" else progress, trace=mode == "twin")
    summary = build_summary(physical, source, mode, overrides, sixdof, original=scenario)
    summary["scaling"] = scaling_report(scenario)
    if mode == "twin":
        staged = None if progress is None else (lambda f: progress(0.5 + f / 2))
        uni = simulate(physical, "unicycle", progress=staged, trace=True)
        uni_summary = build_summary(physical, source, "unicycle", overrides, uni, original=scenario)
        summary["twin"] = {
            "unicycle": headline(uni_summary) | {"pairs": uni_summary["pairs"], "agents": uni_summary["agents"]},
            "divergence": divergence(sixdof, uni, summary, uni_summary),
        }
    return summary


def divergence(sixdof, uni, summary: dict, uni_summary: dict) -> dict:
    """Max horizontal position difference per agent (while both fly) and min-separation differences per pair."""
    a, b = sixdof.trace, uni.trace
    steps = min(len(a.tick), len(b.tick))  # a failed 6-DOF run stops early
    both = a.active[:steps] & b.active[:steps]
    gap = np.linalg.norm(a.position_m[:steps] - b.position_m[:steps], axis=2)
    gap = np.where(both, gap, 0.0)
    uni_pairs = {tuple(p["pair"]): p for p in uni_summary["pairs"]}
    return {
        "max_position_difference_m": {agent: float(gap[:, k].max(initial=0.0)) for k, agent in enumerate(sixdof.fleet.ids)},
        "min_separation_difference_m": [
            {
                "pair": p["pair"],
                "sixdof_m": p["min_distance_m"],
                "unicycle_m": uni_pairs[tuple(p["pair"])]["min_distance_m"],
                "difference_m": p["min_distance_m"] - uni_pairs[tuple(p["pair"])]["min_distance_m"],
            }
            for p in summary["pairs"]
            if tuple(p["pair"]) in uni_pairs
        ],
    }
