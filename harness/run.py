"""One scenario, start to summary, in any mode, for the CLI and for programmatic use.

``unicycle`` flies the scenario as written. ``6dof`` maps it onto the
aircraft (see :mod:`harness.scaling`) and flies JSBSim. ``twin`` flies the
mapped scenario in both worlds, the unicycle with each aircraft's turn-rate
limit, and reports how far they diverge.
"""

import numpy as np

from harness.recording import Recording, WorldRecorder
from harness.scaling import cruise_altitude_m, physical_scenario, scaling_report
from harness.scenario import Scenario, fleet_of
from harness.schema import ABSENT, ConfigError, Problem
from harness.simulation import MODES, simulate
from harness.summary import build_summary, headline


def _physical(scenario: Scenario, source: str) -> Scenario:
    problems = list(scenario.sixdof_checks())
    physical = physical_scenario(scenario, problems)
    if problems:
        raise ConfigError(source, problems)
    return physical


def record_every_ticks(scenario: Scenario, rate_hz: int | None) -> int:
    """Ticks between recorded samples; default the law rate (a sixth of the 120 Hz FDM rate)."""
    tick_hz, law_hz = scenario.simulation.tick_rate_hz, scenario.sensing.rate_hz
    rate = rate_hz or law_hz
    fits = tick_hz % rate == 0 and (rate % law_hz == 0 or law_hz % rate == 0)
    if not fits:
        raise ConfigError(
            "--record-rate", [Problem("", ABSENT, f"{rate} Hz: expected a divisor of the tick rate ({tick_hz} Hz) that divides or is a multiple of the law rate ({law_hz} Hz)")]
        )
    return tick_hz // rate


def run_scenario(scenario: Scenario, mode: str = "unicycle", source: str = "", overrides=(), progress=None, record_dir=None, record_rate_hz=None) -> dict:
    """Fly ``scenario`` and return its summary document.

    With ``record_dir`` the run is also recorded to ``record_dir/recording.rrd``
    (see :mod:`harness.recording`); the recording is closed, complete, however
    the run ends (failure, exception, interrupt).
    """
    if mode not in MODES:
        raise ValueError(f"mode {mode!r}: expected one of {', '.join(MODES)}")
    overrides = list(overrides)
    if mode == "unicycle" and not scenario.environment.calm:
        air = scenario.environment
        raise ConfigError(source, [
            Problem(f"environment.{key}", getattr(air, key), "0 in unicycle mode (the paper's model flies in still air): fly wind and turbulence with --mode 6dof or twin")
            for key in ("wind_east_mps", "wind_north_mps", "turbulence_severity") if getattr(air, key)
        ])
    flown = scenario if mode == "unicycle" else _physical(scenario, source)
    every = record_every_ticks(flown, record_rate_hz) if record_dir is not None else 0
    recording = None if record_dir is None else Recording(record_dir, flown, mode, every)
    try:
        summary = _run(scenario, flown, mode, source, overrides, progress, recording)
    except BaseException as exc:
        if recording is not None:
            recording.close(ended_by="interrupted" if isinstance(exc, (KeyboardInterrupt, SystemExit)) else "error")
        raise
    if recording is not None:
        recording.properties(summary)
        recording.close()
    return summary


def world_recorder(recording, scenario, ghost=False):
    """A world's recorder (None without a recording); the unicycle world of a twin run is
    drawn at the aircraft's altitude."""
    if recording is None:
        return None
    altitude = 0.0 if recording.mode == "unicycle" else cruise_altitude_m(scenario)
    return WorldRecorder(recording, scenario, fleet_of(scenario), ghost=ghost, altitude_m=altitude)


def _run(scenario, flown, mode, source, overrides, progress, recording):
    if mode == "unicycle":
        result = simulate(flown, "unicycle", progress=progress, recorder=world_recorder(recording, flown))
        return build_summary(flown, source, mode, overrides, result)
    staged = None if progress is None else (lambda f: progress(f / 2))
    sixdof = simulate(
        flown, "6dof", progress=staged if mode == "twin" else progress, trace=mode == "twin",
        recorder=world_recorder(recording, flown),
    )
    summary = build_summary(flown, source, mode, overrides, sixdof, original=scenario)
    summary["scaling"] = scaling_report(scenario)
    if mode == "twin":
        staged = None if progress is None else (lambda f: progress(0.5 + f / 2))
        uni = simulate(flown, "unicycle", progress=staged, trace=True, recorder=world_recorder(recording, flown, ghost=True))
        uni_summary = build_summary(flown, source, "unicycle", overrides, uni, original=scenario)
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
