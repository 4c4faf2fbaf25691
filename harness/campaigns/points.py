"""Runs at points a search chooses as it goes (falsification, rare-event estimates).

A point is a tuple of ``(key, value)`` pairs: the base scenario with those
``--set`` overrides after the fixed ones, so every run reruns alone as
``harness run BASE --mode MODE --set ...`` (its ``command``). Runs fly on the
campaign executors (:mod:`harness.campaigns.executors`); each finished run is
stored at once as ``OUT/runs/<key>.json``, named by its content key (the base
file, the mode, the overrides and, where aircraft fly, the profiles as flown:
:func:`harness.campaigns.keys.run_key`). A search asked for a point already
stored gets the stored row without flying it, so a seeded search interrupted
and started again replays its choices and resumes where it stopped; two
searches over one base share their runs.

Each point's row holds the run's headline figures (:func:`harness.campaigns.rows.headline_row`),
its values, command and key. The figure a search reads off a row is a limit-state
column (:func:`limit_state_column`): the paper's margin, or a separation volume's.
"""

import math
import os
import shlex
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from harness.campaigns.keys import digest, fleet_digest, run_key, stored_run
from harness.config.files import read_table
from harness.config.schema import ABSENT, ConfigError, Problem, toml_literal
from harness.output.files import clear_partials, write_json_atomic

Point = tuple[tuple[str, object], ...]

# Events a probability is estimated for, and the column whose value is negative exactly
# when the event happened (the limit state g; the event is g < 0).
EVENTS = {"intrusion": "min_margin_m", "nmac": "nmac_min_margin_m", "well_clear": "well_clear_suas_min_margin_m"}
# The volumes the events name: a run must check them (a unicycle run checks none by default).
EVENT_VOLUMES = {"nmac": "nmac", "well_clear": "well_clear_suas"}


def limit_state_column(name: str) -> str:
    """The row column a search minimises or an estimate thresholds at 0: ``margin`` or ``intrusion``
    (the paper's collision radius), ``nmac``, ``well_clear`` or any volume's name (its margin)."""
    if name in ("margin", "intrusion"):
        return "min_margin_m"
    if name in EVENTS:
        return EVENTS[name]
    return f"{name}_min_margin_m"


def volume_of(name: str) -> str | None:
    """The separation volume the limit state ``name`` is a margin to (None: the collision radius)."""
    if name in ("margin", "intrusion"):
        return None
    return EVENT_VOLUMES.get(name, name)


@dataclass(frozen=True)
class PointBase:
    """What every point's run shares: the base file, the mode, the fixed overrides."""

    base: Path  # resolved
    base_text: str  # as the user named it
    base_table: dict  # the base file's table, read once
    base_digest: str
    mode: str
    fixed: tuple[str, ...] = ()  # --set overrides before every point's own
    aircraft_path: tuple[str, ...] = ()  # --aircraft-path: searched after the base's folder

    def overrides(self, point: Point) -> tuple[str, ...]:
        return self.fixed + tuple(f"{k}={toml_literal(v)}" for k, v in point)

    def prepare(self, point: Point):
        """The point's run as it is flown (a :class:`harness.sim.setup.RunSetup`), or ConfigError."""
        from harness.config.scenario import scenario_from_table
        from harness.config.search import search_path
        from harness.sim.setup import prepare_run

        overrides = self.overrides(point)
        dirs = search_path(self.base.parent, self.aircraft_path)
        scenario = scenario_from_table(self.base_table, str(self.base), overrides, dirs)
        return prepare_run(scenario, self.mode, str(self.base), overrides)

    def run_key(self, point: Point) -> str:
        fleet = None if self.mode == "unicycle" else fleet_digest(self.prepare(point).profiles)
        return run_key(self.base_digest, self.mode, self.overrides(point), self.aircraft_path, fleet)

    def command(self, point: Point) -> str:
        sets = " ".join(f"--set {shlex.quote(s)}" for s in self.overrides(point))
        dirs = "".join(f" --aircraft-path {shlex.quote(d)}" for d in self.aircraft_path)
        return f"harness run {shlex.quote(self.base_text)} --mode {self.mode}{dirs} {sets}".rstrip()

    def check(self, point: Point, where: str) -> None:
        """ConfigError naming ``where`` (e.g. "--over") if the point's scenario does not load for the mode."""
        try:
            self.prepare(point)
        except ConfigError as exc:
            shown = ", ".join(f"{k}={toml_literal(v)}" for k, v in point)
            raise ConfigError(self.base_text, [Problem(where, ABSENT, f"{shown}: {'; '.join(exc.render().splitlines())}", note=True)]) from None


def load_base(path, mode: str, sets: Sequence[str] = (), aircraft_path: Sequence[str] = ()) -> PointBase:
    """The base of a search: ``path`` read once, ``sets`` checked when the first point is."""
    path = Path(path)
    table = read_table(path, "scenario")
    return PointBase(
        base=path.resolve(), base_text=os.path.normpath(str(path)), base_table=table, base_digest=digest(path.read_bytes()),
        mode=mode, fixed=tuple(sets), aircraft_path=tuple(str(Path(d).resolve()) for d in aircraft_path),
    )


def _custom_volumes(base: PointBase) -> list[str]:
    """The volumes the base file declares, and those its fixed ``--set custom_volumes.NAME...`` add."""
    from harness.config.overrides import KeyPathError, parse_key_path

    table = base.base_table.get("custom_volumes")
    names = list(table) if isinstance(table, dict) else []
    for text in base.fixed:
        try:
            tokens = parse_key_path(text.partition("=")[0].strip())
        except KeyPathError:
            continue  # the run's own check reports it
        if tokens[0] == "custom_volumes" and len(tokens) > 1 and isinstance(tokens[1], str):
            names.append(tokens[1])
    return list(dict.fromkeys(names))


def check_limit_state(name: str, base: PointBase, option: str) -> None:
    """ConfigError naming ``option`` unless ``name`` is a limit state the runs of ``base`` can report."""
    import difflib

    known = ["margin", "intrusion", "nmac", "well_clear", *(v for v in EVENT_VOLUMES.values() if v not in EVENTS), *_custom_volumes(base)]
    if name in known:
        return
    close = difflib.get_close_matches(name, known, n=1)
    hint = f' (did you mean "{close[0]}"?)' if close else ""
    raise ConfigError(base.base_text, [Problem(option, name, (
        "margin (= intrusion: the collision radius), nmac, well_clear (= well_clear_suas) or a volume the scenario declares "
        f"([custom_volumes.NAME], or --set custom_volumes.NAME...){hint}"))])


def _listed_volumes(base: PointBase):
    """The ``volumes`` list the runs fly with: the last ``--set volumes=[...]``, else the file's (None: the world's default)."""
    import tomllib

    listed = base.base_table.get("volumes")
    for text in base.fixed:  # the last --set volumes=[...] wins, as it does in the run
        key, _, value = text.partition("=")
        if key.strip() == "volumes":
            try:
                listed = tomllib.loads(f"v = {value}")["v"]
            except tomllib.TOMLDecodeError as exc:
                raise ConfigError("--set", [Problem("volumes", value.strip(), f'a TOML list of volume names, e.g. ["nmac"] ({exc})')]) from None
            if not isinstance(listed, list) or not all(isinstance(v, str) for v in listed):
                raise ConfigError("--set", [Problem("volumes", value.strip(), 'a TOML list of volume names, e.g. ["nmac"]')])
    return listed


def with_volume(base: PointBase, limit_state: str) -> PointBase:
    """``base`` with the separation volume ``limit_state`` needs checked in every run: a unicycle run checks
    none unless asked (``volumes``), a 6-DOF run the standard ones; a file's own list is kept and extended."""
    import dataclasses

    volume = volume_of(limit_state)
    if volume is None:
        return base
    listed = _listed_volumes(base)
    if isinstance(listed, list) and volume in listed:
        return base
    if listed is None and base.mode != "unicycle" and volume in EVENT_VOLUMES.values():
        return base  # 6-DOF runs check the standard volumes by default
    names = list(listed) if isinstance(listed, list) else ([] if base.mode == "unicycle" else list(EVENT_VOLUMES.values()))
    return dataclasses.replace(base, fixed=base.fixed + (f"volumes={toml_literal(names + [volume])}",))


def limit_state(row: dict, column: str) -> float:
    """A row's limit-state value; a run that did not complete its flight (a failure, an error) reads
    as what it reached before it ended, NaN when it has none."""
    value = row.get(column)
    return math.nan if value is None else float(value)


class PointRunner:
    """Flies points on an executor, each stored as it finishes in ``out_dir/runs`` and reused when asked for again."""

    def __init__(self, base: PointBase, out_dir: Path, executor, progress=None):
        self.base = base
        self.runs_dir = Path(out_dir) / "runs"
        self.executor = executor
        self.progress = progress  # progress(done, total, failed) over each evaluate() call
        self.flown = 0  # runs flown (not reused) by this runner
        self.reused = 0

    def prepare_folder(self):
        self.runs_dir.mkdir(parents=True, exist_ok=True)
        clear_partials(self.runs_dir)  # writes an interrupt cut short: their runs are redone

    def evaluate(self, points: Sequence[Point]) -> list[dict]:
        """Every point's row, in order; points already stored are read back, the others flown (each once)."""
        self.prepare_folder()
        keys = [self.base.run_key(p) for p in points]
        rows: dict[str, dict] = {}
        todo: dict[str, Point] = {}
        for key, point in zip(keys, points):
            if key in rows or key in todo:
                continue
            doc = stored_run(self.runs_dir / f"{key}.json", key)
            if doc is not None:
                rows[key] = doc
                self.reused += 1
            else:
                todo[key] = point
        total, failed = len(rows) + len(todo), sum(r["status"] != "completed" for r in rows.values())
        if self.progress:
            self.progress(len(rows), total, failed)
        b = self.base
        tasks = ((key, (str(b.base), b.mode, b.overrides(point), False, b.aircraft_path)) for key, point in todo.items())
        for key, result in self.executor.run(tasks):
            point = todo[key]
            doc = {"values": {k: v for k, v in point}} | result | {"command": b.command(point), "key": key}
            write_json_atomic(self.runs_dir / f"{key}.json", doc)
            rows[key] = doc
            self.flown += 1
            failed += doc["status"] != "completed"
            if self.progress:
                self.progress(len(rows), total, failed)
        return [rows[k] for k in keys]
