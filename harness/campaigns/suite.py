"""A scenario suite: a folder of scenario files, the worlds each is checked in, and where its
baselines live. ``harness baseline`` and the pytest plugin both find their cases here.

* The scenarios are the ``*.toml`` files directly in the folder, in name order; files below it
  are not (``profiles/`` holds aircraft profiles, ``baselines/`` the recorded margins, and any
  other subfolder is the user's own), nor are hidden files (``.name.toml``: editors' backups).
* A scenario is checked in the worlds its ``expect.modes`` names (absent: ``unicycle`` and
  ``6dof``), narrowed to those the command asks for.
* Its baseline is ``BASELINES/<file stem>.json``; ``BASELINES`` is the project's
  ``tests/baselines/`` for its own ``scenarios/``, and ``DIR/baselines/`` for any other folder.
"""

import shlex
from dataclasses import dataclass
from pathlib import Path

from harness.config.scenario import WORLDS, load_scenario
from harness.config.schema import ABSENT, ConfigError, Problem

ROOT = Path(__file__).resolve().parents[2]
SCENARIO_DIR = ROOT / "scenarios"
BASELINE_DIR = ROOT / "tests" / "baselines"
BASELINES_SUBDIR = "baselines"  # a user's suite keeps its baselines beside its scenarios


@dataclass(frozen=True)
class Case:
    """One scenario file checked in one world."""

    path: Path
    mode: str

    @property
    def scenario(self) -> str:
        """The name its baseline is filed under: the file's stem (unique in its folder)."""
        return self.path.stem


def default_baselines(scenario_dir: Path) -> Path:
    """Where a suite's baselines live when no folder is given (see the module text)."""
    if Path(scenario_dir).resolve() == SCENARIO_DIR.resolve():
        return BASELINE_DIR
    return Path(scenario_dir) / BASELINES_SUBDIR


def scenario_files(directory: Path = SCENARIO_DIR) -> list[Path]:
    """The suite's scenario files; a missing folder or an empty one is bad input, never a pass."""
    directory = Path(directory)
    if directory.resolve() == SCENARIO_DIR.resolve() and not any(directory.glob("*.toml")):
        raise ConfigError(str(directory), [Problem("", ABSENT, (
            "no scenario files (*.toml) here: the baselines guard the project's own scenarios/, which an installation "
            "without -e does not carry; run from a checkout installed with pip install -e ., or name a folder with --scenarios"
        ))])
    if not directory.is_dir():
        what = "is a file" if directory.exists() else "no such folder"
        raise ConfigError(str(directory), [Problem("", ABSENT, f"{what}; expected a folder of scenario files (*.toml)")])
    found = sorted(p for p in directory.glob("*.toml") if not p.name.startswith(".") and p.is_file())
    if not found:
        raise ConfigError(str(directory), [Problem("", ABSENT, "no scenario files (*.toml) directly in this folder (subfolders are not searched)")])
    return found


def scenario_modes(scenario) -> tuple[str, ...]:
    """The worlds a scenario is checked in: its ``expect.modes``, or both."""
    declared = scenario.expect.modes
    return tuple(w for w in WORLDS if declared is None or w in declared)


def suite_cases(directory: Path, modes=None, names=None, aircraft_path=()) -> list[Case]:
    """Every (scenario, world) the suite checks, narrowed to ``modes`` and to the file stems ``names``.

    Every file is loaded, its aircraft found along its folder then ``aircraft_path`` (``--aircraft-path``)
    as its runs find them (so a bad one is reported before anything flies); none left is bad input."""
    directory = Path(directory)
    files = scenario_files(directory)
    if names:
        known = {p.stem: p for p in files}
        unknown = [n for n in names if n not in known]
        if unknown:
            raise ConfigError("--scenario", [Problem("", n, f"one of {', '.join(known)} (the scenario files in {directory})") for n in unknown])
        files = [known[n] for n in dict.fromkeys(names)]
    asked = tuple(modes or WORLDS)
    cases = [Case(path, mode) for path in files for mode in scenario_modes(load_scenario(path, (), aircraft_path)) if mode in asked]
    if not cases:
        which = "of the scenarios chosen with --scenario, none" if names else "no scenario here"
        raise ConfigError(str(directory), [Problem("", ABSENT, (
            f"{which} is checked in {' or '.join(asked)}: each names its worlds in expect.modes (absent: {', '.join(WORLDS)})"
        ))])
    return cases


def record_command(scenario_dir: Path, baseline_dir: Path, scenario: str | None = None, mode: str | None = None, aircraft_path=()) -> str:
    """The command that records a suite's baselines (or one scenario's, in one mode), as a user would type it."""
    words = ["harness", "baseline", "update", *aircraft_path_words(aircraft_path)]
    own = Path(scenario_dir).resolve() == SCENARIO_DIR.resolve()
    if not own:
        words += ["--scenarios", str(scenario_dir)]
    if not own or Path(baseline_dir).resolve() != BASELINE_DIR.resolve():
        words += ["--baselines", str(baseline_dir)]
    if scenario is not None:
        words += ["--scenario", scenario]
    if mode is not None:
        words += ["--mode", mode]
    return shlex.join(words)


def aircraft_path_words(aircraft_path) -> list[str]:
    """``--aircraft-path DIR`` for each search directory, as a command names them."""
    return [w for d in aircraft_path for w in ("--aircraft-path", str(d))]
