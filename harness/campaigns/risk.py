"""Risk ratios: how often an event happens with a law over how often with the unequipped reference.

The risk ratio of ACAS X validation (Kochenderfer et al., "Airspace encounter
models for estimating collision risk", J. Guidance, Control, and Dynamics 33(2),
2010; Lincoln Laboratory's ACAS X / ACAS Xu safety evaluations) is

    ratio = P(event | law) / P(event | reference)

with the reference the unequipped aircraft (here the ``navigation_only`` law),
estimated on the same encounters for both: sum(w * law) / sum(w * reference),
w the encounters' importance weights (all 1 for plain sampling). A ratio
below 1 is the fraction of the reference's risk the law leaves.

Intervals (docs/risk.md gives the reasoning):

* paired, unweighted (or all weights equal): the asymptotic score interval for
  the ratio of two paired proportions of Tang, Tang & Chan (2003, Statistics in
  Medicine 22:1217-1233; the score test of Nam & Blackwelder 2002). It uses the
  pairing (the two laws' events on the same encounter are correlated), keeps
  near nominal coverage with few events, and stays defined when the law has
  none (lower limit 0, the upper limit a bound);
* paired, weighted: the delta method on the log ratio with the paired
  (ratio-estimator) variance, sum over encounters of (w a / A - w b / B)^2
  with A, B the two weighted sums (Cochran, "Sampling Techniques", 1977, 6.3);
* independent estimates (two separate rare-event estimates): the delta method
  on the log ratio from their coefficients of variation, a log-normal interval.
"""

import math
from dataclasses import dataclass

import numpy as np

PAIRED = "paired"
INDEPENDENT = "independent"
# Search range of the score interval's limits, on the ratio: far beyond any ratio
# a campaign can resolve (1e-9 needs over 1e9 encounters).
_RATIO_RANGE = (1e-12, 1e12)


@dataclass(frozen=True)
class RiskRatio:
    event: str  # "intrusion", "nmac", "well_clear" or a volume's name
    ratio: float | None  # P(event | law) / P(event | navigation_only); None where undefined (reference probability 0)
    low: float | None  # the interval at `confidence`
    high: float | None
    confidence: float
    p_law: float
    p_reference: float
    method: str  # "paired" (same encounters) or "independent" (two separate estimates)
    n: int  # paired: the encounters; independent: the runs of both
    note: str  # how the interval was computed; when a limit is a bound, say so


def _z(confidence: float) -> float:
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be in (0, 1), got {confidence!r}")
    from scipy.stats import norm

    return float(norm.ppf(0.5 + confidence / 2.0))


def _events(values, name: str) -> np.ndarray:
    array = np.asarray(values)
    if array.ndim != 1:
        raise ValueError(f"{name} must be a 1-D array over the encounters, got shape {array.shape}")
    if array.dtype != bool and not np.isin(array, (0, 1)).all():
        raise ValueError(f"{name} must hold booleans (or 0/1), one per encounter")
    return array.astype(bool)


def _score_statistic(ratio: float, both: int, law_only: int, reference_only: int, n: int) -> float:
    """Tang, Tang & Chan's score statistic for H0: P(law) = ratio * P(reference).

    ``both``, ``law_only``, ``reference_only``: the paired table's cells (law event and reference
    event, law only, reference only); its variance uses the constrained maximum-likelihood
    estimate of P(reference only) under H0, the root of a quadratic."""
    law, reference, any_event = both + law_only, both + reference_only, both + law_only + reference_only
    numerator = law - reference * ratio
    if numerator == 0.0:
        return 0.0
    a = n * (1.0 + ratio)
    b = reference * ratio**2 - (both + law_only + 2 * reference_only)
    c = reference_only * (1.0 - ratio) * any_event / n
    p_reference_only = (-b + math.sqrt(max(b * b - 4.0 * a * c, 0.0))) / (2.0 * a)
    variance = n * (1.0 + ratio) * p_reference_only + any_event * (ratio - 1.0)
    if variance <= 0.0:
        return math.copysign(math.inf, numerator)
    return numerator / math.sqrt(variance)


def _score_limit(target: float, cells: tuple[int, int, int, int], start: float, upward: bool) -> float:
    """The ratio where the (decreasing) score statistic equals ``target``, searched from ``start``."""
    from scipy.optimize import brentq

    lo, hi = (math.log(start), math.log(_RATIO_RANGE[1])) if upward else (math.log(_RATIO_RANGE[0]), math.log(start))

    def f(log_ratio: float) -> float:
        return _score_statistic(math.exp(log_ratio), *cells) - target

    f_lo, f_hi = f(lo), f(hi)
    if f_lo == 0.0:
        return math.exp(lo)
    if f_hi == 0.0:
        return math.exp(hi)
    if (f_lo > 0.0) == (f_hi > 0.0):  # not reached within the range: the limit lies beyond it
        return math.inf if upward else 0.0
    return math.exp(brentq(f, lo, hi, xtol=1e-12, rtol=1e-12))


def _paired_score(law: np.ndarray, reference: np.ndarray, confidence: float, event: str, weight: float = 1.0) -> RiskRatio:
    """``weight``: the one weight every encounter has (it scales the probabilities, not the ratio)."""
    n = len(law)
    both = int(np.sum(law & reference))
    law_only = int(np.sum(law & ~reference))
    reference_only = int(np.sum(~law & reference))
    k_law, k_reference = both + law_only, both + reference_only
    p_law, p_reference = weight * k_law / n, weight * k_reference / n
    counts = f"law events {k_law}, reference events {k_reference}, both {both} of {n} encounters"
    method = f"Tang-Tang-Chan (2003) paired score interval at {confidence:.0%}"
    if k_reference == 0:
        return RiskRatio(event, None, None, None, confidence, p_law, p_reference, PAIRED, n,
                         f"undefined: the reference has no {event} event on these encounters ({counts})")
    z = _z(confidence)
    cells = (both, law_only, reference_only, n)
    ratio = k_law / k_reference
    high = _score_limit(-z, cells, max(ratio, _RATIO_RANGE[0]), upward=True)
    if k_law == 0:
        return RiskRatio(event, 0.0, 0.0, high, confidence, p_law, p_reference, PAIRED, n,
                         f"{method}; no law event: the ratio is 0 and the high limit is an upper bound "
                         f"(one-sided {0.5 + confidence / 2:.1%}) ({counts})")
    low = _score_limit(z, cells, ratio, upward=False)
    note = f"{method} ({counts})"
    if law_only == reference_only == 0:
        note += ("; the two laws had the same events: the ratio is exactly 1, and the interval is the range of "
                 "ratios these events cannot exclude")
    return RiskRatio(event, ratio, low, high, confidence, p_law, p_reference, PAIRED, n, note)


def _paired_weighted(law: np.ndarray, reference: np.ndarray, w: np.ndarray, confidence: float, event: str) -> RiskRatio:
    n = len(law)
    law_w, reference_w = w * law, w * reference
    total_law, total_reference = float(law_w.sum()), float(reference_w.sum())
    p_law, p_reference = total_law / n, total_reference / n
    counts = f"law events {int(law.sum())}, reference events {int(reference.sum())} of {n} weighted encounters"
    if total_reference == 0.0:
        return RiskRatio(event, None, None, None, confidence, p_law, p_reference, PAIRED, n,
                         f"undefined: the reference has no {event} event of positive weight ({counts})")
    if total_law == 0.0:
        return RiskRatio(event, 0.0, 0.0, None, confidence, p_law, p_reference, PAIRED, n,
                         f"no law event of positive weight: the ratio is 0; the delta method gives no upper "
                         f"limit from zero weighted events (high undefined) ({counts})")
    ratio = total_law / total_reference
    # linearised log ratio per encounter; the n/(n-1) makes the sum of squares a sample variance
    residual = law_w / total_law - reference_w / total_reference
    sd_log = math.sqrt(float(np.sum(residual**2)) * n / (n - 1)) if n > 1 else math.inf
    z = _z(confidence)
    note = f"delta method on the log ratio, paired (ratio-estimator) variance over the encounters, at {confidence:.0%} ({counts})"
    if sd_log == 0.0:
        # The same events on every sample: the paired variance is 0, but that certainty is about these
        # samples only. Keep what their number of events cannot exclude, as the score interval does for
        # k shared events ([k / (k + z^2), 1 + z^2 / k]), with k the events' Kish effective number.
        events_w = law_w[law]
        k = float(events_w.sum()) ** 2 / float(np.sum(events_w**2))
        note = (f"the two laws had the same events on every weighted sample: the ratio is exactly 1 and the interval is "
                f"[k / (k + z^2), 1 + z^2 / k], the score interval of k = {k:.3g} shared events (Kish's effective number "
                f"of the weighted events), at {confidence:.0%} ({counts})")
        return RiskRatio(event, ratio, k / (k + z * z), 1.0 + z * z / k, confidence, p_law, p_reference, PAIRED, n, note)
    return RiskRatio(event, ratio, ratio * math.exp(-z * sd_log), ratio * math.exp(z * sd_log),
                     confidence, p_law, p_reference, PAIRED, n, note)


def paired_risk_ratio(law_event, reference_event, weights=None, confidence=0.95, event="intrusion") -> RiskRatio:
    """The risk ratio of a law against the reference flown on the same encounters.

    ``law_event``, ``reference_event``: booleans, one per encounter (same points, seeds);
    ``weights``: the encounters' likelihood ratios p(x) / q(x) (so mean(w * event) estimates
    the probability), None for plain sampling. Equal weights give the unweighted interval."""
    law = _events(law_event, "law_event")
    reference = _events(reference_event, "reference_event")
    if len(law) != len(reference):
        raise ValueError(f"law_event and reference_event must cover the same encounters: {len(law)} != {len(reference)}")
    _z(confidence)
    if len(law) == 0:
        return RiskRatio(event, None, None, None, confidence, math.nan, math.nan, PAIRED, 0, "undefined: no encounter")
    if weights is not None:
        w = np.asarray(weights, dtype=float)
        if w.shape != law.shape:
            raise ValueError(f"weights must hold one weight per encounter: shape {w.shape} != {law.shape}")
        if not np.isfinite(w).all() or (w < 0).any():
            raise ValueError("weights must be finite and non-negative")
        if not (w == w[0]).all():
            return _paired_weighted(law, reference, w, confidence, event)
        return _paired_score(law, reference, confidence, event, float(w[0]))
    return _paired_score(law, reference, confidence, event)


def independent_risk_ratio(p_law, cov_law, p_reference, cov_reference, confidence=0.95, event="intrusion", runs=0) -> RiskRatio:
    """The risk ratio of two independent probability estimates, from their coefficients of variation.

    Log-normal: each estimate's log is taken as normal with variance ln(1 + CoV^2) (the
    convention of a single estimate's interval; CoV^2 to first order), so var(log ratio) is
    their sum, and the interval is ratio * exp(+- z sd).
    ``runs``: the runs of both estimates, for the record."""
    for name, value in (("p_law", p_law), ("p_reference", p_reference)):
        if not 0.0 <= value <= 1.0:
            raise ValueError(f"{name} must be a probability in [0, 1], got {value!r}")
    for name, value in (("cov_law", cov_law), ("cov_reference", cov_reference)):
        if not value >= 0.0:  # also refuses NaN
            raise ValueError(f"{name} must be a coefficient of variation >= 0, got {value!r}")
    z = _z(confidence)
    method = f"delta method on the log ratio of two independent estimates (CoV {cov_law:.3g} and {cov_reference:.3g}), log-normal at {confidence:.0%}"
    if p_reference == 0.0:
        return RiskRatio(event, None, None, None, confidence, p_law, p_reference, INDEPENDENT, runs,
                         f"undefined: the reference's estimate of P({event}) is 0")
    if p_law == 0.0:
        return RiskRatio(event, 0.0, 0.0, None, confidence, p_law, p_reference, INDEPENDENT, runs,
                         f"the law's estimate of P({event}) is 0: the ratio is 0; a zero estimate's CoV gives no upper limit (high undefined)")
    ratio = p_law / p_reference
    # each estimate's log taken as normal with variance ln(1 + CoV^2), as a single estimate's interval is
    sd_log = math.sqrt(math.log1p(cov_law**2) + math.log1p(cov_reference**2))
    return RiskRatio(event, ratio, ratio * math.exp(-z * sd_log), ratio * math.exp(z * sd_log),
                     confidence, p_law, p_reference, INDEPENDENT, runs, method)
