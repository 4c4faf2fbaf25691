"""One scenario, start to summary, for the CLI and for programmatic use."""

from harness.scenario import Scenario
from harness.simulation import simulate
from harness.summary import build_summary


def run_scenario(scenario: Scenario, mode: str = "unicycle", source: str = "", overrides=(), progress=None) -> dict:
    """Fly ``scenario`` and return its summary document."""
    return build_summary(scenario, source, mode, list(overrides), simulate(scenario, mode, progress=progress))
