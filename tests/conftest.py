"""Shared helpers: paths, flights cached per session, the CLI in-process and as a process."""

import contextlib
import functools
import io
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import settings

from aircraft.geodesy import LocalFrame
from aircraft.jsbsim_fleet import JSBSimFleet
from harness.cli import main
from harness.config.profiles import load_profile
from harness.config.scenario import load_scenario
from harness.flight import run_scenario

ROOT = Path(__file__).resolve().parent.parent
SCENARIOS = ROOT / "scenarios"
PAPER_SCENARIOS = sorted(p.stem for p in SCENARIOS.glob("*.toml"))
REGRESSION = ROOT / "tests" / "regressions" / "turn_limited_15dps_seed6.toml"
MALFORMED = sorted((ROOT / "tests" / "malformed").glob("*.toml"))
CROSSING = SCENARIOS / "encounters" / "crossing.toml"
# Unicycle results hold at any tick rate (the arcs are exact; separation is sampled at the
# law rate): 20 Hz ticks are six times quicker where a test checks behaviour, not figures.
FAST = ("simulation.tick_rate_hz=20",)

# Derandomized so CI and a developer see the same examples; the examples
# hypothesis found once are pinned with @example in the tests themselves.
settings.register_profile("ci", derandomize=True, deadline=None, print_blob=True)
settings.register_profile("dev", deadline=None, print_blob=True)
settings.load_profile("ci" if os.environ.get("CI") else os.environ.get("HYPOTHESIS_PROFILE", "ci"))


def derived(text: str, *replacements) -> str:
    """A scenario's text with each (old, new) replaced; every old must be there (else the shipped file changed: derive again)."""
    for old, new in replacements:
        assert old in text, old
        text = text.replace(old, new)
    return text


# The paper's head-on at 40 m instead of 100 m: they meet within 20 s and arrive within 60 s;
# and the same pair crossing (the east agent comes from the north instead), given 90 s. Small
# suites for the baseline tests are made of these.
SHORT_HEAD_ON = derived(
    (SCENARIOS / "paper_head_on.toml").read_text(),
    ('name = "paper_head_on"', 'name = "head_on"'), ("duration_s = 150.0", "duration_s = 60.0"),
    ("start_m = [-50.0, 0.0]", "start_m = [-20.0, 0.0]"), ("start_m = [50.0, 0.0]", "start_m = [20.0, 0.0]"),
    ("waypoints_m = [[50.0, 0.0]]", "waypoints_m = [[25.0, 0.0]]"), ("waypoints_m = [[-50.0, 0.0]]", "waypoints_m = [[-25.0, 0.0]]"),
    ("all_arrive_within_s = 150.0", "all_arrive_within_s = 60.0"),
)
SHORT_CROSSING = derived(
    SHORT_HEAD_ON,
    ('name = "head_on"', 'name = "crossing"'), ("duration_s = 60.0", "duration_s = 90.0"),
    ("start_m = [20.0, 0.0]\nheading_deg = 270.0", "start_m = [0.0, 20.0]\nheading_deg = 180.0"),
    ("waypoints_m = [[-25.0, 0.0]]", "waypoints_m = [[0.0, -25.0]]"), ("all_arrive_within_s = 60.0", "all_arrive_within_s = 90.0"),
)


def scenario_path(name) -> Path:
    """A shipped scenario by name, or any path."""
    path = Path(name)
    return path if path.suffix else SCENARIOS / f"{name}.toml"


@functools.cache
def fly(name, mode: str = "unicycle", *overrides):
    """A scenario's summary, flown once per session: summaries are frozen, tests only read them."""
    path = scenario_path(name)
    return run_scenario(load_scenario(path, overrides), mode, source=str(path), overrides=overrides)


@functools.cache
def prepared(name, mode: str = "unicycle", *overrides):
    from harness.sim.setup import prepare_run

    path = scenario_path(name)
    return prepare_run(load_scenario(path, overrides), mode, str(path), overrides)


@functools.cache
def flown_world(name, kind: str, *overrides, mode=None):
    """One world's flight (monitors and trace) of a scenario, once per session."""
    from harness.sim.loop import simulate

    return simulate(prepared(name, mode or kind, *overrides), kind, trace=True)


def cli(*args):
    """``harness ARGS`` in this process: (exit status, stdout, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main([str(a) for a in args])
        except SystemExit as exc:  # argparse's own exits (usage errors, --version)
            code = exc.code
    return code, out.getvalue(), err.getvalue()


def harness_process(*args, cwd=ROOT, **kwargs):
    """``python -m harness ARGS`` as a process of its own (exit statuses, signals, the console)."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run([sys.executable, "-m", "harness", *map(str, args)], capture_output=True, text=True, cwd=cwd, env=env, **kwargs)


def harness_popen(*args, cwd=ROOT, env=None):
    env = dict(os.environ, PYTHONPATH=str(ROOT), **(env or {}))
    return subprocess.Popen([sys.executable, "-m", "harness", *map(str, args)], cwd=cwd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


RERUN = str(Path(sys.executable).with_name("rerun"))  # `python -m rerun_cli` drops the exit status


def verify_rrd(path) -> int:
    return subprocess.run([RERUN, "rrd", "verify", str(path)], capture_output=True, text=True).returncode


@pytest.fixture(scope="session")
def scenarios_dir() -> Path:
    return SCENARIOS


def jsbsim_fleet(name, starts=((0.0, 0.0),), headings_deg=(90.0,), speed=None, altitude=None, autopilot=True):
    """One or more trimmed aircraft of profile ``name`` (with ``autopilot``, the system loaded, disengaged)."""
    profile = load_profile(name)
    n = len(starts)
    return profile, JSBSimFleet(
        [f"ac{k}" for k in range(n)],
        [profile.jsbsim_model()] * n,
        LocalFrame(46.5, 6.6, 0.0),
        starts,
        altitude or profile.defaults.altitude_m,
        np.pi / 2 - np.radians(headings_deg),  # compass headings to the paper's theta
        [speed or profile.envelope.cruise_mps] * n,
        1 / 120,
        seeds=range(1, n + 1),
        autopilot=autopilot,
    )
