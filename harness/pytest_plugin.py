"""A scenario suite's margins as pytest tests: ``pytest --harness-suite DIR``.

Registered through the ``pytest11`` entry point, so every pytest session in an environment
with the harness installed loads it; without ``--harness-suite`` it only declares its
options (it imports nothing of the harness and adds no hook).

With it, the suite (:mod:`harness.campaigns.suite`: the ``*.toml`` directly in DIR, each
in the worlds its ``expect.modes`` names) is added to what pytest collects (unless a
command-line path already lies inside DIR: then pytest collects what it names), one item
per scenario file and mode, ``DIR/head_on.toml::6dof``. An item flies its case and judges
it as ``harness baseline check`` does (:func:`harness.campaigns.baseline.check_case`:
the scenario's ``[expect]``, its recorded baseline, the same tolerance); a failure shows
the diff row, and a missing baseline the command that records it. ``-k``, ``-n`` (pytest-
xdist) and ``--junitxml`` work as for any test. ``--harness-aircraft-path DIR`` is the
command's ``--aircraft-path``: where a suite's aircraft live outside it.
"""

from pathlib import Path

import pytest

PLUGIN_NAME = "harness-suite"


def pytest_addoption(parser):
    group = parser.getgroup("harness", "deconfliction-harness scenario suite")
    group.addoption(
        "--harness-suite", metavar="DIR",
        help="check the scenario suite in DIR (its *.toml files) against its baselines: one test per scenario and mode",
    )
    group.addoption(
        "--harness-baselines", metavar="DIR",
        help="the suite's baselines (default: DIR/baselines; for the project's own scenarios/, its tests/baselines)",
    )
    group.addoption(
        "--harness-mode", action="append", metavar="MODE",
        help="only this mode, unicycle or 6dof (repeatable; default: each scenario's expect.modes, or both)",
    )
    group.addoption(
        "--harness-aircraft-path", action="append", default=[], metavar="DIR",
        help="also search DIR for profiles and JSBSim models, after each scenario's own folder (repeatable; as harness's --aircraft-path)",
    )


def pytest_configure(config):
    directory = config.getoption("harness_suite")
    if directory is None:
        return
    from harness.campaigns.suite import default_baselines, suite_cases
    from harness.config.scenario import WORLDS
    from harness.config.schema import ConfigError
    from harness.config.search import extra_dirs

    modes = config.getoption("harness_mode")
    wrong = [m for m in modes or () if m not in WORLDS]
    if wrong:
        raise pytest.UsageError(f"--harness-mode: got {', '.join(wrong)}; expected {' or '.join(WORLDS)}")
    # Paths are held absolute (a test may change the working directory) and shown as written.
    base = config.invocation_params.dir
    scenario_dir = base / directory
    try:
        aircraft_path = extra_dirs([base / d for d in config.getoption("harness_aircraft_path")], "--harness-aircraft-path")
        cases = suite_cases(scenario_dir, modes, aircraft_path=aircraft_path)
    except ConfigError as exc:
        raise pytest.UsageError(_as_written(exc.render(), base)) from None
    baselines = config.getoption("harness_baselines")
    baseline_dir = base / baselines if baselines else default_baselines(scenario_dir)
    config.pluginmanager.register(_Suite(scenario_dir, baseline_dir, cases, base, aircraft_path), PLUGIN_NAME)
    _collect_too(config, scenario_dir)


def _as_written(text: str, base: Path) -> str:
    """A message about paths below ``base`` (where pytest started), with them relative to it again."""
    return text.replace(f"{base}/", "")


def _collect_too(config, directory: Path) -> None:
    """Add the suite to what pytest collects, unless a path given on the command line lies in it."""
    directory = directory.resolve()
    named = [(config.invocation_params.dir / arg.split("::")[0]).resolve() for arg in config.args]
    if not any(p == directory or directory in p.parents for p in named):
        config.args.append(str(directory))


class _Suite:
    """The registered plugin while a suite is checked: its cases, and the hook that collects them."""

    def __init__(self, scenario_dir: Path, baseline_dir: Path, cases, base: Path, aircraft_path=()):
        self.scenario_dir = scenario_dir
        self.baseline_dir = baseline_dir
        self.base = base
        self.aircraft_path = tuple(aircraft_path)
        self.cases = {}
        for case in cases:
            self.cases.setdefault(case.path.resolve(), []).append(case)

    def pytest_collect_file(self, file_path, parent):
        if file_path.resolve() in self.cases:
            return ScenarioFile.from_parent(parent, path=file_path)
        return None

    def check(self, case) -> None:
        from harness.campaigns.baseline import check_case

        verdict, text = check_case(case, self.scenario_dir, self.baseline_dir, aircraft_path=self.aircraft_path)
        if not verdict.ok:
            raise CaseFailed(_as_written(text, self.base))


class ScenarioFile(pytest.File):
    """A scenario file of the suite: one item per mode it is checked in."""

    def collect(self):
        suite = self.config.pluginmanager.get_plugin(PLUGIN_NAME)
        for case in suite.cases[self.path.resolve()]:
            yield ScenarioCase.from_parent(self, name=case.mode, case=case)


class CaseFailed(Exception):
    """A case that does not hold; its text is the diff row (and how to fly or record it)."""


class ScenarioCase(pytest.Item):
    def __init__(self, *, case, **kwargs):
        super().__init__(**kwargs)
        self.case = case

    def runtest(self):
        self.config.pluginmanager.get_plugin(PLUGIN_NAME).check(self.case)

    def repr_failure(self, excinfo, style=None):
        from harness.config.schema import ConfigError

        if isinstance(excinfo.value, CaseFailed):
            return str(excinfo.value)
        if isinstance(excinfo.value, ConfigError):  # a damaged baseline file
            return _as_written(excinfo.value.render(), self.config.invocation_params.dir)
        return super().repr_failure(excinfo, style)

    def reportinfo(self):
        # the failure's header: the scenario and the mode (a "." there would read as a node separator)
        return self.path, None, f"{self.path.stem}::{self.name}"
