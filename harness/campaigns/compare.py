"""``harness compare``: the same encounters flown by several laws, against the ``navigation_only`` reference.

A suite is a scenario file (one encounter), a folder of scenario files (one
encounter each, :mod:`harness.campaigns.suite`) or a sweep file (its design x
seeds, :mod:`harness.campaigns.sweep`). Every encounter is flown by every law
with the same seed (common random numbers: a difference between two laws is
not seed noise), and by ``navigation_only`` whether listed or not, since the
intrusion prevention rate, the domino effect parameter and the risk ratio are against it.

Switching an encounter to another law replaces its ``[law]`` table: the new
table keeps the keys every law shares (``SHARED_LAW_KEYS``), keeps the base's
own keys that the new law declares too (``navigation_only`` declares
roelofsen2015's), drops the others, and takes the law's ``--law-set`` keys.
A swept ``law.X`` applies to the laws that take ``X``. Every run is then the
base scenario with ``--set`` overrides only, the table given whole
(``--set 'law={kind = "mvp", K_per_s = 0.6}'``), so every row's ``command``
reruns it alone.

Runs are stored as they finish in ``OUT/compare/<name>/runs/<law>/<encounter>.json``
and a second pass reuses every run whose key (base file, mode, overrides,
look-ahead, profiles as flown) is unchanged. Conflicts are counted where the
run flies (:mod:`harness.results.conflicts`, fed the run's time series as it
is flown), so no time series travels back from a worker.
"""

import json
import re
import shlex
from dataclasses import dataclass, field, fields
from pathlib import Path

from harness.campaigns.keys import digest, fleet_digest, stored_run
from harness.config.files import read_table
from harness.config.laws import DEFAULT_LAW, LawNotFound, resolve_law
from harness.config.overrides import KeyPathError, parse_value, split_override
from harness.config.scenario import SHARED_LAW_KEYS, WORLDS, scenario_from_table
from harness.config.schema import ABSENT, ConfigError, Problem, toml_literal
from harness.output.files import clear_partials, write_json_atomic

REFERENCE_LAW = "navigation_only"
PAPER_LAW = "roelofsen2015"
# Paper units: two agents at the paper's Vmax (1 m/s) closing head-on cover its sensing range
# Rs = 30 m in 15 s, so no conflict is predicted earlier than the paper's sensor could show it.
# A time: in 6-DOF paper units it is multiplied by the scenario's time scale L / S.
DEFAULT_LOOKAHEAD_S = 15.0
KEY_VERSION = "compare/1"  # part of every run's key: a change to what a row holds re-flies stored runs
MODES = WORLDS + ("twin",)


@dataclass(frozen=True)
class Encounter:
    """One encounter of the suite, before a law is chosen."""

    index: int
    scenario: str  # the scenario file's stem (a sweep: its base's)
    base: Path  # resolved
    base_text: str  # as the user reaches it
    point: int  # a sweep's design point (else the scenario's number in the suite)
    replicate: int
    seed: int
    values: tuple  # ((swept key, value), ...)
    overrides: tuple[str, ...]  # every --set that is not the law's, the seed's included


@dataclass(frozen=True)
class LawRun:
    """One law flying one encounter."""

    index: int  # encounter x laws + the law's place: unique within the comparison
    law: str
    encounter: Encounter
    overrides: tuple[str, ...]
    dropped: tuple[str, ...]  # keys of the base's law table (or swept) this law does not take


@dataclass(frozen=True)
class Comparison:
    name: str
    suite: str  # as given
    kind: str  # "scenario", "folder" or "sweep"
    mode: str
    laws: tuple[str, ...]  # every law flown, the reference last unless listed
    listed: tuple[str, ...]  # the laws asked for
    law_sets: dict  # law -> {key: value} from --law-set
    keys: tuple[str, ...]  # a sweep's swept keys
    design: str  # a sweep's design ("grid", "random", "single"); "suite" otherwise
    encounters: tuple[Encounter, ...]
    lookahead_s: float  # paper units in 6-DOF paper units (scaled per run), else seconds
    aircraft_path: tuple[str, ...] = ()
    skipped: tuple[str, ...] = ()  # a folder's scenarios whose expect.modes excludes the mode's world
    base_laws: dict = field(default_factory=dict)  # base path -> its [law] table with the fixed law.* overrides folded in
    law_overrides: dict = field(default_factory=dict)  # base path -> those fixed law.* overrides, as given
    base_digests: dict = field(default_factory=dict)
    fleet_keys: dict = field(default_factory=dict, compare=False)  # (base, point) -> fleet digest (aircraft modes)

    def runs(self):
        """Every (encounter, law), encounter by encounter."""
        for e in self.encounters:
            for law in self.laws:
                yield self.law_run(e, law)

    @property
    def n_runs(self) -> int:
        return len(self.encounters) * len(self.laws)

    def law_run(self, e: Encounter, law: str) -> LawRun:
        base_law = self.base_laws[e.base]
        base_kind = str(base_law.get("kind", DEFAULT_LAW))
        takes = set(SHARED_LAW_KEYS) | set(declared_keys(law))
        swept_law = {k: v for k, v in e.values if k.startswith("law.")}
        dropped = [f"law.{k}" for k in base_law if k != "kind" and k not in takes]
        dropped = list(dict.fromkeys(dropped + [k for k in swept_law if k[4:] not in takes]))
        kept = tuple(o for o in e.overrides if _key(o) not in dropped)
        index = e.index * len(self.laws) + self.laws.index(law)
        if law == base_kind and not self.law_sets.get(law):
            return LawRun(index, law, e, self.law_overrides[e.base] + kept, ())
        table = {"kind": law} | {k: v for k, v in base_law.items() if k != "kind" and k in takes} | self.law_sets.get(law, {})
        return LawRun(index, law, e, (f"law={inline_table(table)}",) + kept, tuple(dropped))

    def run_key(self, run: LawRun) -> str:
        e = run.encounter
        extra = [list(self.aircraft_path)] if self.aircraft_path else []
        fleet = self.fleet_keys.get((e.base, e.point))
        if fleet is not None:
            extra.append({"profiles": fleet})
        return digest(json.dumps([KEY_VERSION, self.base_digests[e.base], self.mode, list(run.overrides), self.lookahead_s, *extra]).encode())

    def command(self, run: LawRun) -> str:
        sets = " ".join(f"--set {shlex.quote(s)}" for s in run.overrides)
        dirs = "".join(f" --aircraft-path {shlex.quote(d)}" for d in self.aircraft_path)
        return f"harness run {shlex.quote(run.encounter.base_text)} --mode {self.mode}{dirs}" + (f" {sets}" if sets else "")

    def task(self, run: LawRun):
        return (str(run.encounter.base), self.mode, run.overrides, self.aircraft_path, self.lookahead_s)


def _key(override: str) -> str:
    return override.partition("=")[0].strip()


def inline_table(table: dict) -> str:
    """A [law] table as one TOML inline table, as ``--set law=...`` takes it."""
    return "{" + ", ".join(f"{k} = {toml_literal(v)}" for k, v in table.items()) + "}"


def declared_keys(law: str) -> list[str]:
    return [f.name for f in fields(resolve_law(law).params)]


def law_slug(law: str) -> str:
    """A folder name for a law: its name where that is a safe one, else that made safe plus a digest."""
    safe = re.sub(r"[^A-Za-z0-9_.-]", "_", law)
    return safe if safe == law else f"{safe}-{digest(law.encode())[:6]}"


# --- reading the command's arguments ---------------------------------------------------


def parse_laws(text: str) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """``A,B,...`` -> (the laws listed, every law flown: the reference appended unless listed)."""
    listed = tuple(dict.fromkeys(w.strip() for w in text.split(",") if w.strip()))
    if not listed:
        raise ConfigError("--laws", [Problem("", text, "a comma-separated list of laws, e.g. roelofsen2015,mvp (installed names or package.module:function)")])
    problems = []
    for law in listed:
        try:
            resolve_law(law)
        except LawNotFound as exc:
            problems.append(Problem(law, ABSENT, exc.expected, note=True))
    if problems:
        raise ConfigError("--laws", problems)
    return listed, listed + (() if REFERENCE_LAW in listed else (REFERENCE_LAW,))


def parse_law_sets(texts, laws) -> dict:
    """``LAW.KEY=VALUE`` each -> {law: {key: value}}; LAW one of the laws flown, KEY one it takes."""
    out: dict = {}
    problems = []
    for text in texts:
        target, sep, value_text = text.partition("=")
        law, dot, key = target.strip().rpartition(".")
        if not sep or not dot or not law or not key:
            problems.append(Problem("", text, "LAW.KEY=VALUE, e.g. mvp.lookahead_s=20 (LAW as --laws names it, KEY one of its [law] keys)"))
            continue
        if law not in laws:
            problems.append(Problem(law, text, f"one of the laws flown: {', '.join(laws)}"))
            continue
        takes = [k for k in SHARED_LAW_KEYS if k != "kind"] + declared_keys(law)
        if key == "kind" or key not in takes:
            problems.append(Problem(f"{law}.{key}", text, f"; the [law] keys {law} takes: {', '.join(takes)}", unknown=True))
            continue
        out.setdefault(law, {})[key] = parse_value(value_text.strip())
    if problems:
        raise ConfigError("--law-set", problems)
    return out


def _split_sets(sets, source: str, kind_allowed: bool = False) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """(the law.* overrides, the others); a whole law table is refused, and so is a law.kind unless
    ``kind_allowed`` (a sweep's own: it names the base's law, which --laws then replaces)."""
    law, other, problems = [], [], []
    for text in sets:
        try:
            tokens, _ = split_override(text)
        except KeyPathError as exc:
            problems.append(Problem("", text, f"KEY=VALUE ({exc})"))
            continue
        if tokens[0] == "law":
            if len(tokens) != 2 or (tokens[1] == "kind" and not kind_allowed):
                problems.append(Problem(text, ABSENT, "compare chooses the law: name laws with --laws and their keys with --law-set LAW.KEY=VALUE", note=True))
                continue
            law.append(text)
        else:
            other.append(text)
    if problems:
        raise ConfigError(source, problems)
    return tuple(law), tuple(other)


def _seed(table: dict, sets) -> int:
    """The seed a scenario flies: the last --set seed=, else the file's (validated later)."""
    seed = table.get("seed", 0)
    for text in sets:
        tokens, value = split_override(text)
        if tokens == ["seed"]:
            seed = value
    return seed if isinstance(seed, int) and not isinstance(seed, bool) else 0


def _base_law(table: dict, law_sets: tuple[str, ...]) -> dict:
    base = dict(table.get("law", {})) if isinstance(table.get("law", {}), dict) else {}
    for text in law_sets:
        tokens, value = split_override(text)
        base[tokens[1]] = value
    return base


# --- loading a suite -------------------------------------------------------------------


def load_comparison(suite, laws: str, mode: str | None = None, name: str | None = None, sets=(), law_sets=(),
                    lookahead_s: float = DEFAULT_LOOKAHEAD_S, aircraft_path=()) -> Comparison:
    """Read and validate the suite, the laws and their keys, and every (encounter, law)'s scenario
    for the mode; ConfigError naming the file and key on any problem, before anything flies."""
    from harness.campaigns.suite import scenario_files

    listed, flown = parse_laws(laws)
    sets_law, sets_other = _split_sets(sets, "--set")
    by_law = parse_law_sets(law_sets, flown)
    if not lookahead_s > 0 or lookahead_s > 3600:
        raise ConfigError("--lookahead-s", [Problem("", lookahead_s, "a look-ahead time > 0 and <= 3600 s (paper units in 6-DOF paper units)")])
    if mode is not None and mode not in MODES:
        raise ConfigError("--mode", [Problem("", mode, f"one of {', '.join(MODES)}")])
    path = Path(suite)
    dirs = tuple(str(Path(d).resolve()) for d in aircraft_path)
    skipped = ()
    if path.is_dir():
        from harness.campaigns.suite import scenario_modes
        from harness.config.scenario import load_scenario

        kind, suite_name, design, keys = "folder", path.resolve().name, "suite", ()
        mode = mode or "unicycle"
        world = "6dof" if mode == "twin" else mode
        files, skipped = [], []
        for p in scenario_files(path):  # each checked in the worlds its expect.modes names, as baselines are
            (files if world in scenario_modes(load_scenario(p, (), dirs)) else skipped).append(p)
        if not files:
            raise ConfigError(str(path), [Problem("", ABSENT, f"no scenario here is checked in {world}: each names its worlds in expect.modes", note=True)])
        skipped = tuple(p.stem for p in skipped)
        bases = [(p, str(p), read_table(p, "scenario")) for p in files]
        encounters = []
        for n, (p, text, table) in enumerate(bases):
            encounters.append(Encounter(n, p.stem, p.resolve(), text, n, 0, _seed(table, sets_other), (), sets_other))
        fixed_law = {p.resolve(): sets_law for p, _, _ in bases}
    elif path.is_file():
        table = read_table(path, "scenario or sweep")
        if "base" in table:  # a sweep file names its base scenario
            from harness.campaigns.sweep import load_sweep

            campaign = load_sweep(path, dirs)
            if any(_key(o) == "seed" for o in sets_other):
                raise ConfigError("--set", [Problem("seed", ABSENT, "a sweep's own seed and seeds give every run its seed", note=True)])
            if "law.kind" in campaign.keys:
                raise ConfigError(str(path), [Problem('grid."law.kind"', ABSENT, "compare chooses the laws (--laws): sweep other keys", note=True)])
            fixed_law_sets, fixed_other = _split_sets(campaign.fixed, str(path), kind_allowed=True)
            kind, suite_name, design, keys = "sweep", campaign.name, campaign.design, campaign.keys
            mode = mode or campaign.mode
            bases = [(campaign.base, campaign.base_text, campaign.base_table)]
            encounters = []
            for spec in campaign.runs():
                swept = tuple(f"{k}={toml_literal(v)}" for k, v in spec.values)
                encounters.append(Encounter(
                    spec.index, campaign.base.stem, campaign.base, campaign.base_text, spec.point, spec.replicate,
                    campaign.seed + spec.replicate, spec.values, fixed_other + sets_other + swept + (f"seed={campaign.seed + spec.replicate}",),
                ))
            fixed_law = {campaign.base: fixed_law_sets + sets_law}
        else:
            kind, suite_name, design, keys = "scenario", path.stem, "suite", ()
            mode = mode or "unicycle"
            bases = [(path.resolve(), str(path), table)]
            encounters = [Encounter(0, path.stem, path.resolve(), str(path), 0, 0, _seed(table, sets_other), (), sets_other)]
            fixed_law = {path.resolve(): sets_law}
    else:
        raise ConfigError(str(path), [Problem("", ABSENT, "no such file or folder; expected a scenario file, a folder of scenario files or a sweep file")])
    if name is not None and not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,99}", name):
        raise ConfigError("--name", [Problem("", name, "a folder name: letters, digits, '_', '-', '.', starting with a letter or digit (at most 100)")])
    resolved = {Path(b).resolve(): t for b, _, t in bases}
    comparison = Comparison(
        name=name or suite_name, suite=str(suite), kind=kind, mode=mode, laws=flown, listed=listed, law_sets=by_law, keys=keys,
        design=design, encounters=tuple(encounters), lookahead_s=float(lookahead_s), aircraft_path=dirs, skipped=skipped,
        base_laws={b: _base_law(t, fixed_law[b]) for b, t in resolved.items()},
        law_overrides={b: fixed_law[b] for b in resolved},
        base_digests={b: digest(b.read_bytes()) for b in resolved},
    )
    _check_runs(comparison, resolved)
    return comparison


def _check_runs(comparison: Comparison, tables: dict):
    """Every law on every distinct encounter (a design point's first replicate), validated for the mode
    as its run will be; the profiles' digest of each, where aircraft fly (a law does not change them)."""
    from harness.config.search import search_path
    from harness.sim.setup import prepare_run

    problems = []
    seen = set()
    for e in comparison.encounters:
        if (e.base, e.point) in seen:
            continue
        seen.add((e.base, e.point))
        where = f"{e.scenario}" + (f" ({', '.join(f'{k}={toml_literal(v)}' for k, v in e.values)})" if e.values else "")
        for law in comparison.laws:
            run = comparison.law_run(e, law)
            try:
                scenario = scenario_from_table(tables[e.base], str(e.base), run.overrides, search_path(e.base.parent, comparison.aircraft_path))
                setup = prepare_run(scenario, comparison.mode, str(e.base), run.overrides)
            except ConfigError as exc:
                detail = "; ".join(exc.render().splitlines())
                problems.append(Problem(f"law {law}, {where}", ABSENT, detail, note=True))
                continue
            if comparison.mode != "unicycle" and (e.base, e.point) not in comparison.fleet_keys:
                comparison.fleet_keys[(e.base, e.point)] = fleet_digest(setup.profiles)
        if len(problems) >= 20:  # enough to act on; the rest would repeat them
            break
    if problems:
        raise ConfigError(comparison.suite, problems)


# --- flying ----------------------------------------------------------------------------


def fly_compared(base: str, mode: str, overrides: tuple[str, ...], aircraft_path: tuple[str, ...] = (), lookahead_s: float = DEFAULT_LOOKAHEAD_S) -> dict:
    """Fly one run and count its conflicts as it flies; never raises for a bad run (its row says
    what went wrong). Runs in a campaign worker: returns the row's figures, not the time series."""
    from harness.campaigns.rows import headline_row
    from harness.config.scenario import load_scenario
    from harness.flight import fly, prepare_run
    from harness.results.conflicts import ConflictSink

    try:
        setup = prepare_run(load_scenario(base, overrides, aircraft_path), mode, base, overrides)
        scale = 1.0 if setup.scaling is None else setup.scaling.time_scale_s  # a time, in paper units
        sink = ConflictSink(setup.agents.radius_m, lookahead_s * scale)
        summary = fly(setup, series=sink)
        row = headline_row(summary)
        row.pop("scaling", None)
        row |= compared_figures(summary, sink.episodes("unicycle" if mode == "unicycle" else "6dof"), lookahead_s * scale)
        return row
    except ConfigError as exc:
        return {"status": "error", "error": "; ".join(exc.render().splitlines())}
    except Exception as exc:  # noqa: BLE001 - one broken run must not stop a campaign
        return {"status": "error", "error": f"{type(exc).__name__}: {exc}"}


def compared_figures(summary, conflicts: int, lookahead_s: float) -> dict:
    """What compare adds to a run's headline row: LoS severities, conflicts, time at the turn-rate limit."""
    severities = [e.max_depth_m / (e.max_depth_m + e.min_distance_m) for p in summary.pairs for e in p.intrusions]
    return {
        "los_severity_max": max(severities) if severities else None,
        "los_severity_mean": sum(severities) / len(severities) if severities else None,
        "conflicts": conflicts,
        "lookahead_flown_s": lookahead_s,
        "max_turn_rate_limited_s": max(a.turn_rate_limited_s for a in summary.agents),
    }


def run_path(out_dir: Path, run: LawRun) -> Path:
    return out_dir / "runs" / law_slug(run.law) / f"{run.encounter.index:06d}.json"


def run_comparison(comparison: Comparison, out_dir: Path, executor, progress=None) -> tuple[list[dict], int]:
    """Every (encounter, law), resuming from what ``out_dir`` holds; (rows in encounter then law order, runs flown now)."""
    for law in comparison.laws:
        folder = out_dir / "runs" / law_slug(law)
        folder.mkdir(parents=True, exist_ok=True)
        clear_partials(folder)  # writes an interrupt cut short: their runs are redone
    order = {law: k for k, law in enumerate(comparison.laws)}
    rows: dict[tuple, dict] = {}
    todo = []
    for run in comparison.runs():
        doc = stored_run(run_path(out_dir, run), comparison.run_key(run))
        if doc is not None:
            rows[(run.encounter.index, order[run.law])] = doc
        else:
            todo.append(run)
    total = comparison.n_runs
    failed = sum(r["status"] != "completed" for r in rows.values())
    if progress:
        progress(len(rows), total, failed)
    tasks = ((run, comparison.task(run)) for run in todo)
    for run, result in executor.run(tasks, fn=fly_compared):
        doc = _row(comparison, run, result)
        write_json_atomic(run_path(out_dir, run), doc)
        rows[(run.encounter.index, order[run.law])] = doc
        failed += doc["status"] != "completed"
        if progress:
            progress(len(rows), total, failed)
    return [rows[k] for k in sorted(rows)], len(todo)


def _row(comparison: Comparison, run: LawRun, result: dict) -> dict:
    e = run.encounter
    doc = {"law": run.law, "encounter": e.index, "scenario": e.scenario, "point": e.point, "replicate": e.replicate, "seed": e.seed}
    doc |= {k: v for k, v in e.values}
    doc |= result
    doc["dropped_keys"] = " ".join(run.dropped) or "none"
    doc["command"] = comparison.command(run)
    doc["key"] = comparison.run_key(run)
    return doc
