"""The three estimators, each an OpenTURNS algorithm on the event g(X) < 0.

* ``monte_carlo``: ``ProbabilitySimulationAlgorithm`` with a ``MonteCarloExperiment``,
  one block per batch of runs, until the budget or the target CoV.
* ``importance``: adaptive importance sampling without gradients, then a final fixed
  stage. The adaptive stages are OpenTURNS' non-parametric adaptive importance
  sampling (``NAIS``, Morio 2011: a Gaussian-kernel density fitted to each stage's
  weighted points below its quantile, quantile level 0.1), in the standard space (the
  inputs mapped to independent standard normals); its last auxiliary density
  then samples a final ``ProbabilitySimulationAlgorithm`` with an
  ``ImportanceSamplingExperiment`` until the budget left or the target CoV. The estimate
  is that final stage's: unbiased for the fixed density, its CoV the weighted sample's.
  (Chosen over ``StandardSpaceCrossEntropyImportanceSampling`` by measurement:
  docs/estimate.md.)
* ``subset``: ``SubsetSampling`` (Au and Beck 2001), conditional probability 0.1,
  the same sample size at every level; its CoV is OpenTURNS' (Au and Beck's, with the
  Markov chains' correlation).

Each is seeded with ``ot.RandomGenerator.SetSeed(seed)`` before it starts, so with the
same inputs it draws the same points and, its runs stored, replays them. Each runs in the
algorithm's own process (:mod:`harness.reliability.algorithm`), ``limit_state`` sending
its samples to the estimate's process to be flown.
"""

import math
from dataclasses import dataclass, field

CONDITIONAL_PROBABILITY = 0.1  # subset: the fraction of each level kept as the next level's seeds
QUANTILE_LEVEL = 0.1  # NAIS: the fraction of each stage below its intermediate threshold


@dataclass(frozen=True)
class Level:
    """An adaptive stage (importance) or a level (subset): where it set the threshold, what it gave."""

    label: str
    runs: int
    threshold_m: float  # the intermediate threshold on g (0 at the last)
    probability: float  # subset: P(g < threshold), cumulative; importance: nan
    cov: float  # subset: that probability's CoV; importance: nan


@dataclass(frozen=True)
class Outcome:
    probability: float
    cov: float  # nan where no event was seen
    runs: int  # evaluations asked for (flown, or read back)
    events: int  # runs with g < 0
    final: tuple[int, ...] = ()  # indices (in evaluation order) of the samples the estimate averages (MC, importance)
    weights: tuple[float, ...] = ()  # their importance weights p(x) / q(x) (1 for MC)
    levels: tuple[Level, ...] = field(default_factory=tuple)
    note: str = ""


def _event(limit_state, distribution):
    import openturns as ot

    output = ot.CompositeRandomVector(limit_state.function(), ot.RandomVector(distribution))
    return ot.ThresholdEvent(output, ot.Less(), 0.0)


def _simulate(event, experiment, runs: int, batch: int, target_cov: float | None):
    """A ProbabilitySimulationAlgorithm over ``runs`` (whole batches), stopping early at ``target_cov``."""
    import openturns as ot

    algorithm = ot.ProbabilitySimulationAlgorithm(event, experiment)
    algorithm.setBlockSize(batch)
    algorithm.setMaximumOuterSampling(max(1, runs // batch))
    algorithm.setMaximumCoefficientOfVariation(target_cov or 0.0)  # 0: no CoV stop (OpenTURNS' default is 0.1)
    algorithm.setMaximumStandardDeviation(0.0)
    algorithm.run()
    return algorithm.getResult()


def _cov(result, events: int) -> float:
    return float(result.getCoefficientOfVariation()) if events else math.nan


def monte_carlo(distribution, limit_state, seed: int, budget: int, batch: int, target_cov: float | None) -> Outcome:
    import openturns as ot

    ot.RandomGenerator.SetSeed(seed)
    limit_state.stage = "monte_carlo"
    result = _simulate(_event(limit_state, distribution), ot.MonteCarloExperiment(), budget, batch, target_cov)
    evs = limit_state.evaluations
    events = sum(e.g < 0 for e in evs)
    return Outcome(float(result.getProbabilityEstimate()), _cov(result, events), len(evs), events,
                   final=tuple(range(len(evs))), weights=(1.0,) * len(evs))


def _label_stages(limit_state, start: int, size: int, prefix: str):
    """The adaptive algorithms draw ``size`` points per stage; label the evaluations from ``start`` by stage."""
    import dataclasses

    evs = limit_state.evaluations
    for k in range(start, len(evs)):
        evs[k] = dataclasses.replace(evs[k], stage=f"{prefix} {(k - start) // size + (1 if prefix == 'stage' else 0)}")


def importance(distribution, limit_state, seed: int, budget: int, batch: int, target_cov: float | None, stage_size: int) -> Outcome:
    import openturns as ot

    ot.RandomGenerator.SetSeed(seed)
    # in the standard space (independent standard normals, through the marginals' quantile
    # functions): NAIS fits Gaussian kernels and takes only unbounded inputs, and a declared
    # uniform or truncated normal is bounded
    event = ot.StandardEvent(_event(limit_state, distribution))
    nais = ot.NAIS(event, QUANTILE_LEVEL)
    nais.setBlockSize(batch)
    nais.setMaximumOuterSampling(stage_size // batch)
    limit_state.stage = "adaptive stages"
    nais.run()
    size = (stage_size // batch) * batch
    adaptive = len(limit_state.evaluations)
    _label_stages(limit_state, 0, size, "stage")
    thresholds = list(nais.getThresholdPerStep())
    levels = tuple(Level(f"stage {k + 1}", size, float(t), math.nan, math.nan) for k, t in enumerate(thresholds))
    auxiliary = nais.getResult().getAuxiliaryDistribution()
    left = budget - adaptive
    if left < batch:
        raise _budget_error(f"the {len(levels)} adaptive stage{'s' if len(levels) != 1 else ''} took {adaptive} of the budget's {budget} runs, leaving less than a batch "
                            f"({batch}) for the final stage")
    limit_state.stage = "final"
    result = _simulate(event, ot.ImportanceSamplingExperiment(auxiliary), left, batch, target_cov)
    final = tuple(range(adaptive, len(limit_state.evaluations)))
    us = distribution.getIsoProbabilisticTransformation()(ot.Sample([list(limit_state.evaluations[k].values) for k in final]))
    standard = ot.Normal(distribution.getDimension())
    weights = [float(p) / float(q) for p, q in zip(standard.computePDF(us).asPoint(), auxiliary.computePDF(us).asPoint())]
    events = sum(limit_state.evaluations[k].g < 0 for k in final)
    return Outcome(float(result.getProbabilityEstimate()), _cov(result, events), len(limit_state.evaluations), events,
                   final=final, weights=tuple(weights), levels=levels,
                   note=f"NAIS: {len(levels)} adaptive stage{'s' if len(levels) != 1 else ''} of {size} runs, then {len(final)} runs from the last stage's density")


def subset(distribution, limit_state, seed: int, batch: int, level_size: int) -> Outcome:
    import openturns as ot

    ot.RandomGenerator.SetSeed(seed)
    algorithm = ot.SubsetSampling(_event(limit_state, distribution))
    algorithm.setConditionalProbability(CONDITIONAL_PROBABILITY)
    algorithm.setBlockSize(batch)
    algorithm.setMaximumOuterSampling(level_size // batch)
    limit_state.stage = "levels"
    algorithm.run()
    size = (level_size // batch) * batch
    _label_stages(limit_state, 0, size, "level")
    result = algorithm.getResult()
    p, covs, thresholds = (list(s) for s in (algorithm.getProbabilityEstimatePerStep(), algorithm.getCoefficientOfVariationPerStep(),
                                            algorithm.getThresholdPerStep()))
    levels = tuple(Level(f"level {k}", size, float(t), float(pk), float(c)) for k, (t, pk, c) in enumerate(zip(thresholds, p, covs)))
    evs = limit_state.evaluations
    events = sum(e.g < 0 for e in evs[-size:])  # the last level's points in the event
    probability = float(result.getProbabilityEstimate())
    cov = float(result.getCoefficientOfVariation()) if probability > 0 else math.nan
    return Outcome(probability, cov, len(evs), events, levels=levels,
                   note=f"{len(levels)} levels of {size} runs, conditional probability {CONDITIONAL_PROBABILITY:g}")


def _budget_error(text: str):
    from harness.reliability.limit_state import BudgetExhausted

    return BudgetExhausted(text)
