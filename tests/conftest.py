import os
from pathlib import Path

import pytest
from hypothesis import settings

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
