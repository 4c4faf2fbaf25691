"""``harness gains AIRCRAFT``: judge (or design and store) an aircraft's inner-loop gains."""

import dataclasses
import sys
import warnings
from pathlib import Path

from aircraft.linear_model import linearize
from harness.config.profiles import PROFILE_DIR, Gains, available_profiles, load_profile, write_gains
from harness.config.schema import ABSENT, ConfigError, Problem
from harness.gains.analysis import analyse, design_points
from harness.gains.design import DesignError, design_gains
from harness.gains.report import render, write_report

EXIT_OK, EXIT_FAILED = 0, 1


def _gain_overrides(items) -> dict:
    names = {f.name for f in dataclasses.fields(Gains)}
    overrides, problems = {}, []
    for item in items:
        key, sep, value = item.partition("=")
        key = key.strip()
        try:
            if not sep or key not in names:
                raise ValueError
            overrides[key] = float(value)
            if not overrides[key] >= 0 or overrides[key] == float("inf"):
                raise ValueError
        except ValueError:
            problems.append(Problem(key, value if sep else ABSENT, f"NAME=NUMBER (>= 0, finite) with NAME one of {', '.join(sorted(names))}"))
    if problems:
        raise ConfigError("--set", problems)
    return overrides


def gains_command(aircraft: str, sets, write: bool, out: Path, progress=None) -> int:
    if aircraft not in available_profiles():
        raise ConfigError("harness gains", [Problem("AIRCRAFT", aircraft, f"one of {', '.join(available_profiles())}")])
    profile = load_profile(aircraft)
    path = PROFILE_DIR / f"{profile.name}.toml"
    overrides = _gain_overrides(sets)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # python-control's notes on discrete-time margins and unused signals
        cruise = design_points(profile)[1]
        try:
            design = design_gains(linearize(profile.jsbsim_model(), cruise), profile.design, profile.gains.pitch_max_deg)
        except DesignError as exc:
            raise ConfigError(str(path), [Problem(f"design.{exc.key}", exc.value, exc.expected)]) from None
        gains = dataclasses.replace(design.gains if write else profile.gains, **overrides)
        analysis = analyse(profile, profile.autopilot_gains(gains), progress=progress)
    analysis = dataclasses.replace(analysis, profile=dataclasses.replace(profile, gains=gains))  # the report shows what was judged
    print(render(analysis, design))
    report = write_report(analysis, design, Path(out) / profile.name)
    print(f"report: {report}")
    if write:
        if not analysis.passed:
            print(f"harness gains: the designed gains fail their checks; {path} left unchanged", file=sys.stderr)
            return EXIT_FAILED
        write_gains(path, gains, f"designed by `harness gains {profile.name} --write` from [design]")
        print(f"gains written to {path}")
    return EXIT_OK if analysis.passed else EXIT_FAILED
