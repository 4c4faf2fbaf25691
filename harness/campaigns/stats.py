"""What a campaign's runs say together: rates with confidence bounds, margin percentiles."""

import math

import numpy as np
from scipy.stats import beta

CONFIDENCE = 0.95
MARGIN_SUFFIX, ENTERED_SUFFIX = "_min_margin_m", "_pairs_entered"  # a separation volume's columns in a row


def upper_bound(k: int, n: int, confidence: float = CONFIDENCE) -> float:
    """One-sided Clopper-Pearson upper bound on a rate seen k times in n trials.

    Exact (conservative) for the binomial; with k = 0 it is 1 - (1 - c)^(1/n),
    which the rule of three approximates as 3/n at 95 %."""
    if n == 0:
        return float("nan")
    if k >= n:
        return 1.0
    return float(beta.ppf(confidence, k + 1, n - k))


def _numbers(values):
    return np.array([v for v in values if v is not None and not (isinstance(v, float) and math.isnan(v))], dtype=float)


def flown_column(key: str) -> str:
    """The column holding a swept key's value as the aircraft flew it (6-DOF in paper units)."""
    return f"{key} (flown)"


def volume_names(rows: list[dict]) -> list[str]:
    """The separation volumes the rows carry (``NAME_min_margin_m`` with its ``NAME_pairs_entered``), first seen first."""
    names = {}
    for r in rows:
        for column in r:
            name = column[: -len(MARGIN_SUFFIX)]
            if column.endswith(MARGIN_SUFFIX) and name and f"{name}{ENTERED_SUFFIX}" in r:
                names[name] = None
    return list(names)


def volume_columns(rows: list[dict]) -> list[str]:
    """Every volume's two row columns, for a results table."""
    return [c for v in volume_names(rows) for c in (f"{v}{MARGIN_SUFFIX}", f"{v}{ENTERED_SUFFIX}")]


def volume_counts(done: list[dict], volumes: list[str]) -> dict:
    """Per volume, of the completed runs: those in which a pair entered it, the rate's 95 % bound, the lowest margin.
    A run whose margin is None had no pair come within the volume's reach (a large fleet's monitor): not entered."""
    out = {}
    for v in volumes:
        entered = sum((r.get(f"{v}{ENTERED_SUFFIX}") or 0) > 0 for r in done)
        margins = _numbers(r.get(f"{v}{MARGIN_SUFFIX}") for r in done)
        out |= {
            f"{v}_runs_entered": entered,
            f"{v}_entry_rate_upper_95": upper_bound(entered, len(done)),
            f"{v}_margin_min_m": float(margins.min()) if len(margins) else float("nan"),
        }
    return out


def outcome_counts(group: list[dict]) -> dict:
    """Of a group of runs: how many, how they ended, those with an intrusion and the rate's 95 % bound."""
    done = [r for r in group if r["status"] == "completed"]
    n = len(done)
    k = sum(r["intrusions"] > 0 for r in done)
    return {
        "runs": len(group),
        "completed": n,
        "failed": sum(r["status"] == "failed" for r in group),
        "errors": sum(r["status"] == "error" for r in group),
        "runs_with_intrusion": k,
        "intrusion_rate": k / n if n else float("nan"),
        "intrusion_rate_upper_95": upper_bound(k, n),
    }


def aggregate(rows: list[dict], keys: tuple[str, ...]) -> list[dict]:
    """One entry per design point, in point order."""
    volumes = volume_names(rows)
    by_point: dict[int, list[dict]] = {}
    for r in rows:
        by_point.setdefault(r["point"], []).append(r)
    out = []
    for point in sorted(by_point):
        group = by_point[point]
        done = [r for r in group if r["status"] == "completed"]
        n = len(done)
        margins = _numbers(r["min_margin_m"] for r in done)
        entry = {"point": point} | {key: group[0].get(key) for key in keys}
        entry |= {flown_column(key): group[0][flown_column(key)] for key in keys if group[0].get(flown_column(key)) is not None}
        efficiency = _numbers(r.get("route_efficiency") for r in done)
        entry |= {
            **outcome_counts(group),
            "margin_min_m": float(margins.min()) if len(margins) else float("nan"),
            "margin_p05_m": float(np.percentile(margins, 5)) if len(margins) else float("nan"),
            "margin_p50_m": float(np.percentile(margins, 50)) if len(margins) else float("nan"),
            "arrival_rate": float(np.mean([r["all_arrived"] for r in done])) if n else float("nan"),
            "blocked_mean_s": float(np.mean([r["max_blocked_s"] for r in done])) if n else float("nan"),
            "blocked_max_s": float(max(r["max_blocked_s"] for r in done)) if n else float("nan"),
            "route_efficiency_mean": float(efficiency.mean()) if len(efficiency) else float("nan"),
        }
        entry |= volume_counts(done, volumes)
        out.append(entry)
    return out
