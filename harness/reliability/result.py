"""An estimate's figures: the probability, its CoV and interval, and what plain Monte Carlo would cost.

The interval is log-normal from the CoV: log p_hat is taken as normal with variance
s^2 = ln(1 + CoV^2), so the 95 % interval is [p_hat / e^(z s), p_hat e^(z s)], z = 1.96.
Unlike the normal approximation p_hat +- z CoV p_hat it stays positive for a small p with
a large CoV (a CoV of 0.6 would put the normal interval's lower end below 0) and is
skewed as an estimate of a small probability is.

The Monte Carlo equivalent is the number of plain Monte Carlo runs that would give
the same CoV: CoV^2 = (1 - p) / (n p), so n_MC = (1 - p) / (p CoV^2).

With no event among n plain Monte Carlo runs there is no estimate, only a bound: the
one-sided Clopper-Pearson upper bound (:func:`harness.campaigns.stats.upper_bound`).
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
    stopped_by: str  # "budget", "target CoV", "last level reached"
    note: str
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

    if events == 0 and method == "monte_carlo":
        return dict(probability=None, cov=None, low=None, high=None, upper_bound=upper_bound(0, runs, confidence),
                    interval=f"no event in {runs} runs: one-sided {confidence:.0%} Clopper-Pearson upper bound, 1 - {1 - confidence:g}^(1/n)",
                    mc_equivalent_runs=None, mc_ratio=None)
    if not (p > 0 and math.isfinite(cov)):
        return dict(probability=p, cov=None, low=None, high=None, upper_bound=None,
                    interval="undefined: the method saw no event, so its estimate has no CoV and no interval",
                    mc_equivalent_runs=None, mc_ratio=None)
    low, high = lognormal_interval(p, cov, confidence)
    n_mc = mc_equivalent(p, cov)
    return dict(probability=p, cov=cov, low=low, high=high, upper_bound=None,
                interval=f"log-normal from the CoV: p / exp(z s) .. p exp(z s), s^2 = ln(1 + CoV^2), z = {_z(confidence):.3g}",
                mc_equivalent_runs=n_mc, mc_ratio=n_mc / runs)


def _z(confidence: float) -> float:
    from scipy.stats import norm

    return float(norm.ppf(0.5 + confidence / 2))


def digits_for(cov: float | None) -> int:
    """Significant digits a CoV supports: two for a CoV of 10 % or more, one more per decade below."""
    if cov is None or not cov > 0:
        return 2
    return max(2, min(6, 1 - math.floor(math.log10(cov))))
