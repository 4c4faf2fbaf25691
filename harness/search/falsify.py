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
- A run that diverged (status ``failed``: a non-finite state, a ground impact) keeps
  the margin it reached before it ended; it is flagged, and the report lists it.
- A completed run whose limit state is empty observed no pair: a fleet over
  :data:`harness.sim.separation.DENSE_MONITOR_MAX_AGENTS` agents observes only the pairs
  that come within reach of the collision radius or of the volume. Its objective is
  +inf: no pair came near, ranked above (after) every finite margin but not an error.

Whether a key is searched over the reals or the integers is the setting's own type
(:func:`typed_space`), and every ``--over`` range is checked at the box's centre and
corners before anything flies (:func:`check_box`); margins are in the runs' length
unit (:mod:`harness.search.units`).
"""

import copy
import math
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
from harness.config.schema import ABSENT, ConfigError, Problem, show, toml_literal
from harness.search.optimizer import METHODS, SearchResult, default_population, search
from harness.search.space import Dimension, Point, Space, parse_over
from harness.search.units import LengthUnit, length_unit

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
    notes: tuple[str, ...] = ()  # what the command says on stderr before it flies (a key whose type could not be read)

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
    unit: LengthUnit  # the length unit of the margins: the worst case's run's (the box's centre's when there is none)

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
        """Evaluations whose run diverged (status failed): their objective is the margin reached before it ended."""
        return [i for i, r in enumerate(self.rows) if r.get("status") == "failed"]

    def errors(self) -> list[int]:
        return [i for i, r in enumerate(self.rows) if r.get("status") == "error"]

    def unobserved(self) -> list[int]:
        """Evaluations whose completed run observed no pair (objective +inf): none came within reach."""
        return [i for i, e in enumerate(self.result.evaluations) if e.objective == math.inf]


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
    space, notes = typed_space(base, space)
    check_box(base, space)
    return Falsification(
        base=base, space=space, objective=objective, column=limit_state_column(objective), budget=budget, method=method,
        seed=seed, population=population or default_population(len(space.dims)), name=name,
        out_dir=Path(out) / "falsify" / name, sets=plain.fixed, notes=notes,
    )


def _loads(base: PointBase, point: Point) -> bool:
    try:
        base.prepare(point)
    except ConfigError:
        return False
    return True


def over_text(d: Dimension) -> str:
    return f"--over {d.key}={d.low}:{d.high}"


def typed_space(base: PointBase, space: Space) -> tuple[Space, tuple[str, ...]]:
    """``space`` with each key real or integer as its setting is: a key that takes a float (a whole
    number written as one, alone over the base) is real however its bounds are written
    (``encounter.angle_deg=20:160`` searches the reals); one that takes only the integer is an
    integer key (``seed``, ``encounter.n_agents``). Where neither loads (the key's value is refused
    for another reason at that number), the written rule stays: both bounds integers make an
    integer key, and a note says so."""
    dims, notes, problems = [], [], []
    for d in space.dims:
        whole = round(0.5 * (d.low + d.high))  # tried as a float and as an integer: only the type differs
        if _loads(base, ((d.key, float(whole)),)):
            dims.append(Dimension(d.key, float(d.low), float(d.high), False))
        elif _loads(base, ((d.key, int(whole)),)):
            if not (float(d.low).is_integer() and float(d.high).is_integer()):
                problems.append(Problem(over_text(d), ABSENT, f"{d.key} is an integer setting: integer bounds, e.g. {math.ceil(d.low)}:{math.floor(d.high)}", note=True))
                continue
            dims.append(Dimension(d.key, int(d.low), int(d.high), True))
        else:
            dims.append(d)
            if d.integer:
                notes.append(f"note: {over_text(d)}: the type of {d.key} could not be read off the scenario (it does not load "
                             f"at {d.key}={whole}); searched over the integers {d.low} to {d.high}, as its bounds are written "
                             f"(write {float(d.low)}:{float(d.high)} for the reals)")
    if problems:
        raise ConfigError(base.base_text, problems)
    return Space(tuple(dims)), tuple(notes)


def _related(key: str, other: str) -> bool:
    """``key`` is ``other``, a key inside it or a table holding it."""
    return key == other or key.startswith((f"{other}.", f"{other}[")) or other.startswith((f"{key}.", f"{key}["))


def _fixed_keys(base: PointBase) -> list[str]:
    from harness.config.overrides import KeyPathError, key_name, parse_key_path

    keys = []
    for text in base.fixed:
        try:
            keys.append(key_name(parse_key_path(text.partition("=")[0].strip())))
        except KeyPathError:
            keys.append(text.partition("=")[0].strip())
    return keys


def check_box(base: PointBase, space: Space) -> None:
    """ConfigError unless the scenario loads for the mode at the box's centre and every corner (beyond
    8 keys: each key's two ends): a problem at a key of the box names its ``--over KEY=LOW:HIGH``
    and where in the box it failed; one at a ``--set`` key says so."""
    for where, point in space.checkpoints():
        try:
            base.prepare(point)
        except ConfigError as exc:
            raise ConfigError(base.base_text, [_box_problem(p, where, space, _fixed_keys(base)) for p in exc.problems]) from None


def _box_problem(p: Problem, where: str, space: Space, fixed: list[str]) -> Problem:
    if p.unknown:
        what = f"unknown key{p.expected}"
    elif p.note or not p.key:
        what = p.expected
    else:
        what = f"{'missing' if p.value is ABSENT else f'got {show(p.value)}'}; expected {p.expected}"
    dim = next((d for d in space.dims if p.key and _related(p.key, d.key)), None)
    if dim is not None:
        key = over_text(dim)
        if p.key != dim.key:
            what = f"{p.key}: {what}"
        return Problem(key, ABSENT, what if p.unknown else f"at {where}: {what}", note=True)
    if p.key and any(_related(p.key, k) for k in fixed):
        return Problem(f"{p.key} (set by --set)", ABSENT, what, note=True)
    return Problem(p.key or "--over", ABSENT, f"{what} (at {where} of the --over box)", note=True)


def objective_of(row: dict, column: str) -> float:
    """The row's limit state (:func:`harness.campaigns.points.limit_state`: NaN for a run without one); a
    completed run whose column is empty observed no pair within reach (a fleet over 64 agents observes
    only the pairs near enough): +inf, no pair came near, not an error."""
    if row.get("status") == "completed" and column in row and row[column] is None:
        return math.inf
    return limit_state(row, column)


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
        return [objective_of(r, f.column) for r in batch]

    if progress:
        progress(0, f.budget, 0)
    with executor.session():  # one pool of workers (or one cluster connection) for every generation
        result = search(objective_batch, f.space, f.budget, f.method, f.seed, f.population)
    unit = length_unit(f.base.prepare(result.best.point if result.best is not None else f.space.centre()))
    return Outcome(f, result, tuple(rows), runner.flown, runner.reused, unit)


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
    note = outcome.unit.note()
    return [
        f"The worst case harness falsify found for {f.base.base_text} ({f.base.mode}): {f.objective} "
        f"({f.column}) {outcome.unit.text(best.objective, '+.6g')}, which {found},",
        f"at evaluation {best.index + 1} of {len(outcome.result.evaluations)} ({f.method}, seed {f.seed}, population {f.population}) over:",
        *(f"  {d.key} in [{d.low}, {d.high}]{' (integers)' if d.integer else ''}" for d in f.space.dims),
        *([note[0].upper() + note[1:] + "."] if note else []),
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


def _requirement(f: Falsification) -> dict:
    """The [expect] of the requirement searched against: no intrusion, or no pair inside the volume."""
    volume = volume_of(f.objective)
    return {"modes": [f.base.mode], **({"max_intrusions": 0} if volume is None else {"clear_volumes": [volume]})}


def kept_text(outcome: Outcome, path: Path) -> str:
    """What ``--keep`` wrote and why, as the command prints it."""
    f = outcome.falsification
    stated = ", ".join(f"{k} = {toml_literal(v)}" for k, v in _requirement(f).items() if k != "modes")
    lowest = outcome.unit.text(outcome.best.objective)
    if outcome.violation:
        return f"kept {path}: the violation ({f.objective} {lowest}); its [expect] ({stated}) fails while the law violates the requirement"
    return (f"kept {path}: no violation was found; the closest case the search flew ({f.objective} {lowest}), with the requirement as "
            f"its [expect] ({stated}), which it meets now: it fails if a change makes this case violate it")


def keep_worst(outcome: Outcome, keep_dir: Path) -> Path:
    """``DIR/<name>.toml``: the worst case with an ``[expect]`` stating the requirement it was searched against,
    so ``pytest --harness-suite DIR`` flies it as a regression test. After a violation it fails while the
    law still violates it; when none was found the case is the closest the search came, and it passes
    until a change makes it violate the requirement (its header says which, and the margin found)."""
    from harness.output.files import write_text_atomic
    from harness.search.scenario_file import render_toml

    f = outcome.falsification
    table = worst_table(f, outcome.best.point, suffix="falsified")
    table["expect"] = _requirement(f)
    path = Path(keep_dir) / f"{f.name}.toml"
    lowest = outcome.unit.text(outcome.best.objective, "+.6g")
    if outcome.violation:
        intro = [f"Regression case: [expect] states the requirement the search broke ({f.objective}: margin {lowest} found);",
                 "it fails while the law still violates it."]
    else:
        intro = [f"Regression case: no violation was found; this is the closest the search came ({f.objective}: lowest margin {lowest}).",
                 "[expect] states the requirement searched against, which it meets now: it fails if a change makes this case violate it.",
                 "Not evidence of safety outside the points the search flew."]
    header = intro + header_lines(f, outcome, str(path))
    Path(keep_dir).mkdir(parents=True, exist_ok=True)
    write_text_atomic(path, render_toml(table, header))
    return path

