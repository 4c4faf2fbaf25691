"""The Python API: scenarios, runs, sweeps and gain analyses from a notebook or a script.

    from harness import load_scenario, run, sweep, analyse_gains

    result = run("scenarios/paper_head_on.toml", "6dof", out="runs")
    result.summary.min_margin_m             # the same figure summary.json holds
    result.timeseries.groupby("agent", observed=True).margin_m.min()

Everything here is what the command line does, returned as typed, frozen
results instead of printed; bad input raises
:class:`harness.config.schema.ConfigError` (its ``render()`` names the file,
the key and what was expected). ``docs/python-api.md`` documents every name.
"""

import dataclasses
import os
import sys
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

from harness.config.scenario import Scenario, load_scenario, scenario_from_table
from harness.config.schema import ABSENT, ConfigError, Problem, to_table
from harness.output.files import RunFolder, write_json_atomic
from harness.output.progress import campaign_progress, progress_printer
from harness.results.summary import Summary
from harness.results.timeseries import FILE_NAME, MemorySink, ParquetSink, read_timeseries

__all__ = ["RunResult", "SweepResult", "analyse_gains", "load_scenario", "read_run", "run", "sweep"]

SUMMARY, RECORDING = "summary.json", "recording.rrd"


@dataclass(frozen=True, eq=False)
class RunResult:
    """One run: its summary, its time series and the files written (None where not written)."""

    summary: Summary  # every figure of summary.json (harness.results.summary)
    timeseries: "pandas.DataFrame"  # one row per agent and law step (docs/python-api.md, *Time series*)
    run_dir: Path | None  # OUT/<name>/, or None for a run that wrote nothing
    summary_path: Path | None
    recording_path: Path | None
    timeseries_path: Path | None

    @property
    def passed(self) -> bool:
        """The scenario's [expect] criteria hold (what ``harness run`` exits 0 for)."""
        return self.summary.expect.passed


@dataclass(frozen=True, eq=False)
class SweepResult:
    """One campaign: its tables as DataFrames and the files in its output folder."""

    name: str
    results: "pandas.DataFrame"  # results.csv: one row per run
    aggregate: "pandas.DataFrame"  # aggregate.csv: one row per design point
    out_dir: Path  # OUT/<name>/
    results_path: Path
    aggregate_path: Path
    report_path: Path
    plots: tuple[Path, ...]
    ran: int  # runs flown by this call (the others were kept from a previous pass)

    @property
    def all_completed(self) -> bool:
        """Every run completed (what ``harness sweep`` exits 0 for)."""
        return bool((self.results["status"] == "completed").all())


def _fraction_progress(label: str):
    """``show(fraction)``: the live line on a terminal, a line per tenth elsewhere (a notebook's stderr)."""
    live = progress_printer(label)
    if live is not None:
        return live
    start, last = time.monotonic(), [-1]

    def show(fraction: float):
        tenth = int(10 * fraction)
        if tenth != last[0]:
            last[0] = tenth
            print(f"{label}: {fraction:.0%}  {time.monotonic() - start:.1f} s", file=sys.stderr, flush=True)

    return show


def _done(show) -> None:
    if show is not None:  # a run that ends early (all arrived) reports its last step before the duration
        show(1.0)


def _dirs(aircraft_path, caller: str) -> tuple[Path, ...]:
    """``aircraft_path`` (a directory or several) checked as ``--aircraft-path`` is: each must exist."""
    from harness.config.search import extra_dirs

    texts = (aircraft_path,) if isinstance(aircraft_path, (str, os.PathLike)) else tuple(aircraft_path)
    return extra_dirs(texts, f"{caller}(aircraft_path=...)")


def _scenario(scenario, overrides, aircraft_path) -> tuple[Scenario, str]:
    if isinstance(scenario, Scenario):
        if overrides:  # validated the way a file's --set is, its aircraft found along aircraft_path, ...
            from harness.config.search import search_path

            scenario = scenario_from_table(to_table(scenario), scenario.name, overrides, search_path(None, _dirs(aircraft_path, "run")))
        return scenario, scenario.name
    if isinstance(scenario, (str, os.PathLike)):
        return load_scenario(scenario, overrides, _dirs(aircraft_path, "run")), str(scenario)
    raise ConfigError("run()", [Problem("scenario", repr(scenario)[:80], "a scenario file's path or a Scenario from load_scenario()")])


def run(
    scenario, mode: str = "unicycle", *, set=(), aircraft_path=(), out=None, record: bool = True, record_rate_hz: int | None = None, progress=True,
) -> RunResult:
    """Fly ``scenario`` (a path, or a :class:`Scenario` from :func:`load_scenario`) in ``mode``.

    ``set``: overrides as on the command line (``("law.K_per_s=0.8",)``);
    ``aircraft_path``: directories searched for profiles and models after the
    scenario's folder, as ``--aircraft-path`` (a loaded scenario has found its
    aircraft already: it is searched again only with ``set``).
    With ``out`` the run writes ``OUT/<name>/`` as ``harness run --out OUT``
    does (``summary.json``, ``timeseries.parquet`` and, with ``record``,
    ``recording.rrd`` at ``record_rate_hz``, default the law rate), replaced
    as one unit; without it nothing is written and the time series is kept
    in memory. ``progress``: True for a line on stderr, False for none, or a
    callable taking the fraction done.

        result = run("scenarios/paper_five_crossing.toml", set=("law.Ra_m=2",))
        result.summary.min_margin_m, result.passed
        result.timeseries.query("agent == 'a1'")[["time_s", "margin_m"]]
    """
    from harness.flight import fly, record_every_ticks
    from harness.sim.setup import prepare_run

    overrides = (set,) if isinstance(set, str) else tuple(set)
    scenario, source = _scenario(scenario, overrides, aircraft_path)
    setup = prepare_run(scenario, mode, source, overrides)
    show = _fraction_progress(f"{scenario.name} ({mode})") if progress is True else (progress or None)
    if out is None:
        sink = MemorySink(setup)
        summary = fly(setup, progress=show, series=sink)
        _done(show)
        return RunResult(summary, sink.frame(), None, None, None, None)
    if record:
        record_every_ticks(setup, record_rate_hz)  # a bad rate is bad input, before anything is written
    folder = RunFolder(Path(out), scenario.name)
    try:
        series = ParquetSink(folder.staging / FILE_NAME, setup)
        summary = fly(setup, progress=show, record_dir=folder.staging if record else None, record_rate_hz=record_rate_hz, series=series)
        write_json_atomic(folder.staging / SUMMARY, summary.to_json())
        folder.commit()
        _done(show)
    except BaseException:  # the folder stays as it was; a cut-short recording is kept, named so
        folder.abandon({name: name for name in ("recording.error.rrd", "recording.interrupted.rrd")})
        raise
    target = folder.target
    return RunResult(summary, read_timeseries(target / FILE_NAME), target, target / SUMMARY, target / RECORDING if record else None, target / FILE_NAME)


def read_run(run_dir) -> RunResult:
    """A run written before (``harness run`` or ``run(out=...)``) read back from its folder.

        result = read_run("runs/paper_head_on")
        result.summary.closest_pair, len(result.timeseries)
    """
    from harness.config.files import read_table

    folder = Path(run_dir)
    summary_path = folder / SUMMARY
    if not summary_path.is_file():
        raise ConfigError(str(folder), [Problem("", ABSENT, f"a run folder holding {SUMMARY}: run `harness run SCENARIO` first")])
    document = read_table(summary_path, "run summary (.json)")
    try:
        summary = Summary.from_json(document)
    except (KeyError, TypeError, ValueError) as exc:
        raise ConfigError(str(summary_path), [Problem("", ABSENT, f"a summary.json written by `harness run` ({exc})")]) from None
    recording = folder / RECORDING
    return RunResult(
        summary, read_timeseries(folder / FILE_NAME), folder, summary_path, recording if recording.is_file() else None, folder / FILE_NAME
    )


def sweep(file, *, workers: int | None = None, out="runs", scheduler: str | None = None, aircraft_path=(), progress=True) -> SweepResult:
    """Run the campaign of sweep ``file`` into ``OUT/<name>/``, as ``harness sweep`` does, and read its tables.

    ``workers``: local processes (default one per core); ``scheduler``: a Dask
    scheduler's address instead; ``aircraft_path``: directories searched for
    profiles and models after the base scenario's folder, as ``--aircraft-path``.
    An interrupted campaign resumes where it stopped when called again.
    ``progress``: True for a line on stderr per tenth of the runs, False for
    none, or a callable ``(done, total, failed)``. Workers are processes that
    import the caller's script again: call it under ``if __name__ == "__main__":``.

        result = sweep("scenarios/sweeps/crossing_angle_ra.toml", workers=2)
        result.results.groupby("law.Ra_m").min_margin_m.min()
    """
    import pandas as pd

    from harness.campaigns.executors import executor_for
    from harness.campaigns.report import write_outputs
    from harness.campaigns.runner import run_campaign
    from harness.campaigns.sweep import load_sweep

    campaign = load_sweep(file, _dirs(aircraft_path, "sweep"))
    out_dir = Path(out) / campaign.name
    executor = executor_for(workers or os.cpu_count() or 1, scheduler)
    show = campaign_progress(f"sweep {campaign.name}") if progress is True else (progress or None)
    rows, ran = run_campaign(campaign, out_dir, executor, progress=show)
    outputs = write_outputs(campaign, rows, out_dir)
    results, aggregate = out_dir / "results.csv", out_dir / "aggregate.csv"
    return SweepResult(
        campaign.name, pd.read_csv(results), pd.read_csv(aggregate), out_dir, results, aggregate, out_dir / "report.md",
        tuple(out_dir / p for p in outputs["plots"]), ran,
    )


@dataclass(frozen=True, eq=False)
class CompareResult:
    """One comparison of laws: its tables as DataFrames and the files in its output folder."""

    name: str
    results: "pandas.DataFrame"  # results.csv: one row per encounter and law
    laws: "pandas.DataFrame"  # laws.csv: one row per law
    out_dir: Path  # OUT/compare/<name>/
    report_path: Path
    plots: tuple[Path, ...]
    ran: int  # runs flown by this call (the others were kept from a previous pass)


def compare(suite, laws, *, mode: str | None = None, workers: int | None = None, out="runs", scheduler: str | None = None,
            name: str | None = None, set=(), law_set=(), lookahead_s: float | None = None, aircraft_path=(), progress=True) -> CompareResult:
    """Fly the encounters of ``suite`` with each law of ``laws`` and the navigation_only reference into
    ``OUT/compare/<name>/``, as ``harness compare`` does, and read its tables (docs/compare.md).

    ``laws``: "A,B" or a list of names; ``set``: ``--set`` overrides for every run; ``law_set``:
    ``"LAW.KEY=VALUE"`` for one law. Workers are processes that import the caller's script again:
    call it under ``if __name__ == "__main__":``.

        result = compare("scenarios/paper_head_on.toml", ["roelofsen2015"], workers=1)
        result.laws.set_index("law").ipr
    """
    import pandas as pd

    from harness.campaigns.compare import DEFAULT_LOOKAHEAD_S, load_comparison, run_comparison
    from harness.campaigns.compare_report import write_outputs
    from harness.campaigns.executors import executor_for

    text = laws if isinstance(laws, str) else ",".join(laws)
    comparison = load_comparison(suite, text, mode, name, tuple(set), tuple(law_set), DEFAULT_LOOKAHEAD_S if lookahead_s is None else lookahead_s,
                                 _dirs(aircraft_path, "compare"))
    out_dir = Path(out) / "compare" / comparison.name
    executor = executor_for(workers or os.cpu_count() or 1, scheduler)
    show = campaign_progress(f"compare {comparison.name}") if progress is True else (progress or None)
    rows, ran = run_comparison(comparison, out_dir, executor, progress=show)
    outputs = write_outputs(comparison, rows, out_dir)
    return CompareResult(comparison.name, pd.read_csv(out_dir / "results.csv"), pd.read_csv(out_dir / "laws.csv"), out_dir,
                         out_dir / "report.md", tuple(out_dir / p for p in outputs["plots"]), ran)


@dataclass(frozen=True, eq=False)
class FalsifyResult:
    """One falsification: its history as a DataFrame, the worst case found and the files written."""

    name: str
    history: "pandas.DataFrame"  # history.csv: one row per run, in the order the search flew them
    objective: str  # the limit state minimised (margin, nmac, well_clear or a volume)
    lowest: float | None  # the lowest objective found (run units; negative: the requirement is violated)
    best: dict | None  # the worst case's values, key -> value
    violation: bool
    out_dir: Path  # OUT/falsify/<name>/
    worst_dir: Path | None  # the worst case as a scenario of its own, flown (None if no run completed)
    report_path: Path
    kept: Path | None  # keep/<name>.toml, when asked
    ran: int  # runs flown by this call (the others were read back from a previous pass)


def falsify(file, over, *, objective="margin", budget=200, method="cmaes", seed=0, population=None, mode="unicycle", set=(),
            workers=None, out="runs", scheduler=None, name=None, keep=None, aircraft_path=(), progress=True) -> FalsifyResult:
    """Search the box ``over`` of scenario keys for the run of lowest ``objective``, as ``harness falsify`` does
    (docs/falsify.md), into ``OUT/falsify/<name>/``; an interrupted search resumes when called again.

    ``over``: ``{"encounter.angle_deg": (20.0, 160.0), ...}`` or ``["KEY=LOW:HIGH", ...]`` (a key is searched over the
    integers only where its setting is an integer). ``keep``: a folder that gets the worst case with its ``[expect]``. Workers are processes that
    import the caller's script again: call it under ``if __name__ == "__main__":``.

        result = falsify("scenarios/encounters/crossing.toml", {"encounter.angle_deg": (20.0, 160.0)}, budget=60)
        result.lowest, result.best
    """
    import pandas as pd

    from harness.campaigns.executors import executor_for
    from harness.search.falsify import fly_worst, keep_worst, load_falsification, run_falsification
    from harness.search.report import write_outputs

    texts = [f"{k}={lo!r}:{hi!r}" for k, (lo, hi) in over.items()] if isinstance(over, dict) else list(over)
    f = load_falsification(file, texts, objective, budget, method, seed, population, mode, tuple(set), _dirs(aircraft_path, "falsify"), out, name)
    executor = executor_for(workers or os.cpu_count() or 1, scheduler)
    show = campaign_progress(f"falsify {f.name}") if progress is True else (progress or None)
    outcome = run_falsification(f, executor, progress=show)
    worst = fly_worst(outcome) if outcome.best is not None else None
    write_outputs(outcome, worst)
    kept = keep_worst(outcome, Path(keep)) if keep is not None and worst is not None else None
    best = outcome.best
    return FalsifyResult(
        f.name, pd.read_csv(f.out_dir / "history.csv"), f.objective, None if best is None else best.objective,
        None if best is None else dict(best.point), outcome.violation, f.out_dir, f.out_dir / "worst" if worst is not None else None,
        f.out_dir / "report.md", kept, outcome.flown,
    )


@dataclass(frozen=True, eq=False)
class EstimateResult:
    """One rare-event estimate: its figures, its samples as a DataFrame and the files written."""

    name: str
    estimate: "harness.reliability.result.Estimate"  # probability, CoV, interval, runs, MC equivalent, risk ratio
    samples: "pandas.DataFrame"  # samples.csv: every run, in order, with its weight where it has one
    out_dir: Path  # OUT/estimate/<name>/
    report_path: Path
    plot_path: Path
    ran: int  # runs flown by this call (the others were read back from a previous pass)


def estimate(file, *, event="intrusion", method="monte_carlo", budget=None, target_cov=None, seed=None, risk_ratio=False,
             mode=None, set=(), workers=None, out="runs", scheduler=None, name=None, batch=100, stage_size=None,
             aircraft_path=(), progress=True) -> EstimateResult:
    """The probability of ``event`` over the distribution sweep file ``file`` declares, as ``harness estimate``
    does (docs/estimate.md), into ``OUT/estimate/<name>/``; an interrupted estimate resumes when called again.

    ``progress``: True for a line on stderr per batch, False for none, or a callable
    ``(law, runs, budget, stage)`` (or with a fifth argument, the runs that failed so far). Raises ConfigError on bad input, and
    :class:`harness.reliability.limit_state.BudgetExhausted` / ``RunFailed`` (or
    :class:`harness.reliability.algorithm.AlgorithmFailed`) when no estimate can be made. The
    algorithm runs in a process of its own, which imports the caller's script again: call it
    under ``if __name__ == "__main__":``, with any number of workers.

        result = estimate("scenarios/estimates/head_on_1e-4.toml", method="importance", target_cov=0.3)
        result.estimate.probability, result.estimate.cov
    """
    import pandas as pd

    from harness.campaigns.executors import executor_for
    from harness.reliability.command import prepare_estimate, progress_lines
    from harness.reliability.estimate import run_estimate
    from harness.reliability.report import write_outputs

    workers = workers or os.cpu_count() or 1
    study, settings, out_dir = prepare_estimate(
        file, event=event, method=method, budget=budget, target_cov=target_cov, seed=seed, batch=batch, stage_size=stage_size,
        risk_ratio=risk_ratio, mode=mode, sets=tuple(set), aircraft_path=_dirs(aircraft_path, "estimate"), out=out, name=name, workers=workers,
    )
    executor = executor_for(workers, scheduler)
    if progress is True:
        progress = progress_lines(out_dir.name, settings.method)
    runs_before = len(list((out_dir / "runs").glob("*.json")))
    with executor.session():
        flown = run_estimate(study, settings, out_dir, executor, progress or None)
    paths = write_outputs(study, flown, out_dir)
    ran = len(list((out_dir / "runs").glob("*.json"))) - runs_before
    return EstimateResult(out_dir.name, flown.estimate, pd.read_csv(out_dir / "samples.csv"), out_dir, out_dir / "report.md",
                          next(p for p in paths if p.suffix == ".png"), ran)


def analyse_gains(aircraft, *, set=None, aircraft_path=(), progress=True):
    """Judge an aircraft's inner-loop gains, as ``harness gains AIRCRAFT`` does, without writing a report.

    ``aircraft``: a profile name on the search path (the working directory,
    ``aircraft_path``, ``HARNESS_AIRCRAFT_PATH``, the package's), a profile
    file's path, or a loaded :class:`harness.config.profiles.Profile`; ``set``:
    changed gains, ``{"roll_kp": 0.3}``. Returns a
    :class:`harness.gains.analysis.GainAnalysis` (``.passed``, ``.failures()``,
    ``.points[k].loops[m].margins``).

        analysis = analyse_gains("aerosonde", set={"roll_kp": 0.3})
        analysis.passed, analysis.failures()
    """
    from harness.config.profiles import Gains, Profile, profile_argument
    from harness.config.search import search_path
    from harness.gains.analysis import analyse

    if not isinstance(aircraft, Profile):
        if not isinstance(aircraft, (str, os.PathLike)):
            raise ConfigError("analyse_gains()", [Problem("aircraft", repr(aircraft)[:80], "a profile name, a profile file's path or a Profile")])
        aircraft = profile_argument(os.fspath(aircraft), search_path(Path.cwd(), _dirs(aircraft_path, "analyse_gains")))
    names = {f.name for f in dataclasses.fields(Gains)}
    changed = dict(set or {})
    problems = [
        Problem(f"set.{key}", value, f"a number >= 0 for one of {', '.join(sorted(names))}")
        for key, value in changed.items()
        if key not in names or isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 <= value < float("inf")
    ]
    if problems:
        raise ConfigError("analyse_gains()", problems)
    gains = dataclasses.replace(aircraft.gains, **{k: float(v) for k, v in changed.items()})
    show = _fraction_progress(f"gains {aircraft.name}") if progress is True else (progress or None)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # python-control's notes on discrete-time margins and unused signals
        return analyse(dataclasses.replace(aircraft, gains=gains), aircraft.autopilot_gains(gains), progress=show)
