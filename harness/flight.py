"""One scenario, start to summary, in any mode: the flight beneath ``harness run`` and :func:`harness.run`.

``unicycle`` flies the scenario as written. ``6dof`` maps it onto the
aircraft (see :mod:`harness.config.scaling`) and flies JSBSim. ``twin``
flies the mapped scenario in both worlds, the unicycle under each
aircraft's turn-rate envelope, and reports how far they diverge.

    from harness.config.scenario import load_scenario
    from harness.flight import run_scenario
    summary = run_scenario(load_scenario("scenarios/paper_head_on.toml"), "6dof")
    summary.min_margin_m, summary.agents[0].arrival_time_s
"""

from harness.config.schema import ABSENT, ConfigError, Problem
from harness.recording.recording import Recording, is_fleet
from harness.recording.world import WorldRecorder
from harness.results.build import build_summary
from harness.results.convergence import StepCheck, compare, refined
from harness.results.summary import Summary
from harness.sim.loop import simulate
from harness.sim.setup import MODES, RunSetup, prepare_run

__all__ = ["FLEET_RECORD_HZ", "MODES", "check_step", "fly", "prepare_run", "record_every_ticks", "run_scenario"]

# A large fleet's default record rate (Hz): see docs/recordings.md for its cost and size.
FLEET_RECORD_HZ = 5


def record_every_ticks(setup: RunSetup, rate_hz: int | None) -> int:
    """Ticks between recorded samples; default the law rate (a sixth of the 120 Hz FDM rate),
    and for a fleet beyond the per-agent layout's size (64) about :data:`FLEET_RECORD_HZ`:
    every ``law_hz // FLEET_RECORD_HZ``-th law step."""
    tick_hz, law_hz = setup.rates.tick_hz, setup.rates.law_hz
    if rate_hz is None:
        steps = max(1, law_hz // FLEET_RECORD_HZ) if is_fleet(setup.agents.n) else 1
        return setup.rates.law_every_ticks * steps
    rate = rate_hz
    fits = rate > 0 and tick_hz % rate == 0 and (rate % law_hz == 0 or law_hz % rate == 0)
    if not fits:
        raise ConfigError("--record-rate", [Problem(
            "", ABSENT, f"{rate} Hz: expected a rate > 0 that divides the tick rate ({tick_hz} Hz) and divides or is a multiple of the law rate ({law_hz} Hz)"
        )])
    return tick_hz // rate


def fly(setup: RunSetup, progress=None, record_dir=None, record_rate_hz=None, series=None) -> Summary:
    """Fly a prepared run and return its summary.

    With ``record_dir`` the run is also recorded to ``record_dir/recording.rrd``
    (see :mod:`harness.recording`); the recording is closed, complete, however
    the run ends (failure, exception, interrupt). With ``series`` (a sink of
    :mod:`harness.results.timeseries`) every world's time series goes to it;
    the sink is closed however the run ends."""
    every = record_every_ticks(setup, record_rate_hz) if record_dir is not None else setup.rates.law_every_ticks
    recording = None if record_dir is None else Recording(record_dir, setup, every)
    worlds = setup.worlds
    try:
        runs = []
        for k, kind in enumerate(worlds):
            recorder = None if recording is None else WorldRecorder(recording, setup, ghost=k > 0)
            part = None if progress is None else (lambda f, k=k: progress((k + f) / len(worlds)))
            runs.append(simulate(setup, kind, recorder, progress=part, trace=len(worlds) > 1, series=series))
        summary = build_summary(setup, runs)
    except BaseException as exc:
        if recording is not None:
            recording.close(ended_by="interrupted" if isinstance(exc, (KeyboardInterrupt, SystemExit)) else "error")
        raise
    finally:
        if series is not None:
            series.close()
    if recording is not None:
        recording.properties(summary)
        recording.close()
    return summary


def run_scenario(scenario, mode: str = "unicycle", source: str = "", overrides=(), progress=None, record_dir=None, record_rate_hz=None) -> Summary:
    """Validate ``scenario`` for ``mode`` (ConfigError on bad input), fly it, return its summary."""
    return fly(prepare_run(scenario, mode, source, overrides), progress, record_dir, record_rate_hz)


def check_step(setup: RunSetup, summary: Summary, progress=None) -> StepCheck:
    """Fly ``setup``'s scenario again at twice its tick, law and autopilot rates and compare
    every headline figure with ``summary``, its flight (see :mod:`harness.results.convergence`)."""
    fine_setup = prepare_run(refined(setup.scenario), setup.mode, setup.source, setup.overrides)
    return compare(setup, fine_setup, summary, fly(fine_setup, progress=progress))
