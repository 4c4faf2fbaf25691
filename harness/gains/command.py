"""``harness gains AIRCRAFT``: judge (or design and store) an aircraft's inner-loop gains."""

import dataclasses
import sys
import warnings
from pathlib import Path

from aircraft.jsbsim_fleet import SetupError
from aircraft.linear_model import linearize
from harness.config.overrides import parse_value
from harness.config.profiles import Gains, profile_argument, write_gains
from harness.config.search import search_path
from harness.config.schema import ABSENT, ConfigError, Problem, build, to_table
from harness.gains.analysis import analyse, design_points
from harness.gains.design import DesignError, design_gains
from harness.gains.report import render, write_report

EXIT_OK, EXIT_FAILED = 0, 1


def checked_gain_changes(gains: Gains, changed: dict, source: str, prefix: str = "", problems=None) -> dict:
    """``changed`` ({"roll_kp": 0.3}) laid over ``gains`` and validated as a profile's own
    ``[gains]`` keys are (bounds, units, unknown names with a "did you mean"): the changed
    values as the schema reads them, or ConfigError from ``source`` naming each bad one
    (``prefix`` before its name)."""
    problems = list(problems or ())
    built = build(Gains, {**to_table(gains), **changed}, prefix, problems)
    if problems:
        raise ConfigError(source, problems)
    return {name: getattr(built, name) for name in changed}


def _gain_overrides(items, gains: Gains) -> dict:
    """``NAME=VALUE`` items (``--set``) as gains, see :func:`checked_gain_changes`."""
    raw, problems = {}, []
    for item in items:
        key, sep, value = item.partition("=")
        if not sep:
            problems.append(Problem(key.strip(), ABSENT, "NAME=VALUE, a gain of the profile's [gains] table, e.g. roll_kp=0.3"))
            continue
        raw[key.strip()] = parse_value(value.strip())
    return checked_gain_changes(gains, raw, "--set", problems=problems)


def _written_by(name: str, overrides: dict) -> str:
    """The comment a written [gains] table carries: how its values were chosen."""
    said = f"designed by `harness gains {name} --write` from [design]"
    if overrides:
        said += f", with {', '.join(overrides)} set by hand"
    return said


def _trim_failure(profile, exc: SetupError) -> Problem:
    """A design point the model cannot be trimmed at, named by the profile keys that set it."""
    if exc.speed_mps is None:  # not a trim: a model without the properties the harness needs
        return Problem("model.jsbsim_name", profile.model.jsbsim_name, f"aircraft {profile.name}: {exc.cause}", note=True)
    e = profile.envelope
    keys = [k for k in ("v_min_mps", "cruise_mps", "v_max_mps") if getattr(e, k) == exc.speed_mps]
    key = f"envelope.{keys[0]}" if keys else "envelope"
    said = f'JSBSim\'s trim says "{exc.complaint}"' if exc.complaint else "JSBSim's trim did not converge (it gave no reason)"
    return Problem(
        key, exc.speed_mps,
        f"aircraft {profile.name} does not trim at {exc.speed_mps:g} m/s and {exc.altitude_m:g} m (defaults.altitude_m), "
        f"so its loops cannot be judged there: {said}; choose a speed band and altitude its model trims at",
        note=True,
    )


def gains_command(aircraft: str, sets, write: bool, out: Path, progress=None, aircraft_path=()) -> int:
    """``aircraft``: a profile name on the search path (the working directory, ``aircraft_path``,
    HARNESS_AIRCRAFT_PATH, the package's) or a profile file."""
    profile = profile_argument(aircraft, search_path(Path.cwd(), aircraft_path))
    path = profile.source_file
    overrides = _gain_overrides(sets, profile.gains)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # python-control's notes on discrete-time margins and unused signals
        cruise = design_points(profile)[1]
        try:
            design = design_gains(linearize(profile.jsbsim_model(), cruise), profile.design, profile.gains.pitch_max_deg)
            gains = dataclasses.replace(design.gains if write else profile.gains, **overrides)
            analysis = analyse(profile, profile.autopilot_gains(gains), progress=progress)
        except DesignError as exc:
            raise ConfigError(str(path), [Problem(f"design.{exc.key}", exc.value, exc.expected)]) from None
        except SetupError as exc:
            raise ConfigError(str(path), [_trim_failure(profile, exc)]) from None
    analysis = dataclasses.replace(analysis, profile=dataclasses.replace(profile, gains=gains))  # the report shows what was judged
    print(render(analysis, design))
    report = write_report(analysis, design, Path(out) / profile.name)
    print(f"report: {report}")
    if write:
        if not analysis.passed:
            print(f"harness gains: the designed gains fail their checks; {path} left unchanged", file=sys.stderr)
            return EXIT_FAILED
        write_gains(path, gains, _written_by(profile.name, overrides))
        print(f"gains written to {path}")
    return EXIT_OK if analysis.passed else EXIT_FAILED
