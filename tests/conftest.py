import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import settings

from aircraft.geodesy import LocalFrame
from aircraft.jsbsim_fleet import JSBSimFleet
from harness.profiles import load_profile

ROOT = Path(__file__).resolve().parent.parent
SCENARIOS = ROOT / "scenarios"
PAPER_SCENARIOS = sorted(p.stem for p in SCENARIOS.glob("*.toml"))

# Derandomized so CI and a developer see the same examples; the examples
# hypothesis found once are pinned with @example in the tests themselves.
settings.register_profile("ci", derandomize=True, deadline=None, print_blob=True)
settings.register_profile("dev", deadline=None, print_blob=True)
settings.load_profile("ci" if os.environ.get("CI") else os.environ.get("HYPOTHESIS_PROFILE", "ci"))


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
        np.radians(headings_deg),
        [speed or profile.envelope.cruise_mps] * n,
        1 / 120,
        seeds=range(1, n + 1),
        autopilot=autopilot,
    )
