"""Separation-margin baselines of the shipped scenarios, and the check against them.

``harness baseline update`` flies every shipped scenario (``scenarios/*.toml``)
in the unicycle and 6-DOF worlds and records, per scenario and mode, the
run's status, minimum margin, intrusions and arrival in
``tests/baselines/<scenario>.json``. ``harness baseline check`` flies them
again (with any ``--set`` overrides, to try a change) and fails when:

* an intrusion appears, or an agent that arrived no longer does, or
* a margin drops by more than ``TOLERANCE`` of the recorded margin.

The same scenario gives the same numbers bit for bit on one machine; the
tolerance covers other platforms' floating point (libm, BLAS), which moves
6-DOF margins by well under 1 %, while a real change to the law, the loops
or the models moves them by more (halving Ra costs the head-on 9 %).
"""

import json
from dataclasses import dataclass
from pathlib import Path

from harness.files import write_json_atomic
from harness.simulation import WORLD_MODES
from harness.sweep import RunSpec
from harness.tables import text_table

ROOT = Path(__file__).resolve().parent.parent
SCENARIO_DIR = ROOT / "scenarios"
BASELINE_DIR = ROOT / "tests" / "baselines"
MODES = WORLD_MODES  # both worlds; twin would fly each again
TOLERANCE = 0.01  # relative drop of a margin that fails the check (see the module text)


def shipped_scenarios() -> list[Path]:
    return sorted(SCENARIO_DIR.glob("*.toml"))


def _tasks(scenarios, modes, overrides):
    tasks = []
    for path in scenarios:
        for mode in modes:
            spec = RunSpec(len(tasks), len(tasks), 0, (("scenario", path.stem), ("mode", mode)), tuple(overrides))
            tasks.append((spec, (str(path), mode, tuple(overrides))))
    return tasks


def fly_all(executor, scenarios=None, modes=MODES, overrides=(), progress=None) -> dict:
    """{scenario: {mode: measurement}} for the shipped scenarios."""
    scenarios = scenarios or shipped_scenarios()
    tasks = _tasks(scenarios, modes, overrides)
    out: dict = {}
    done = 0
    for spec, row in executor.run(tasks):
        values = dict(spec.values)
        out.setdefault(values["scenario"], {})[values["mode"]] = {k: row.get(k) for k in ("status", "error", "min_margin_m", "intrusions", "all_arrived")}
        done += 1
        if progress:
            progress(done, len(tasks), 0)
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


def compare(baselines: dict, measured: dict, tolerance: float = TOLERANCE) -> list[Verdict]:
    verdicts = []
    for name in sorted(set(baselines) | set(measured)):
        for mode in MODES:
            base = baselines.get(name, {}).get(mode)
            now = measured.get(name, {}).get(mode)
            if base is None and now is None:
                continue
            problem = ""
            if base is None:
                problem = "no baseline (run harness baseline update)"
            elif now is None:
                problem = "not flown (scenario missing?)"
            elif now["status"] != "completed":
                problem = f"run {now['status']}: {now.get('error', '')}"
            elif now["intrusions"] > base["intrusions"]:
                problem = f"intrusions {base['intrusions']} -> {now['intrusions']}"
            elif base["all_arrived"] and not now["all_arrived"]:
                problem = "an agent no longer arrives"
            elif now["min_margin_m"] < base["min_margin_m"] - tolerance * abs(base["min_margin_m"]):
                problem = f"margin dropped by {100 * (base['min_margin_m'] - now['min_margin_m']) / abs(base['min_margin_m']):.1f} % (tolerance {100 * tolerance:g} %)"
            verdicts.append(Verdict(
                name, mode, None if base is None else base["min_margin_m"], None if now is None else now["min_margin_m"],
                None if base is None else base["intrusions"], None if now is None else now["intrusions"], problem,
            ))
    return verdicts


def diff_table(verdicts: list[Verdict]) -> str:
    def f(v, spec=".3f"):
        return "-" if v is None else format(v, spec)

    header = ("scenario", "mode", "baseline margin m", "margin m", "change m", "intrusions", "verdict")
    rows = [
        (v.scenario, v.mode, f(v.baseline_margin_m), f(v.margin_m), f(v.change, "+.3f"),
         f"{'-' if v.baseline_intrusions is None else v.baseline_intrusions} -> {'-' if v.intrusions is None else v.intrusions}",
         "ok" if v.ok else f"FAIL: {v.problem}")
        for v in verdicts
    ]
    return "\n".join(text_table(header, rows))
