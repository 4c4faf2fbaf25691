"""What a comparison's runs say per law: rates with bounds, margins, LoS severity, IPR and DEP.

Definitions (docs/compare.md gives their sources):

* a loss of separation (LoS) is an intrusion episode of a pair (a summary's ``intrusions``);
* LoS severity of one LoS is its greatest depth over the pair's protected radius,
  ``max_depth / (r_i + r_j)``; a law's is the mean (and the max) over all its LoS;
* intrusion prevention rate ``IPR = 1 - LoS_law / LoS_reference``, summed over the encounters
  both flew to completion (the fraction of the reference's losses the law prevents;
  undefined, NaN, when the reference has none there);
* domino effect parameter ``DEP = C_law / C_reference - 1``, C the conflict episodes
  (:mod:`harness.results.conflicts`) summed likewise (undefined when the reference has none);
* route efficiency: a run's mean, over the agents that arrived, of route / flown path;
* risk ratio ``P(event | law) / P(event | reference)`` on the encounters both completed, the
  event a run's margin below 0: to the collision radius (a loss of separation) and to each
  separation volume the rows carry (:mod:`harness.campaigns.risk`, docs/risk.md).
"""

import math

import numpy as np

from harness.campaigns.stats import MARGIN_SUFFIX, outcome_counts, volume_names
from harness.campaigns.risk import paired_risk_ratio



def _numbers(values) -> np.ndarray:
    return np.array([v for v in values if v is not None and not (isinstance(v, float) and math.isnan(v))], dtype=float)


def _pct(values: np.ndarray, q: float) -> float:
    return float(np.percentile(values, q)) if len(values) else float("nan")


def _mean(values: np.ndarray) -> float:
    return float(values.mean()) if len(values) else float("nan")


def _max(values: np.ndarray) -> float:
    return float(values.max()) if len(values) else float("nan")


def against_reference(law_rows: list[dict], reference_rows: list[dict]) -> dict:
    """IPR and DEP of a law's runs against the reference's on the encounters both completed."""
    reference = {r["encounter"]: r for r in reference_rows if r["status"] == "completed"}
    paired = [(r, reference[r["encounter"]]) for r in law_rows if r["status"] == "completed" and r["encounter"] in reference]
    los = sum(r["intrusions"] for r, _ in paired)
    los_ref = sum(q["intrusions"] for _, q in paired)
    conflicts = sum(r["conflicts"] for r, _ in paired)
    conflicts_ref = sum(q["conflicts"] for _, q in paired)
    return {
        "paired_encounters": len(paired),
        "reference_los": los_ref,
        "reference_conflicts": conflicts_ref,
        "ipr": 1.0 - los / los_ref if los_ref else float("nan"),
        "dep": conflicts / conflicts_ref - 1.0 if conflicts_ref else float("nan"),
    }


def _margin(row: dict, column: str) -> float | None:
    value = row.get(column)
    return None if value is None or (isinstance(value, float) and math.isnan(value)) else float(value)


def risk_ratio(law_rows: list[dict], reference_rows: list[dict], column: str, event: str):
    """The paired risk ratio of ``column < 0`` over the encounters both completed with the column filled."""
    reference = {r["encounter"]: r for r in reference_rows if r["status"] == "completed" and _margin(r, column) is not None}
    paired = [(r, reference[r["encounter"]]) for r in law_rows
              if r["status"] == "completed" and r["encounter"] in reference and _margin(r, column) is not None]
    law_event = np.array([_margin(r, column) < 0.0 for r, _ in paired], dtype=bool)
    reference_event = np.array([_margin(q, column) < 0.0 for _, q in paired], dtype=bool)
    return paired_risk_ratio(law_event, reference_event, event=event)


def risk_columns(law_rows: list[dict], reference_rows: list[dict], volumes: list[str]) -> dict:
    """``risk_ratio``, ``risk_ratio_low``, ``risk_ratio_high`` (loss of separation) and the same
    prefixed ``NAME_`` per volume; NaN where undefined (the reference has no event)."""
    out = {}
    for prefix, column, event in [("", "min_margin_m", "intrusion")] + [(f"{v}_", f"{v}{MARGIN_SUFFIX}", v) for v in volumes]:
        rr = risk_ratio(law_rows, reference_rows, column, event)
        out |= {f"{prefix}risk_ratio{suffix}": math.nan if value is None else value
                for suffix, value in (("", rr.ratio), ("_low", rr.low), ("_high", rr.high))}
    return out


def law_table(rows: list[dict], laws, reference: str) -> list[dict]:
    """One entry per law, in ``laws`` order."""
    by_law = {law: [r for r in rows if r["law"] == law] for law in laws}
    volumes = volume_names(rows)
    out = []
    for law in laws:
        group = by_law[law]
        done = [r for r in group if r["status"] == "completed"]
        n = len(done)
        margins = _numbers(r["min_margin_m"] for r in done)
        hit = [r for r in done if r["intrusions"] > 0 and r.get("los_severity_mean") is not None]
        los = sum(r["intrusions"] for r in done)
        blocked = _numbers(r["max_blocked_s"] for r in done)
        limited = _numbers(r.get("max_turn_rate_limited_s") for r in done)
        entry = {
            "law": law,
            **outcome_counts(group),
            "los": los,
            "margin_min_m": float(margins.min()) if len(margins) else float("nan"),
            "margin_p05_m": _pct(margins, 5),
            "margin_p50_m": _pct(margins, 50),
            "margin_p95_m": _pct(margins, 95),
            # every LoS weighs alike: a run's mean severity counts as many times as it has LoS
            "los_severity_mean": sum(r["los_severity_mean"] * r["intrusions"] for r in hit) / sum(r["intrusions"] for r in hit) if hit else float("nan"),
            "los_severity_max": max(r["los_severity_max"] for r in hit) if hit else float("nan"),
            "conflicts": sum(r["conflicts"] for r in done),
            **against_reference(group, by_law[reference]),
            "route_efficiency_mean": _mean(_numbers(r.get("route_efficiency") for r in done)),
            "arrival_rate": float(np.mean([r["all_arrived"] for r in done])) if n else float("nan"),
            "blocked_mean_s": _mean(blocked),
            "blocked_max_s": _max(blocked),
            "turn_limited_mean_s": _mean(limited),
            "turn_limited_max_s": _max(limited),
            **risk_columns(group, by_law[reference], volumes),
        }
        out.append(entry)
    return out
