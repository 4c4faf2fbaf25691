"""``harness falsify``: search a box of scenario keys for the run that comes closest to (or into) a violation.

The objective is a limit state of the run (:func:`harness.campaigns.points.limit_state_column`):
the paper's margin (distance minus both collision radii, ``min_margin_m``) or a
separation volume's margin, both negative exactly when the requirement was
violated. Its value is the run's robustness: how far the requirement held
(positive) or was broken (negative), so minimising it searches for a
counterexample. Every point is flown by a :class:`harness.campaigns.points.PointRunner`
(stored as it finishes, reused when asked for again), a generation at a time.

- A point whose run is an error (its scenario does not load, e.g. the agents start
  touching) has no objective: NaN in the history, never the best, and ranked below
  every point of its generation by CMA-ES (:mod:`harness.search.optimizer`).
- A run that diverged (status ``failure``: a non-finite state, a ground impact) keeps
  the margin it reached before it ended; it is flagged, and the report lists it.
"""

import copy
import shlex
from dataclasses import dataclass
from pathlib import Path

from harness.campaigns.points import (
    PointBase,
    PointRunner,
    check_limit_state,
    limit_state,
    limit_state_column,
    load_base,
    volume_of,
    with_volume,
)
from harness.config.schema import ConfigError, Problem
from harness.search.optimizer import METHODS, SearchResult, default_population, search
from harness.search.space import Point, Space, parse_over

OBJECTIVES = ("margin", "intrusion", "nmac", "well_clear")
FALSIFY_MODES = ("unicycle", "6dof")
WORST = "worst"


@dataclass(frozen=True)
class Falsification:
    """A search, validated: the base its points share, the box, and the settings."""

    base: PointBase  # with the volume the objective needs checked
    space: Space
    objective: str
    column: str  # the row column minimised
    budget: int
    method: str
    seed: int
    population: int
    name: str
    out_dir: Path  # OUT/falsify/<name>
    sets: tuple[str, ...] = ()  # the --set overrides as given (base.fixed may add the volume the objective needs)

    def settings(self) -> dict:
        return {
            "file": self.base.base_text, "mode": self.base.mode, "objective": self.objective, "column": self.column,
            "method": self.method, "seed": self.seed, "budget": self.budget, "population": self.population,
            "over": [{"key": d.key, "low": d.low, "high": d.high, "integer": d.integer} for d in self.space.dims],
            "sets": list(self.base.fixed), "aircraft_path": list(self.base.aircraft_path),
        }

    def command(self) -> str:
        """The command that runs this search again (and resumes it)."""
        b = self.base
        parts = ["harness falsify", shlex.quote(b.base_text)]
        parts += [f"--over {shlex.quote(f'{d.key}={d.low}:{d.high}')}" for d in self.space.dims]
        parts += [f"--objective {self.objective}", f"--budget {self.budget}", f"--method {self.method}", f"--seed {self.seed}"]
        parts += [f"--population {self.population}", f"--mode {b.mode}"]
        parts += [f"--set {shlex.quote(s)}" for s in self.sets]
        parts += [f"--aircraft-path {shlex.quote(d)}" for d in b.aircraft_path]
        parts += [f"--out {shlex.quote(str(self.out_dir.parent.parent))}", f"--name {shlex.quote(self.name)}"]
        return " ".join(parts)


@dataclass(frozen=True)
class Outcome:
    falsification: Falsification
    result: SearchResult
    rows: tuple[dict, ...]  # one per evaluation, in order
    flown: int  # runs flown by this invocation
    reused: int  # runs read back from OUT/falsify/<name>/runs

    @property
    def best(self):
        return self.result.best

    @property
    def best_row(self) -> dict | None:
        best = self.best
        return None if best is None else self.rows[best.index]

    @property
    def violation(self) -> bool:
        best = self.best
        return best is not None and best.objective < 0

    def diverged(self) -> list[int]:
        """Evaluations whose run diverged (status failure): their objective is the margin reached before it ended."""
        return [i for i, r in enumerate(self.rows) if r.get("status") == "failure"]

    def errors(self) -> list[int]:
        return [i for i, r in enumerate(self.rows) if r.get("status") == "error"]


def load_falsification(file, over, objective="margin", budget=200, method="cmaes", seed=0, population=None,
                       mode="unicycle", sets=(), aircraft_path=(), out="runs", name=None) -> Falsification:
    """Every input checked before anything flies: the options, the file, the box's centre and corners."""
    problems = []
    if method not in METHODS:
        problems.append(Problem("--method", method, f"one of {', '.join(METHODS)}"))
    if mode not in FALSIFY_MODES:
        problems.append(Problem("--mode", mode, f"one of {', '.join(FALSIFY_MODES)}"))
    if not isinstance(budget, int) or budget < 1:
        problems.append(Problem("--budget", budget, "a number of runs >= 1"))
    if population is not None and (not isinstance(population, int) or population < 2):
        problems.append(Problem("--population", population, "a number of runs per generation >= 2"))
    if not isinstance(seed, int) or seed < 0:
        problems.append(Problem("--seed", seed, "an integer >= 0"))
    if problems:
        raise ConfigError("harness falsify", problems)
    space = parse_over(list(over))
    plain = load_base(file, mode, sets, aircraft_path)  # ConfigError naming the file if it does not read
    check_limit_state(objective, plain, "--objective")
    name = name or Path(file).stem
    if name in ("", ".", "..") or "/" in name or "\\" in name:
        raise ConfigError("harness falsify", [Problem("--name", name, "a folder name (no path separators)")])
    base = with_volume(plain, objective)
    for point in space.checkpoints():
        base.check(point, "--over")
    return Falsification(
        base=base, space=space, objective=objective, column=limit_state_column(objective), budget=budget, method=method,
        seed=seed, population=population or default_population(len(space.dims)), name=name,
        out_dir=Path(out) / "falsify" / name, sets=plain.fixed,
    )


def run_falsification(f: Falsification, executor, progress=None) -> Outcome:
    """The search, each generation flown as one batch; ``progress(done, budget, failed)`` after each."""
    runner = PointRunner(f.base, f.out_dir, executor)
    rows: list[dict] = []
    failed = [0]

    def objective_batch(points: list[Point]) -> list[float]:
        batch = runner.evaluate(points)
        for row in batch:
            if row.get("status") == "completed" and f.column not in row:
                raise ConfigError(f.base.base_text, [Problem("--objective", f.objective, f"a limit state the runs report: their rows have no column {f.column}")])
        rows.extend(batch)
        failed[0] += sum(r.get("status") != "completed" for r in batch)
        if progress:
            progress(len(rows), f.budget, failed[0])
        return [limit_state(r, f.column) for r in batch]

    if progress:
        progress(0, f.budget, 0)
    with executor.session():  # one pool of workers (or one cluster connection) for every generation
        result = search(objective_batch, f.space, f.budget, f.method, f.seed, f.population)
    return Outcome(f, result, tuple(rows), runner.flown, runner.reused)


# -- the worst case, as a scenario of its own ------------------------------------

def worst_table(f: Falsification, point: Point, suffix: str = "worst") -> dict:
    """The base file's table with the fixed overrides and the point's applied, renamed ``<name>_<suffix>``."""
    from harness.config.overrides import apply_overrides

    table = copy.deepcopy(f.base.base_table)
    problems: list[Problem] = []
    apply_overrides(table, f.base.overrides(point), problems)
    if problems:  # the point's run loaded with these overrides, so they apply
        raise ConfigError(f.base.base_text, problems)
    table["name"] = f"{table.get('name', f.name)}_{suffix}"[:100]
    return table


def reproduce_dirs(f: Falsification) -> tuple[str, ...]:
    """--aircraft-path a copy of the scenario needs elsewhere: the base's folder when it holds profiles, then the search's."""
    own = (str(f.base.base.parent),) if (f.base.base.parent / "profiles").is_dir() else ()
    return own + f.base.aircraft_path


def header_lines(f: Falsification, outcome: Outcome, path: str) -> list[str]:
    best = outcome.best
    values = ", ".join(f"{k} = {v!r}" for k, v in best.point)
    dirs = "".join(f" --aircraft-path {shlex.quote(d)}" for d in reproduce_dirs(f))
    found = "violates the requirement" if outcome.violation else "does not violate the requirement (the lowest found)"
    return [
        f"The worst case harness falsify found for {f.base.base_text} ({f.base.mode}): {f.objective} "
        f"({f.column}) {best.objective:+.6g} m, which {found},",
        f"at evaluation {best.index + 1} of {len(outcome.result.evaluations)} ({f.method}, seed {f.seed}, population {f.population}) over:",
        *(f"  {d.key} in [{d.low}, {d.high}]{' (integers)' if d.integer else ''}" for d in f.space.dims),
        f"The point: {values}.",
        f"The base file's table with these overrides applied{' and ' + ', '.join(f.base.fixed) if f.base.fixed else ''}; it needs nothing else.",
        f"Reproduce: harness run {shlex.quote(path)} --mode {f.base.mode}{dirs}",
        f"Search: {f.command()}",
    ]


def fly_worst(outcome: Outcome, record: bool = True):
    """``OUT/falsify/<name>/worst/``: scenario.toml and its flight (summary.json, timeseries.parquet,
    recording.rrd), committed as one folder as ``harness run`` commits a run. Returns the summary."""
    from harness.config.scenario import load_scenario
    from harness.flight import fly
    from harness.output.files import RunFolder, write_json_atomic, write_text_atomic
    from harness.results.timeseries import FILE_NAME, ParquetSink
    from harness.search.scenario_file import render_toml
    from harness.sim.setup import prepare_run

    f = outcome.falsification
    table = worst_table(f, outcome.best.point)
    final = f.out_dir / WORST / "scenario.toml"
    folder = RunFolder(f.out_dir, WORST)
    try:
        staged = folder.staging / "scenario.toml"
        write_text_atomic(staged, render_toml(table, header_lines(f, outcome, str(final))))
        dirs = tuple(Path(d) for d in reproduce_dirs(f))
        scenario = load_scenario(staged, (), dirs)
        setup = prepare_run(scenario, f.base.mode, str(final), ())
        series = ParquetSink(folder.staging / FILE_NAME, setup)
        summary = fly(setup, record_dir=folder.staging if record else None, series=series)
        write_json_atomic(folder.staging / "summary.json", summary.to_json())
        folder.commit()
    except BaseException:
        folder.abandon()
        raise
    return summary


def keep_worst(outcome: Outcome, keep_dir: Path) -> Path:
    """``DIR/<name>.toml``: the worst case with an ``[expect]`` stating the requirement it was searched against,
    so ``pytest --harness-suite DIR`` flies it as a regression test (failing while the law still violates it)."""
    from harness.output.files import write_text_atomic
    from harness.search.scenario_file import render_toml

    f = outcome.falsification
    table = worst_table(f, outcome.best.point, suffix="falsified")
    volume = volume_of(f.objective)
    expect = {"modes": [f.base.mode]}
    if volume is None:
        expect["max_intrusions"] = 0
    else:
        expect["clear_volumes"] = [volume]
    table["expect"] = expect
    path = Path(keep_dir) / f"{f.name}.toml"
    header = header_lines(f, outcome, str(path))
    header.insert(0, f"Regression case: [expect] states the requirement the search broke ({f.objective}: margin {outcome.best.objective:+.6g} m found);")
    header.insert(1, "it fails while the law still violates it.")
    Path(keep_dir).mkdir(parents=True, exist_ok=True)
    write_text_atomic(path, render_toml(table, header))
    return path

