"""Acceptance criteria of a scenario's [expect] table, evaluated on a summary."""

from harness.scenario import Expect


def evaluate(expect: Expect, summary: dict) -> dict:
    """Return ``{"passed": bool, "checks": [...]}``; no criteria means passed."""
    checks = []

    def check(name, required, actual, passed):
        checks.append({"name": name, "required": required, "actual": actual, "passed": bool(passed)})

    agents = summary["agents"]
    if summary["status"] != "completed":
        check("run completed", "completed", summary["status"], False)
    if expect.min_margin_m is not None:
        actual = summary["min_margin_m"]
        check("min_margin_m", f">= {expect.min_margin_m:g}", actual, actual is not None and actual >= expect.min_margin_m)
    if expect.max_intrusions is not None:
        check("intrusions", f"<= {expect.max_intrusions}", summary["intrusions"], summary["intrusions"] <= expect.max_intrusions)
    if expect.all_arrive_within_s is not None:
        times = [a["arrival_time_s"] for a in agents]
        latest = None if any(t is None for t in times) else max(times)
        check(
            "all arrive within",
            f"<= {expect.all_arrive_within_s:g} s",
            latest,
            latest is not None and latest <= expect.all_arrive_within_s,
        )
    longest = max(a["blocked_s"] for a in agents)
    if expect.max_blocked_s is not None:
        check("longest blocked_s", f"<= {expect.max_blocked_s:g} s", longest, longest <= expect.max_blocked_s)
    if expect.min_blocked_s is not None:
        check("longest blocked_s", f">= {expect.min_blocked_s:g} s", longest, longest >= expect.min_blocked_s)
    return {"passed": all(c["passed"] for c in checks), "checks": checks}
