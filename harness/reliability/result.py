"""An estimate's figures: the probability, its CoV and interval, and what plain Monte Carlo would cost.

Plain Monte Carlo (k events in n runs) has an exact interval: the two-sided
Clopper-Pearson interval, [B(a/2; k, n - k + 1), B(1 - a/2; k + 1, n - k)] with B the
beta quantile and a = 1 - confidence (0 at k = 0, 1 at k = n). With no event there is no
estimate, only a bound: the one-sided Clopper-Pearson upper bound 1 - a^(1/n)
(:func:`harness.campaigns.stats.upper_bound`).

Importance and subset sampling give a CoV and no exact interval: theirs is log-normal
from the CoV, log p_hat taken as normal with variance s^2 = ln(1 + CoV^2), so the 95 %
interval is [p_hat / e^(z s), p_hat e^(z s)], z = 1.96, clipped to [0, 1] (the interval
says when it was). Unlike the normal approximation p_hat +- z CoV p_hat it stays positive
for a small p with a large CoV (a CoV of 0.6 would put the normal interval's lower end
below 0) and is skewed as an estimate of a small probability is.

A CoV is defined when it is finite and positive: OpenTURNS reports -1 where it has none
(every run in the event, a zero variance), and a zero CoV would claim certainty. Without
one there is no Monte Carlo equivalent.

The Monte Carlo equivalent is the number of plain Monte Carlo runs that would give
the same CoV: CoV^2 = (1 - p) / (n p), so n_MC = (1 - p) / (p CoV^2).
"""

import math
from dataclasses import asdict, dataclass

CONFIDENCE = 0.95
SCHEMA = "deconfliction-harness/estimate/1"


def lognormal_interval(p: float, cov: float, confidence: float = CONFIDENCE) -> tuple[float, float]:
    from scipy.stats import norm

    z = float(norm.ppf(0.5 + confidence / 2))
    s = math.sqrt(math.log1p(cov * cov))
    return p * math.exp(-z * s), p * math.exp(z * s)


def defined_cov(cov: float | None) -> float | None:
    """The CoV if it is one (finite and > 0), else None (OpenTURNS' -1, NaN, 0)."""
    return cov if cov is not None and math.isfinite(cov) and cov > 0 else None


def clopper_pearson(k: int, n: int, confidence: float = CONFIDENCE) -> tuple[float, float]:
    """The two-sided Clopper-Pearson interval of a binomial proportion seen k times in n."""
    from scipy.stats import beta

    a = 1.0 - confidence
    low = 0.0 if k == 0 else float(beta.ppf(a / 2, k, n - k + 1))
    high = 1.0 if k == n else float(beta.ppf(1 - a / 2, k + 1, n - k))
    return low, high


def mc_equivalent(p: float, cov: float) -> float:
    """Plain Monte Carlo runs for the same CoV: (1 - p) / (p CoV^2)."""
    return (1.0 - p) / (p * cov * cov)


@dataclass(frozen=True)
class StageFigures:
    label: str
    runs: int
    threshold_m: float
    probability: float | None  # subset: the cumulative P(g < threshold)
    cov: float | None


@dataclass(frozen=True)
class Estimate:
    schema: str
    name: str
    source: str
    method: str
    event: str
    limit_state: str  # the row column thresholded at 0
    probability: float | None  # None: no event seen, only the upper bound
    cov: float | None
    low: float | None  # the interval at `confidence`
    high: float | None
    confidence: float
    interval: str  # how the interval was computed
    upper_bound: float | None  # no event seen (MC): one-sided Clopper-Pearson
    runs: int
    events: int
    mc_equivalent_runs: float | None  # (1 - p) / (p CoV^2)
    mc_ratio: float | None  # mc_equivalent_runs / runs
    seed: int
    budget: int
    target_cov: float | None
    stopped_by: str  # "budget", "target CoV", "the last level reached the event", "the levels stopped before the event"
    note: str
    diverged: int  # runs that did not complete (status failed): counted with the margin they reached
    stages: tuple[StageFigures, ...]
    risk_ratio: dict | None  # harness.campaigns.risk.RiskRatio as a table, and the reference's estimate

    def to_json(self) -> dict:
        def clean(v):
            if isinstance(v, float) and not math.isfinite(v):
                return None
            if isinstance(v, dict):
                return {k: clean(x) for k, x in v.items()}
            if isinstance(v, (list, tuple)):
                return [clean(x) for x in v]
            return v

        return clean(asdict(self))


def figures(p: float, cov: float, events: int, runs: int, method: str, confidence: float = CONFIDENCE) -> dict:
    """probability, cov, low, high, interval, upper_bound, mc_equivalent_runs, mc_ratio of an outcome."""
    from harness.campaigns.stats import upper_bound

    cov = defined_cov(cov)
    if events == 0 and method == "monte_carlo":
        return dict(probability=None, cov=None, low=None, high=None, upper_bound=upper_bound(0, runs, confidence),
                    interval=f"no event in {runs} runs: one-sided {confidence:.0%} Clopper-Pearson upper bound, 1 - {1 - confidence:g}^(1/n)",
                    mc_equivalent_runs=None, mc_ratio=None)
    n_mc = None if cov is None else mc_equivalent(p, cov)
    equivalent = dict(mc_equivalent_runs=n_mc, mc_ratio=None if n_mc is None else n_mc / runs)
    if method == "monte_carlo":
        low, high = clopper_pearson(events, runs, confidence)
        return dict(probability=p, cov=cov, low=low, high=high, upper_bound=None,
                    interval=f"two-sided Clopper-Pearson, {events} events in {runs} runs", **equivalent)
    if not (p > 0 and cov is not None):
        return dict(probability=p, cov=None, low=None, high=None, upper_bound=None,
                    interval="undefined: the method gave no CoV (no event seen, or a zero variance), so no interval",
                    mc_equivalent_runs=None, mc_ratio=None)
    low, high = lognormal_interval(p, cov, confidence)
    how = f"log-normal from the CoV: p / exp(z s) .. p exp(z s), s^2 = ln(1 + CoV^2), z = {_z(confidence):.3g}"
    if high > 1.0:
        low, high, how = low, 1.0, how + "; clipped at 1"
    return dict(probability=p, cov=cov, low=low, high=high, upper_bound=None, interval=how, **equivalent)


def _z(confidence: float) -> float:
    from scipy.stats import norm

    return float(norm.ppf(0.5 + confidence / 2))


def digits_for(cov: float | None) -> int:
    """Significant digits a CoV supports: two for a CoV of 10 % or more, one more per decade below."""
    if cov is None or not cov > 0:
        return 2
    return max(2, min(6, 1 - math.floor(math.log10(cov))))
