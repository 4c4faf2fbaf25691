"""Risk ratios (harness/campaigns/risk.py): hand-computed cases, the edge cases, and the
intervals' coverage over seeded synthetic experiments with a known true ratio."""

import math

import numpy as np
import pytest
from scipy.optimize import minimize
from scipy.stats import norm

from harness.campaigns.risk import RiskRatio, _score_statistic, independent_risk_ratio, paired_risk_ratio

Z95 = norm.ppf(0.975)
EXPERIMENTS = 2000
# The coverage count of a 95 % interval over EXPERIMENTS independent experiments is binomial:
# sd = sqrt(M 0.95 0.05) / M = 0.0049 of coverage; 4 sd (0.0195) leaves a false alarm rate of 6e-5.
COVERAGE_TOLERANCE = 4 * math.sqrt(0.95 * 0.05 / EXPERIMENTS)


def _paired(both: int, law_only: int, reference_only: int, neither: int):
    """The event vectors of a paired 2x2 table."""
    law = [True] * both + [True] * law_only + [False] * reference_only + [False] * neither
    reference = [True] * both + [False] * law_only + [True] * reference_only + [False] * neither
    return np.array(law), np.array(reference)


# --- hand-computed cases ---------------------------------------------------------------------------


def test_the_ratio_is_the_events_of_the_law_over_the_reference():
    r = paired_risk_ratio(*_paired(1, 1, 7, 12))
    assert isinstance(r, RiskRatio) and r.method == "paired" and r.n == 21 and r.event == "intrusion"
    assert r.ratio == 2 / 8 and r.p_law == 2 / 21 and r.p_reference == 8 / 21
    assert r.low < r.ratio < r.high and "Tang-Tang-Chan" in r.note


def test_identical_events_give_exactly_1_within_the_score_interval_solved_by_hand():
    # k events on both sides and nothing else: the constrained estimate of P(reference only) is
    # k (1 - R) / n below 1 and 0 above, so T(R) = sqrt(k (1 - R) / R) and -sqrt(k (R - 1)):
    # |T| = z at R = k / (k + z^2) and 1 + z^2 / k
    k = 20
    law, reference = _paired(k, 0, 0, 80)
    r = paired_risk_ratio(law, reference)
    assert r.ratio == 1.0
    # 1e-9: brentq's tolerance on log R is 1e-12
    assert r.low == pytest.approx(k / (k + Z95**2), rel=1e-9) and r.high == pytest.approx(1 + Z95**2 / k, rel=1e-9)
    assert "exactly 1" in r.note


def test_no_law_event_is_a_ratio_of_0_with_an_upper_bound_solved_by_hand():
    # every one of k encounters a reference event, none the law's: p(reference only) = 1 / (1 + R)
    # under H0, the variance k R, T(R) = -sqrt(k R): the upper limit is z^2 / k
    k = 2
    r = paired_risk_ratio(*_paired(0, 0, k, 0))
    assert r.ratio == 0.0 and r.low == 0.0
    assert r.high == pytest.approx(Z95**2 / k, rel=1e-9)  # 1e-9: brentq's tolerance on log R
    assert "upper bound" in r.note


def test_the_score_statistic_is_the_constrained_maximum_likelihood_score_test():
    # Independently: maximise the multinomial likelihood of the paired table under P(law) = R P(reference)
    # numerically and form (p_law - R p_reference) / sd with the variance R ((1 + R) p_ref - 2 p_both) / n
    # of that difference under H0; Tang, Tang & Chan's closed form must give the same statistic.
    x = np.array([1.0, 1.0, 7.0, 12.0])  # both, law only, reference only, neither
    n = x.sum()
    for ratio in (0.1, 0.5, 0.9, 1.5):
        def nll(t):
            both, ref_only = t
            cells = np.array([both, ratio * (both + ref_only) - both, ref_only, 1.0 - ratio * (both + ref_only) - ref_only])
            return 1e9 if (cells <= 0).any() else -(x * np.log(cells)).sum()

        best = min((minimize(nll, start, method="Nelder-Mead", options={"xatol": 1e-12, "fatol": 1e-12, "maxiter": 20000})
                    for start in ([0.02, 0.2], [0.05, 0.3])), key=lambda res: res.fun)
        both, ref_only = best.x
        sd = math.sqrt(ratio * ((1 + ratio) * (both + ref_only) - 2 * both) / n)
        expected = ((x[0] + x[1]) / n - ratio * (x[0] + x[2]) / n) / sd
        # 1e-6: Nelder-Mead's optimum, to 1e-12 in the cells, through a square root
        assert _score_statistic(ratio, 1, 1, 7, 21) == pytest.approx(expected, rel=1e-6)


def test_the_score_limits_are_where_the_statistic_is_plus_or_minus_z():
    r = paired_risk_ratio(*_paired(5, 2, 9, 184))
    assert _score_statistic(r.low, 5, 2, 9, 200) == pytest.approx(Z95, abs=1e-9)  # 1e-9: brentq's tolerance
    assert _score_statistic(r.high, 5, 2, 9, 200) == pytest.approx(-Z95, abs=1e-9)


def test_weighted_ratio_and_its_delta_interval_by_hand():
    law, reference = np.array([1, 0, 0, 0], bool), np.array([1, 1, 0, 0], bool)
    w = np.array([1.0, 2.0, 1.0, 1.0])
    r = paired_risk_ratio(law, reference, weights=w)
    assert r.ratio == 1 / 3 and r.p_law == 1 / 4 and r.p_reference == 3 / 4
    # residuals w a / A - w b / B = (1 - 1/3, -2/3, 0, 0): sum of squares 8/9, times n / (n - 1) = 4/3
    sd_log = math.sqrt(8 / 9 * 4 / 3)
    assert r.low == pytest.approx(r.ratio * math.exp(-Z95 * sd_log), rel=1e-12)  # 1e-12: a few roundings
    assert r.high == pytest.approx(r.ratio * math.exp(Z95 * sd_log), rel=1e-12)
    assert "delta method" in r.note


def test_equal_weights_are_plain_sampling_scaled():
    law, reference = _paired(3, 1, 4, 42)
    plain = paired_risk_ratio(law, reference)
    scaled = paired_risk_ratio(law, reference, weights=np.full(50, 2.0))
    assert (scaled.ratio, scaled.low, scaled.high) == (plain.ratio, plain.low, plain.high)
    assert scaled.p_law == 2 * plain.p_law  # mean(w * event)


def test_independent_ratio_is_log_normal_from_the_two_cov_by_hand():
    r = independent_risk_ratio(0.01, 0.3, 0.02, 0.4, runs=5000, event="nmac")
    assert r.method == "independent" and r.n == 5000 and r.event == "nmac" and r.ratio == 0.5
    # sd of the log ratio: sqrt(ln(1 + 0.3^2) + ln(1 + 0.4^2)) = sqrt(ln 1.09 + ln 1.16) = 0.4789...
    sd = math.sqrt(math.log(1.09) + math.log(1.16))  # rel 1e-12 below: log1p against log, exp of the same product
    assert r.low == pytest.approx(0.5 * math.exp(-Z95 * sd), rel=1e-12) and r.high == pytest.approx(0.5 * math.exp(Z95 * sd), rel=1e-12)


# --- edge cases ---------------------------------------------------------------------------------------


def test_the_null_law_against_itself_is_exactly_1():
    rng = np.random.default_rng(5)
    events = rng.random(300) < 0.1
    plain = paired_risk_ratio(events, events)
    assert plain.ratio == 1.0 and plain.low < 1.0 < plain.high
    weighted = paired_risk_ratio(events, events, weights=rng.uniform(0.5, 2.0, 300))
    # identical weighted events: exactly 1, and the score interval of their effective number (never the point 1)
    w = rng.uniform(0.5, 2.0, 300)
    weighted = paired_risk_ratio(events, events, weights=w)
    k = w[events].sum() ** 2 / (w[events] ** 2).sum()
    # rel 1e-12: k summed in another order than the module's
    assert weighted.ratio == 1.0 and weighted.low == pytest.approx(k / (k + Z95**2), rel=1e-12)
    assert weighted.high == pytest.approx(1 + Z95**2 / k, rel=1e-12) and "effective number" in weighted.note
    # with equal weights the effective number is the count: the unweighted score interval's limits
    equal = paired_risk_ratio(events, events, weights=np.where(events, 1.0, 1.0) * 1.5)
    assert (equal.low, equal.high) == (plain.low, plain.high)


def test_no_reference_event_is_undefined_and_says_why():
    for law, reference in (_paired(0, 3, 0, 10), _paired(0, 0, 0, 10)):
        for weights in (None, np.linspace(1.0, 2.0, len(law))):
            r = paired_risk_ratio(law, reference, weights=weights)
            assert (r.ratio, r.low, r.high) == (None, None, None) and "no intrusion event" in r.note
    r = independent_risk_ratio(0.01, 0.2, 0.0, 0.0)
    assert r.ratio is None and "undefined" in r.note
    assert paired_risk_ratio([], []).ratio is None


def test_no_law_event_when_weighted_or_independent_is_0_without_a_claimed_upper_limit():
    law, reference = _paired(0, 0, 4, 10)
    r = paired_risk_ratio(law, reference, weights=np.linspace(1.0, 2.0, 14))
    assert (r.ratio, r.low, r.high) == (0.0, 0.0, None) and "no upper limit" in r.note
    r = independent_risk_ratio(0.0, 0.0, 0.02, 0.3)
    assert (r.ratio, r.low, r.high) == (0.0, 0.0, None) and "no upper limit" in r.note


@pytest.mark.parametrize("call, message", [
    (lambda: paired_risk_ratio([True, False], [True]), "same encounters"),
    (lambda: paired_risk_ratio([1, 2], [1, 0]), "booleans"),
    (lambda: paired_risk_ratio([True], [True], weights=[-1.0]), "non-negative"),
    (lambda: paired_risk_ratio([True], [True], weights=[1.0, 1.0]), "one weight per encounter"),
    (lambda: paired_risk_ratio([True], [True], confidence=1.0), "confidence"),
    (lambda: independent_risk_ratio(0.1, -0.1, 0.1, 0.1), "cov_law"),
    (lambda: independent_risk_ratio(1.5, 0.1, 0.1, 0.1), "p_law"),
    (lambda: independent_risk_ratio(0.1, 0.1, 0.1, math.nan), "cov_reference"),
])
def test_bad_arguments_are_refused_naming_them(call, message):
    with pytest.raises(ValueError, match=message):
        call()


# --- coverage over seeded synthetic experiments ----------------------------------------------------


def test_paired_score_interval_covers_the_true_ratio_95_percent_of_the_time():
    # 400 encounters; the reference's event with probability 0.05; the law keeps 40 % of the
    # reference's events (a subset: strongly correlated) and adds its own with probability 0.005
    rng = np.random.default_rng(2015)
    n, p_reference, kept, added = 400, 0.05, 0.4, 0.005
    true_ratio = (p_reference * kept + (1 - p_reference) * added) / p_reference
    covered = defined = 0
    for _ in range(EXPERIMENTS):
        reference = rng.random(n) < p_reference
        law = (reference & (rng.random(n) < kept)) | (~reference & (rng.random(n) < added))
        r = paired_risk_ratio(law, reference)
        if r.ratio is not None:  # P(no reference event) = 0.95^400 = 1e-9: every experiment counts
            defined += 1
            covered += r.low <= true_ratio <= r.high
    assert defined == EXPERIMENTS
    assert abs(covered / EXPERIMENTS - 0.95) < COVERAGE_TOLERANCE, covered


def test_importance_sampled_ratio_is_consistent_and_its_interval_covers():
    # nominal x ~ N(0, 1); the reference's event x > 2, the law's x > 2.5 (a subset); sampled from
    # N(2.25, 1) with likelihood-ratio weights exp(-mu x + mu^2 / 2): true ratio Q(2.5) / Q(2)
    rng = np.random.default_rng(7)
    mu, n = 2.25, 200
    true_ratio = norm.sf(2.5) / norm.sf(2.0)
    covered, ratios, p_law = 0, [], []
    for _ in range(EXPERIMENTS):
        x = rng.normal(mu, 1.0, n)
        r = paired_risk_ratio(x > 2.5, x > 2.0, weights=np.exp(-mu * x + mu * mu / 2))
        covered += r.low <= true_ratio <= r.high
        ratios.append(r.ratio)
        p_law.append(r.p_law)
    assert abs(covered / EXPERIMENTS - 0.95) < COVERAGE_TOLERANCE, covered
    # the mean over the experiments: a ratio estimator's bias is O(1/n) (1.2 % measured at n = 200),
    # its spread sd(ratio) / sqrt(2000) = 0.36 %: 3 % holds both with room
    assert np.mean(ratios) == pytest.approx(true_ratio, rel=0.03)
    # mean(w * event) is unbiased: sd / sqrt(2000) = 0.27 % of Q(2.5); 2 % is over 7 sd
    assert np.mean(p_law) == pytest.approx(norm.sf(2.5), rel=0.02)


def test_two_independent_estimates_of_one_probability_contain_1_about_95_percent_of_the_time():
    rng = np.random.default_rng(11)
    n, p = 20000, 0.01
    covered = 0
    for _ in range(EXPERIMENTS):
        k_law, k_reference = rng.binomial(n, p, 2)
        p_law, p_reference = k_law / n, k_reference / n
        cov = lambda q: math.sqrt((1 - q) / (n * q))  # noqa: E731 - a Monte Carlo estimate's CoV
        r = independent_risk_ratio(p_law, cov(p_law), p_reference, cov(p_reference), runs=2 * n)
        covered += r.low <= 1.0 <= r.high
    assert abs(covered / EXPERIMENTS - 0.95) < COVERAGE_TOLERANCE, covered
