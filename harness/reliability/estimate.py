"""One estimate: the study's distribution, a method, its runs on the executors, the result.

Runs are stored in ``OUT/estimate/<name>/runs/`` as they finish (the points'
content keys, :mod:`harness.campaigns.points`): the same command replays the same
seeded draws and reads back every run already flown, so an interrupted estimate
resumes, and an estimate on 1 or 2 workers gives the same numbers.
"""

from dataclasses import dataclass
from pathlib import Path

from harness.campaigns.points import PointRunner
from harness.reliability import methods
from harness.reliability.algorithm import run_algorithm
from harness.reliability.limit_state import COMPLETED, Evaluation, LimitState
from harness.reliability.result import SCHEMA, Estimate, StageFigures, defined_cov, figures
from harness.reliability.study import EstimateStudy, reference_base


@dataclass(frozen=True)
class Settings:
    method: str
    budget: int
    target_cov: float | None
    seed: int
    batch: int
    stage_size: int  # importance: runs per adaptive stage; subset: runs per level
    risk_ratio: bool


def default_stage_size(method: str, budget: int, batch: int) -> int:
    """Runs per adaptive stage (importance) or level (subset): budget / 5, whole batches. A probability
    near 1e-4 takes importance about four stages and its final one, subset four or five levels of 0.1."""
    share = budget // 5
    return max(batch, (share // batch) * batch)


@dataclass(frozen=True)
class Flown:
    estimate: Estimate
    evaluations: tuple[Evaluation, ...]
    reference: tuple[Evaluation, ...]  # the navigation_only runs (risk ratio), else empty
    outcome: methods.Outcome


def _outcome(study: EstimateStudy, s: Settings, runner: PointRunner, seed: int, progress) -> tuple[methods.Outcome, LimitState]:
    ls = LimitState(runner, study.keys, study.column, budget=s.budget, progress=progress)
    if s.method == "monte_carlo":
        args = (seed, s.budget, s.batch, s.target_cov)
    elif s.method == "importance":
        args = (seed, s.budget, s.batch, s.target_cov, s.stage_size)
    else:
        args = (seed, s.batch, s.stage_size)
    return run_algorithm(s.method, args, study.keys, study.marginals, ls), ls


def _stopped_by(s: Settings, o: methods.Outcome) -> str:
    if s.method == "subset":
        return "the last level reached the event" if o.levels and o.levels[-1].threshold_m == 0.0 else "the levels stopped before the event"
    cov = defined_cov(o.cov)
    if s.target_cov and cov is not None and cov <= s.target_cov:
        return "target CoV"
    return "budget"


def _weighted_cov(events: list[bool], weights: list[float] | None) -> float | None:
    """The CoV of a (weighted) mean of event indicators: sqrt(var(w y) / n) / mean(w y); None without an event."""
    import numpy as np

    y = np.asarray(events, dtype=float) * (1.0 if weights is None else np.asarray(weights, dtype=float))
    mean = float(y.mean()) if len(y) else 0.0
    return defined_cov(float(np.sqrt(y.var() / len(y))) / mean) if mean > 0 else None


def _reporter(progress, law: str):
    """The limit state's progress(runs, total, stage, diverged) as the caller's ``progress(law, runs, total, stage[, diverged])``:
    the diverged count goes to a callable that takes five arguments (the API's four-argument form stays valid)."""
    import inspect

    if progress is None:
        return None
    try:
        inspect.signature(progress).bind(law, 0, 0, "", 0)
    except (TypeError, ValueError):  # four arguments (ValueError: no signature to read, a builtin's)
        return lambda n, total, stage, diverged: progress(law, n, total, stage)
    return lambda n, total, stage, diverged: progress(law, n, total, stage, diverged)


def run_estimate(study: EstimateStudy, s: Settings, out_dir: Path, executor, progress=None) -> Flown:
    from harness.campaigns import risk

    runner = PointRunner(study.base, out_dir, executor)
    outcome, ls = _outcome(study, s, runner, s.seed, _reporter(progress, "law"))
    f = figures(outcome.probability, outcome.cov, outcome.events, outcome.runs, s.method)
    reference: tuple[Evaluation, ...] = ()
    ratio = None
    if s.risk_ratio:
        ref_runner = PointRunner(reference_base(study.base), out_dir, executor)
        show = _reporter(progress, "navigation_only")
        if s.method == "subset":  # an independent estimate of the reference, with its own seed
            ref_outcome, ref_ls = _outcome(study, s, ref_runner, s.seed + 1, show)
            reference = tuple(ref_ls.evaluations)
            rr = risk.independent_risk_ratio(outcome.probability, _cov0(outcome), ref_outcome.probability, _cov0(ref_outcome),
                                             event=study.event, runs=outcome.runs + ref_outcome.runs)
            ref_figures = figures(ref_outcome.probability, ref_outcome.cov, ref_outcome.events, ref_outcome.runs, s.method)
            covs = (defined_cov(outcome.cov), defined_cov(ref_outcome.cov))
        else:  # the same samples, paired, with the final stage's weights
            ref_ls = LimitState(ref_runner, study.keys, study.column, progress=show)
            ref_ls.stage = "reference"
            chosen = [ls.evaluations[k].values for k in outcome.final]
            ref_ls.total = len(chosen)
            for start in range(0, len(chosen), s.batch):
                ref_ls.evaluate(chosen[start:start + s.batch])
            reference = tuple(ref_ls.evaluations)
            law_events = [ls.evaluations[k].g < 0 for k in outcome.final]
            ref_events = [e.g < 0 for e in reference]
            weights = None if s.method == "monte_carlo" else list(outcome.weights)
            rr = risk.paired_risk_ratio(law_events, ref_events, weights=weights, event=study.event)
            ref_figures = None
            # the law's CoV is its estimate's (OpenTURNS'); the reference's, of the same weighted mean on its events
            covs = (defined_cov(outcome.cov), _weighted_cov(ref_events, weights))
        ratio = {"risk_ratio": _plain(rr), "reference_law": "navigation_only",
                 "reference_estimate": ref_figures, "reference_seed": s.seed + 1 if s.method == "subset" else s.seed,
                 "cov_law": covs[0], "cov_reference": covs[1], "reference_diverged": sum(e.status != COMPLETED for e in reference)}
    estimate = Estimate(
        schema=SCHEMA, name=study.name, source=study.source, method=s.method, event=study.event, limit_state=study.column,
        confidence=0.95, runs=outcome.runs, events=outcome.events, seed=s.seed, budget=s.budget, target_cov=s.target_cov,
        stopped_by=_stopped_by(s, outcome), note=outcome.note, diverged=ls.diverged,
        stages=tuple(StageFigures(lv.label, lv.runs, lv.threshold_m, _num(lv.probability), _num(lv.cov)) for lv in outcome.levels),
        risk_ratio=ratio, **f,
    )
    return Flown(estimate, tuple(ls.evaluations), reference, outcome)


def _cov0(o: methods.Outcome) -> float:
    """A CoV for the independent ratio: a zero estimate has none (0 stands in; the ratio then says it is undefined)."""
    return defined_cov(o.cov) or 0.0


def _num(x: float) -> float | None:
    return x if x == x else None


def _plain(rr) -> dict:
    from dataclasses import asdict

    return asdict(rr)
