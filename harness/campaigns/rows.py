"""A run's row in a campaign: the figures a campaign tabulates, read off its summary."""

from harness.results.records import to_json
from harness.results.summary import Summary

NO_ERROR = "none"  # the error column of a run that completed (never empty, which CSV readers take for missing)


def headline_row(summary: Summary) -> dict:
    agents = summary.agents
    arrived = [a for a in agents if a.arrived and a.path_ratio]
    failure = summary.failure
    row = {
        "status": summary.status,
        "error": NO_ERROR if failure is None else f"{failure.agent} at {failure.time_s:.3f} s: {failure.cause}",
        "min_margin_m": summary.min_margin_m,
        "min_separation_m": summary.min_separation_m,
        "intrusions": summary.intrusions,
        "all_arrived": summary.all_arrived,
        "arrived_fraction": sum(a.arrived for a in agents) / len(agents),
        "max_blocked_s": max(a.blocked_s for a in agents),
        # BlueSky's route efficiency, the straight route over the flown path: the inverse of the
        # summary's path_ratio, over the agents that arrived (a path cut short is no route)
        "route_efficiency": sum(1.0 / a.path_ratio for a in arrived) / len(arrived) if arrived else None,
        "max_turn_rate_rad_s": max(a.max_turn_rate_rad_s for a in agents),
        "max_turn_command_reversals": max(a.turn_command_reversals for a in agents),
        "expect_passed": summary.expect.passed,
        "scaling": None if summary.scaling is None else to_json(summary.scaling),
    }
    for volume in summary.volumes or ():  # the named volumes checked: NAME_min_margin_m, NAME_pairs_entered
        row[f"{volume.name}_min_margin_m"] = volume.min_margin_m
        row[f"{volume.name}_pairs_entered"] = volume.pairs_entered
    inner = [a.inner for a in agents if a.inner is not None]
    if inner:
        row["max_bank_limited_fraction"] = max(i.bank_limited_fraction for i in inner)
        row["max_altitude_deviation_m"] = max(i.altitude_deviation_max_m for i in inner)
        row["max_bank_rad"] = max(i.max_bank_rad for i in inner)
        row["bank_over_limit_s"] = max(sum(e.above_limit_s for e in i.bank_limit_exceedances) for i in inner)
    return row
