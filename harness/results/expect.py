"""Acceptance criteria of a scenario's [expect] table, judged on a world's result."""

from harness.config.scenario import Criteria
from harness.results.summary import Check, ExpectResult, WorldResult


def evaluate(criteria: Criteria, result: WorldResult) -> ExpectResult:
    """Every criterion given, checked; no criteria means passed (a failed run never passes)."""
    checks = []

    def check(name, required, actual, passed):
        checks.append(Check(name, required, actual, bool(passed)))

    agents = result.agents
    if not result.completed:
        check("run completed", "completed", result.status, False)
    if criteria.min_margin_m is not None:
        actual = result.min_margin_m
        check("min_margin_m", f">= {criteria.min_margin_m:g}", actual, actual is not None and actual >= criteria.min_margin_m)
    if criteria.max_intrusions is not None:
        check("intrusions", f"<= {criteria.max_intrusions}", result.intrusions, result.intrusions <= criteria.max_intrusions)
    if criteria.all_arrive_within_s is not None:
        times = [a.arrival_time_s for a in agents]
        latest = None if any(t is None for t in times) else max(times)
        check("all arrive within", f"<= {criteria.all_arrive_within_s:g} s", latest, latest is not None and latest <= criteria.all_arrive_within_s)
    longest = max(a.blocked_s for a in agents)
    if criteria.max_blocked_s is not None:
        check("longest blocked_s", f"<= {criteria.max_blocked_s:g} s", longest, longest <= criteria.max_blocked_s)
    if criteria.min_blocked_s is not None:
        check("longest blocked_s", f">= {criteria.min_blocked_s:g} s", longest, longest >= criteria.min_blocked_s)
    for name in criteria.clear_volumes or ():
        # the run checks every volume named here (harness.sim.setup refuses a scenario that does not)
        entered = next((v.pairs_entered for v in result.volumes or () if v.name == name), None)
        check(f"pairs inside {name}", "0", entered, entered == 0)
    return ExpectResult(all(c.passed for c in checks), tuple(checks))
