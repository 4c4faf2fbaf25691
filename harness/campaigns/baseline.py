"""Separation-margin baselines of a scenario suite, and the check against them.

A suite (:mod:`harness.campaigns.suite`) is a folder of scenario files, by default the
shipped ``scenarios/`` with its baselines in ``tests/baselines/``. ``harness baseline
update`` flies every scenario in each world it is checked in, each also at twice its rates
(the step check, :mod:`harness.results.convergence`), and records per scenario and mode
the run's status, minimum margin, intrusions, arrival, whether its own ``[expect]`` holds
and whether it is converged at its rates, in ``BASELINES/<scenario>.json`` (the worlds not
flown this time keep their records). ``harness baseline check`` flies them again (with any
``--set`` overrides, to try a change) and fails when:

* an intrusion appears, an agent that arrived no longer does, or the scenario's own
  ``[expect]`` does not hold; or
* a margin drops by more than ``TOLERANCE`` of the recorded margin; or
* with ``--check-step``, a scenario recorded as converged no longer is.

:func:`judge` is that verdict, for the command and for the pytest plugin alike.

The same scenario gives the same numbers bit for bit on one machine; the
tolerance covers other platforms' floating point (libm, BLAS), which moves
6-DOF margins by well under 1 %, while a real change to the law, the loops
or the models moves them by more (halving Ra costs the head-on 9 %).
"""

import math
import shlex
import time
from dataclasses import dataclass
from pathlib import Path

from harness.campaigns.executors import run_one
from harness.campaigns.suite import BASELINE_DIR, BASELINES_SUBDIR, SCENARIO_DIR, Case, aircraft_path_words, default_baselines, record_command, suite_cases
from harness.campaigns.sweep import RunSpec
from harness.config.files import read_table
from harness.config.scenario import WORLDS, load_scenario
from harness.config.schema import ABSENT, ConfigError, Problem
from harness.output.files import write_json_atomic
from harness.output.tables import text_table

MODES = WORLDS  # both worlds; twin would fly each again
TOLERANCE = 0.01  # relative drop of a margin that fails the check (see the module text)
RECORDED = ("status", "error", "min_margin_m", "intrusions", "all_arrived", "expect_passed", "step")
# What a completed run's record must hold for the check to read it (a hand-edited file may not).
# (A fleet of one has no pair, so no margin: null.)
RECORD_TYPES = {
    "status": (str,), "min_margin_m": (int, float, type(None)), "intrusions": (int,), "all_arrived": (bool,), "expect_passed": (bool,),
}
EXPECTED = {str: "a string", bool: "true or false", int: "an integer"}


def _cases(cases) -> list[Case]:
    return list(cases) if cases is not None else suite_cases(SCENARIO_DIR)


def _tasks(cases, overrides, step: bool, aircraft_path=()):
    tasks = []
    for case in cases:
        spec = RunSpec(len(tasks), len(tasks), 0, (("scenario", case.scenario), ("mode", case.mode)), tuple(overrides))
        tasks.append((spec, (str(case.path), case.mode, tuple(overrides), step, tuple(aircraft_path))))
    return tasks


def validate(cases, overrides, aircraft_path=()) -> None:
    """Every case with the overrides, as a run would load it: bad input shows before any flight."""
    from harness.sim.setup import prepare_run

    for case in cases:
        prepare_run(load_scenario(case.path, overrides, aircraft_path), case.mode, str(case.path), overrides)


def measure_one(base: str, mode: str, overrides: tuple[str, ...], step: bool = False, aircraft_path: tuple[str, ...] = ()) -> dict:
    """One case flown (:func:`run_one`): what a baseline records, and the wall time, which it does not."""
    started = time.monotonic()
    row = run_one(base, mode, overrides, step, aircraft_path)
    return {k: row[k] for k in RECORDED if k in row} | {"wall_s": time.monotonic() - started}


def fly_all(executor, cases=None, overrides=(), progress=None, step: bool = False, aircraft_path=()) -> dict:
    """{scenario: {mode: measurement}} for ``cases`` (default: the shipped scenarios in both worlds)."""
    tasks = _tasks(_cases(cases), overrides, step, aircraft_path)
    out: dict = {}
    done = failed = 0
    for spec, row in executor.run(tasks, measure_one):
        values = dict(spec.values)
        out.setdefault(values["scenario"], {})[values["mode"]] = row
        done += 1
        failed += row.get("status") != "completed"
        if progress:
            progress(done, len(tasks), failed)
    return out


def baseline_path(directory: Path, scenario: str) -> Path:
    return Path(directory) / f"{scenario}.json"


def write_baselines(measured: dict, directory: Path = BASELINE_DIR, kept: dict | None = None) -> list[Path]:
    """One file per scenario: the worlds measured now, beside those in ``kept`` ({scenario: {mode:
    record}}: recorded before and not flown now). Only what :data:`RECORDED` names is written."""
    written = []
    for name, modes in sorted(measured.items()):
        records = dict((kept or {}).get(name, {})) | {m: {k: v[k] for k in RECORDED if k in v} for m, v in modes.items()}
        path = baseline_path(directory, name)
        write_json_atomic(path, {m: records[m] for m in sorted(records)})
        written.append(path)
    return written


def read_baseline(path: Path) -> dict | None:
    """A scenario's recorded worlds, checked enough for :func:`judge` to read; None when there is no file."""
    path = Path(path)
    if not path.exists():
        return None
    table = read_table(path, "baseline (.json)")
    problems = []
    for mode, record in table.items():
        if mode not in MODES:
            problems.append(Problem(mode, record, f"; a baseline holds the worlds {', '.join(MODES)}", unknown=True))
            continue
        if not isinstance(record, dict):
            problems.append(Problem(mode, record, "a table (the record of one world)"))
            continue
        problems += _record_problems(mode, record)
    if problems:
        raise ConfigError(str(path), problems)
    return table


def _record_problems(mode: str, record: dict) -> list[Problem]:
    """What keeps the check from reading one world's record (JSON reads NaN and 1e400 as numbers)."""
    again = " (re-record it with harness baseline update)"
    problems = []
    required = RECORD_TYPES if record.get("status") == "completed" else {"status": (str,)}
    for key, types in required.items():
        value = record.get(key, ABSENT)
        if key == "min_margin_m":
            number = isinstance(value, (int, float)) and not isinstance(value, bool)
            if value is not None and not (number and math.isfinite(value)):
                problems.append(Problem(f"{mode}.{key}", value, "a finite number, or null for a fleet of one" + again))
        elif value is ABSENT or isinstance(value, bool) != (bool in types) or not isinstance(value, types):
            problems.append(Problem(f"{mode}.{key}", value, EXPECTED[types[0]] + again))
    step = record.get("step")  # absent or null: the update that wrote it flew no step check
    if step is not None and not isinstance(step, dict):
        problems.append(Problem(f"{mode}.step", step, "null or a table with converged = true or false" + again))
    elif step is not None and not isinstance(step.get("converged", ABSENT), bool):
        problems.append(Problem(f"{mode}.step.converged", step.get("converged", ABSENT), "true or false" + again))
    return problems


def read_baselines(directory: Path = BASELINE_DIR, names=None) -> dict:
    """{scenario: {mode: record}} of every baseline file in ``directory`` (or of the scenarios ``names``)."""
    directory = Path(directory)
    paths = sorted(directory.glob("*.json")) if names is None else [baseline_path(directory, n) for n in names]
    return {p.stem: found for p in paths if (found := read_baseline(p)) is not None}


@dataclass(frozen=True)
class Verdict:
    scenario: str
    mode: str
    baseline_margin_m: float | None
    margin_m: float | None
    baseline_intrusions: int | None
    intrusions: int | None
    problem: str  # "" when it holds
    wall_s: float | None = None  # the run's wall time (not a result: it is never recorded)
    recorded: bool = True  # a baseline exists
    run_error: bool = False  # the harness could not fly it (status "error"), as against a failed check

    @property
    def ok(self) -> bool:
        return not self.problem

    @property
    def change(self) -> float | None:
        if self.baseline_margin_m is None or self.margin_m is None:
            return None
        return self.margin_m - self.baseline_margin_m


def _problem(base, now, tolerance, record_hint: str) -> str:
    if base is None:
        return f"no baseline: record it with {record_hint}"
    if now is None:
        return "not flown (scenario missing?)"
    if base["status"] != "completed":
        return f"the baseline records a run that did not complete ({base['status']}): re-record it with {record_hint}"
    if now["status"] != "completed":
        return f"run {now['status']}: {now.get('error', '')}"
    if now["intrusions"] > base["intrusions"]:
        return f"intrusions {base['intrusions']} -> {now['intrusions']}"
    if base["all_arrived"] and not now["all_arrived"]:
        return "an agent no longer arrives"
    if now.get("expect_passed") is False:
        return "its own [expect] no longer holds" if base.get("expect_passed") else "its own [expect] does not hold"
    was, margin = base["min_margin_m"], now["min_margin_m"]
    if (was is None) != (margin is None):
        return f"margin {'-' if was is None else format(was, '.3f')} -> {'-' if margin is None else format(margin, '.3f')} m: the fleet changed"
    if margin is not None and margin < was - tolerance * abs(was):
        if was == 0:  # no relative drop from 0: in metres
            return f"margin dropped by {was - margin:.3f} m from the recorded 0 m (tolerance {100 * tolerance:g} % of it: none)"
        drop = 100 * (was - margin) / abs(was)
        return f"margin dropped by {drop:.1f} % (tolerance {100 * tolerance:g} %)"
    step_now, step_base = now.get("step"), base.get("step")
    if step_now is not None and step_base is not None and step_base.get("converged") and not step_now.get("converged"):
        return "no longer converged at its rates (run it with --check-step)"
    return ""


def judge(scenario: str, mode: str, base: dict | None, now: dict | None, tolerance: float = TOLERANCE, record_hint: str | None = None) -> Verdict:
    """One case's verdict: its run ``now`` against its recorded ``base`` (either may be None).
    ``harness baseline check`` and the pytest plugin both judge here."""
    hint = record_hint or record_command(SCENARIO_DIR, BASELINE_DIR, scenario, mode)
    margin = lambda record: None if record is None else record.get("min_margin_m")  # noqa: E731
    count = lambda record: None if record is None else record.get("intrusions")  # noqa: E731
    return Verdict(
        scenario, mode, margin(base), margin(now), count(base), count(now), _problem(base, now, tolerance, hint),
        wall_s=None if now is None else now.get("wall_s"), recorded=base is not None,
        run_error=now is not None and now.get("status") == "error",
    )


def compare(baselines: dict, measured: dict, tolerance: float = TOLERANCE, record_hint=None) -> list[Verdict]:
    """Every (scenario, mode) in either; ``record_hint(scenario, mode)`` says how to record a missing baseline."""
    verdicts = []
    for name in sorted(set(baselines) | set(measured)):
        for mode in MODES:
            base = baselines.get(name, {}).get(mode)
            now = measured.get(name, {}).get(mode)
            if base is None and now is None:
                continue
            verdicts.append(judge(name, mode, base, now, tolerance, record_hint(name, mode) if record_hint else None))
    return verdicts


def diff_table(verdicts: list[Verdict], baselines: dict) -> str:
    """The check's table, one row per verdict; control characters (a file name may hold them) as
    escapes before the columns are measured, so every row lines up."""
    from harness.output.text import printable

    def f(v, spec=".3f"):
        return "-" if v is None else format(v, spec)

    def converged(v):
        step = baselines.get(v.scenario, {}).get(v.mode, {}).get("step")
        return "-" if step is None else ("yes" if step.get("converged") else "no")

    header = ("scenario", "mode", "baseline margin m", "margin m", "change m", "intrusions", "converged (recorded)", "verdict")
    rows = [
        tuple(map(printable, (
            v.scenario, v.mode, f(v.baseline_margin_m), f(v.margin_m), f(v.change, "+.3f"),
            f"{'-' if v.baseline_intrusions is None else v.baseline_intrusions} -> {'-' if v.intrusions is None else v.intrusions}",
            converged(v), "ok" if v.ok else f"FAIL: {v.problem}",
        )))
        for v in verdicts
    ]
    return "\n".join(text_table(header, rows))


def failure_text(verdict: Verdict, baselines: dict, path: Path, overrides=(), aircraft_path=()) -> str:
    """What a failed case reports (the plugin's failure, a JUnit failure): its verdict, its diff row, and how to fly it."""
    text = f"{verdict.scenario} {verdict.mode}: {verdict.problem}\n" + diff_table([verdict], baselines)
    if verdict.recorded and not verdict.ok:
        fly = ["harness", "run", str(path), "--mode", verdict.mode, "--no-record", *aircraft_path_words(aircraft_path),
               *(w for o in overrides for w in ("--set", o))]
        text += f"\nfly it: {shlex.join(fly)}"
    return text


def check_case(case: Case, scenario_dir: Path, baseline_dir: Path, overrides=(), aircraft_path=()) -> tuple[Verdict, str]:
    """One case flown in this process (its aircraft found along its folder, then ``aircraft_path``)
    and judged as ``harness baseline check`` judges it (the pytest plugin's test): its verdict and,
    when it fails, what it reports."""
    recorded = read_baseline(baseline_path(baseline_dir, case.scenario)) or {}
    now = measure_one(str(case.path), case.mode, tuple(overrides), aircraft_path=tuple(str(d) for d in aircraft_path))
    hint = record_command(scenario_dir, baseline_dir, case.scenario, case.mode, aircraft_path)
    verdict = judge(case.scenario, case.mode, recorded.get(case.mode), now, record_hint=hint)
    return verdict, "" if verdict.ok else failure_text(verdict, {case.scenario: recorded}, case.path, overrides, aircraft_path)


# -- the command ------------------------------------------------------------

def add_parser(sub, aircraft_path_arg) -> None:
    """``harness baseline {update,check}``."""
    import os

    base = sub.add_parser("baseline", help="record (update) or check the separation margins of a scenario suite (default: the shipped scenarios)")
    base.add_argument("action", choices=("update", "check"))
    base.add_argument("--scenarios", metavar="DIR", help="the suite: the *.toml files directly in DIR (default: the project's scenarios/)")
    base.add_argument(
        "--baselines", metavar="DIR",
        help="where the suite's baselines are read and written, one JSON per scenario (default: the project's tests/baselines/ "
        f"for its scenarios/, DIR/{BASELINES_SUBDIR}/ for any other --scenarios DIR)",
    )
    base.add_argument("--mode", action="append", choices=MODES, help="only this mode (repeatable; default: each scenario's expect.modes, or both)")
    base.add_argument("--scenario", action="append", metavar="NAME", help="only this scenario, by file stem (repeatable)")
    base.add_argument("--set", action="append", metavar="KEY=VALUE", help="check: fly every scenario with this override, e.g. law.Ra_m=2")
    base.add_argument("--workers", type=int, default=os.cpu_count() or 1, help="local processes (default: one per core)")
    base.add_argument("--check-step", action="store_true", help="check: also fly each at twice the rates and fail where a scenario recorded as converged no longer is")
    base.add_argument("--junit", metavar="FILE", help="check: also write the verdicts as JUnit XML (one test case per scenario and mode) to FILE")
    aircraft_path_arg(base)
    base.set_defaults(func=baseline_command)


def baseline_command(args) -> int:
    from harness.campaigns.executors import LocalExecutor
    from harness.config.search import extra_dirs
    from harness.output.progress import campaign_progress
    from harness.output.text import printable

    scenario_dir = Path(args.scenarios) if args.scenarios else SCENARIO_DIR
    baseline_dir = Path(args.baselines) if args.baselines else default_baselines(scenario_dir)
    overrides = tuple(args.set or ())
    update = args.action == "update"
    if update and overrides:
        raise ConfigError("--set", [Problem("", " ".join(overrides), "no overrides for update: a baseline records the scenarios as they are")])
    if update and args.junit:
        raise ConfigError("--junit", [Problem("", args.junit, "only with check: update records, it judges nothing")])
    _check_destinations(baseline_dir, args.junit)
    aircraft_path = tuple(str(d) for d in extra_dirs(args.aircraft_path))
    cases = suite_cases(scenario_dir, args.mode, args.scenario, aircraft_path)
    validate(cases, overrides, aircraft_path)
    names = sorted({c.scenario for c in cases})
    recorded = read_baselines(baseline_dir, names)  # a damaged file is bad input, before anything flies
    executor = LocalExecutor(args.workers)
    measured = fly_all(executor, cases, overrides, progress=campaign_progress(f"baseline {args.action}"), step=update or args.check_step, aircraft_path=aircraft_path)
    if update:
        return _record(cases, measured, recorded, baseline_dir, printable, aircraft_path)
    wanted = {(c.scenario, c.mode) for c in cases}
    baselines = {n: {m: r for m, r in modes.items() if (n, m) in wanted} for n, modes in recorded.items()}
    verdicts = compare(baselines, measured, record_hint=lambda n, m: record_command(scenario_dir, baseline_dir, n, m, args.aircraft_path))
    print(diff_table(verdicts, baselines))
    failed = [v for v in verdicts if not v.ok]
    if args.junit:
        from harness.campaigns.junit import write_verdicts

        paths = {c.scenario: c.path for c in cases}
        write_verdicts(Path(args.junit), scenario_dir, verdicts, baselines, paths, overrides, args.aircraft_path)
        print(f"wrote {printable(args.junit)}")
    print(f"baseline check: {len(verdicts) - len(failed)} of {len(verdicts)} hold" + (f"; {len(failed)} FAIL" if failed else ""))
    return 0 if not failed else 1


def _blocking_file(path: Path) -> Path | None:
    """The file (not a folder) at ``path`` or above it, if one keeps a folder from being made there."""
    for place in (path, *path.parents):
        if place.exists():
            return None if place.is_dir() else place
    return None


def _check_destinations(baseline_dir: Path, junit: str | None) -> None:
    """Where the command reads and writes, checked before anything flies: the baselines a folder
    (update makes it if missing), the JUnit report a file in a folder (made if missing)."""
    if (blocking := _blocking_file(Path(baseline_dir))) is not None:
        raise ConfigError("--baselines", [Problem("", str(baseline_dir), f"{baseline_dir}: {blocking} is a file; expected a folder")])
    if junit is None:
        return
    if Path(junit).is_dir():
        raise ConfigError("--junit", [Problem("", junit, f"{junit}: a folder; expected a file to write")])
    if (blocking := _blocking_file(Path(junit).parent)) is not None:
        raise ConfigError("--junit", [Problem("", junit, f"{junit}: {blocking} is a file; expected a file in a folder")])


def _record(cases, measured, recorded, baseline_dir: Path, printable, aircraft_path=()) -> int:
    """Write the baselines of the runs that completed; say which did not (exit 1), and where a
    scenario's own [expect] does not hold (the check will fail until it does)."""
    complete = {n: {m: r for m, r in modes.items() if r.get("status") == "completed"} for n, modes in measured.items()}
    for name, modes in sorted(measured.items()):
        for mode, r in sorted(modes.items()):
            if r.get("status") != "completed":
                print(printable(f"{name} {mode}: run {r.get('status')}: {r.get('error', '')}; its baseline is not written"))
            elif r.get("expect_passed") is False:
                print(printable(f"{name} {mode}: recorded, but its own [expect] does not hold: the check fails until it does"))
    # worlds recorded before and not flown now stay, while the scenario is still checked in them
    declared = {c.scenario: load_scenario(c.path, (), aircraft_path).expect.modes or MODES for c in cases}
    kept = {n: {m: r for m, r in recorded.get(n, {}).items() if m in declared[n] and m not in complete[n]} for n in complete}
    for path in write_baselines({n: m for n, m in complete.items() if m}, baseline_dir, kept):
        print(f"wrote {printable(path)}")
    return 0 if all(complete[n].keys() == measured[n].keys() for n in measured) else 1
