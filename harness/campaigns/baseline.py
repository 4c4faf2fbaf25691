"""Separation-margin baselines of the shipped scenarios, and the check against them.

``harness baseline update`` flies every shipped scenario (``scenarios/*.toml``)
in the unicycle and 6-DOF worlds, each also at twice its rates (the step
check, :mod:`harness.results.convergence`), and records per scenario and
mode the run's status, minimum margin, intrusions, arrival, whether its own
``[expect]`` holds and whether it is converged at its rates, in
``tests/baselines/<scenario>.json``. ``harness baseline check`` flies them
again (with any ``--set`` overrides, to try a change) and fails when:

* an intrusion appears, an agent that arrived no longer does, or the
  scenario's own ``[expect]`` stops holding; or
* a margin drops by more than ``TOLERANCE`` of the recorded margin; or
* with ``--check-step``, a scenario recorded as converged no longer is.

The same scenario gives the same numbers bit for bit on one machine; the
tolerance covers other platforms' floating point (libm, BLAS), which moves
6-DOF margins by well under 1 %, while a real change to the law, the loops
or the models moves them by more (halving Ra costs the head-on 9 %).
"""

import json
from dataclasses import dataclass
from pathlib import Path

from harness.campaigns.sweep import RunSpec
from harness.config.schema import ABSENT, ConfigError, Problem
from harness.output.files import write_json_atomic
from harness.output.tables import text_table
from harness.sim.setup import WORLDS

ROOT = Path(__file__).resolve().parents[2]
SCENARIO_DIR = ROOT / "scenarios"
BASELINE_DIR = ROOT / "tests" / "baselines"
MODES = WORLDS  # both worlds; twin would fly each again
TOLERANCE = 0.01  # relative drop of a margin that fails the check (see the module text)
RECORDED = ("status", "error", "min_margin_m", "intrusions", "all_arrived", "expect_passed", "step")


def shipped_scenarios(directory: Path = SCENARIO_DIR) -> list[Path]:
    """The scenarios the baselines guard; none found is bad input, never a pass."""
    found = sorted(directory.glob("*.toml"))
    if not found:
        raise ConfigError(str(directory), [Problem("", ABSENT, (
            "no scenario files (*.toml) here: the baselines guard the project's own scenarios/, "
            "which an installation without -e does not carry; run from a checkout installed with pip install -e ."
        ))])
    return found


def _tasks(scenarios, modes, overrides, step: bool, aircraft_path=()):
    tasks = []
    for path in scenarios:
        for mode in modes:
            spec = RunSpec(len(tasks), len(tasks), 0, (("scenario", path.stem), ("mode", mode)), tuple(overrides))
            tasks.append((spec, (str(path), mode, tuple(overrides), step, tuple(aircraft_path))))
    return tasks


def validate(scenarios, modes, overrides, aircraft_path=()) -> None:
    """Every scenario and mode with the overrides, as a run would load it: bad input shows before any flight."""
    from harness.config.scenario import load_scenario
    from harness.sim.setup import prepare_run

    for path in scenarios:
        scenario = load_scenario(path, overrides, aircraft_path)
        for mode in modes:
            prepare_run(scenario, mode, str(path), overrides)


def fly_all(executor, scenarios=None, modes=MODES, overrides=(), progress=None, step: bool = False, aircraft_path=()) -> dict:
    """{scenario: {mode: measurement}} for the shipped scenarios."""
    scenarios = scenarios or shipped_scenarios()
    tasks = _tasks(scenarios, modes, overrides, step, aircraft_path)
    out: dict = {}
    done = failed = 0
    for spec, row in executor.run(tasks):
        values = dict(spec.values)
        out.setdefault(values["scenario"], {})[values["mode"]] = {k: row.get(k) for k in RECORDED if k in row}
        done += 1
        failed += row.get("status") != "completed"
        if progress:
            progress(done, len(tasks), failed)
    return out


def write_baselines(measured: dict, directory: Path = BASELINE_DIR) -> list[Path]:
    directory.mkdir(parents=True, exist_ok=True)
    written = []
    for name, modes in sorted(measured.items()):
        path = directory / f"{name}.json"
        write_json_atomic(path, {m: modes[m] for m in sorted(modes)})
        written.append(path)
    return written


def read_baselines(directory: Path = BASELINE_DIR) -> dict:
    return {p.stem: json.loads(p.read_text()) for p in sorted(directory.glob("*.json"))}


@dataclass(frozen=True)
class Verdict:
    scenario: str
    mode: str
    baseline_margin_m: float | None
    margin_m: float | None
    baseline_intrusions: int | None
    intrusions: int | None
    problem: str  # "" when it holds

    @property
    def ok(self) -> bool:
        return not self.problem

    @property
    def change(self) -> float | None:
        if self.baseline_margin_m is None or self.margin_m is None:
            return None
        return self.margin_m - self.baseline_margin_m


def _problem(base, now, tolerance) -> str:
    if base is None:
        return "no baseline (run harness baseline update)"
    if now is None:
        return "not flown (scenario missing?)"
    if now["status"] != "completed":
        return f"run {now['status']}: {now.get('error', '')}"
    if now["intrusions"] > base["intrusions"]:
        return f"intrusions {base['intrusions']} -> {now['intrusions']}"
    if base["all_arrived"] and not now["all_arrived"]:
        return "an agent no longer arrives"
    if base.get("expect_passed") and now.get("expect_passed") is False:
        return "its own [expect] no longer holds"
    if now["min_margin_m"] < base["min_margin_m"] - tolerance * abs(base["min_margin_m"]):
        drop = 100 * (base["min_margin_m"] - now["min_margin_m"]) / abs(base["min_margin_m"])
        return f"margin dropped by {drop:.1f} % (tolerance {100 * tolerance:g} %)"
    step_now, step_base = now.get("step"), base.get("step")
    if step_now is not None and step_base is not None and step_base.get("converged") and not step_now.get("converged"):
        return "no longer converged at its rates (run it with --check-step)"
    return ""


def compare(baselines: dict, measured: dict, tolerance: float = TOLERANCE) -> list[Verdict]:
    verdicts = []
    for name in sorted(set(baselines) | set(measured)):
        for mode in MODES:
            base = baselines.get(name, {}).get(mode)
            now = measured.get(name, {}).get(mode)
            if base is None and now is None:
                continue
            verdicts.append(Verdict(
                name, mode, None if base is None else base["min_margin_m"], None if now is None else now["min_margin_m"],
                None if base is None else base["intrusions"], None if now is None else now["intrusions"], _problem(base, now, tolerance),
            ))
    return verdicts


def diff_table(verdicts: list[Verdict], baselines: dict) -> str:
    def f(v, spec=".3f"):
        return "-" if v is None else format(v, spec)

    def converged(v):
        step = baselines.get(v.scenario, {}).get(v.mode, {}).get("step")
        return "-" if step is None else ("yes" if step.get("converged") else "no")

    header = ("scenario", "mode", "baseline margin m", "margin m", "change m", "intrusions", "converged (recorded)", "verdict")
    rows = [
        (v.scenario, v.mode, f(v.baseline_margin_m), f(v.margin_m), f(v.change, "+.3f"),
         f"{'-' if v.baseline_intrusions is None else v.baseline_intrusions} -> {'-' if v.intrusions is None else v.intrusions}",
         converged(v), "ok" if v.ok else f"FAIL: {v.problem}")
        for v in verdicts
    ]
    return "\n".join(text_table(header, rows))


def baseline_command(args) -> int:
    from harness.campaigns.executors import LocalExecutor
    from harness.config.search import extra_dirs
    from harness.output.progress import campaign_progress

    scenarios = shipped_scenarios()
    if args.scenario:
        known = {p.stem: p for p in scenarios}
        unknown = [n for n in args.scenario if n not in known]
        if unknown:
            raise ConfigError("--scenario", [Problem("", n, f"one of {', '.join(known)}") for n in unknown])
        scenarios = [known[n] for n in args.scenario]
    modes = args.mode or list(MODES)
    overrides = tuple(args.set or ())
    if args.action == "update" and overrides:
        raise ConfigError("--set", [Problem("", " ".join(overrides), "no overrides for update: a baseline records the shipped scenarios as they are")])
    aircraft_path = tuple(str(d) for d in extra_dirs(getattr(args, "aircraft_path", ())))
    if args.action == "update" and aircraft_path:
        raise ConfigError("--aircraft-path", [Problem("", " ".join(aircraft_path), "no search directories for update: a baseline records the shipped aircraft")])
    validate(scenarios, modes, overrides, aircraft_path)
    executor = LocalExecutor(args.workers)
    step = args.action == "update" or args.check_step
    measured = fly_all(executor, scenarios, modes, overrides, progress=campaign_progress(f"baseline {args.action}"), step=step, aircraft_path=aircraft_path)
    if args.action == "update":
        for path in write_baselines(measured):
            print(f"wrote {path}")
        return 0
    names = {p.stem for p in scenarios}
    baselines = {name: {m: v for m, v in modes_.items() if m in modes} for name, modes_ in read_baselines().items() if name in names}
    verdicts = compare(baselines, measured)
    print(diff_table(verdicts, baselines))
    failed = [v for v in verdicts if not v.ok]
    print(f"baseline check: {len(verdicts) - len(failed)} of {len(verdicts)} hold" + (f"; {len(failed)} FAIL" if failed else ""))
    return 0 if not failed else 1
