"""An estimate's files (``samples.csv``, ``estimate.json``, ``report.md``, ``estimate.png``) and printed outcome."""

import csv
import io
import math
from pathlib import Path

from harness.output.files import save_figure, write_json_atomic, write_text_atomic
from harness.output.tables import markdown_table
from harness.reliability.result import Estimate, digits_for, lognormal_interval

SAMPLES, ESTIMATE, REPORT, PLOT = "samples.csv", "estimate.json", "report.md", "estimate.png"
REFERENCE_SAMPLES = "reference_samples.csv"


def _samples_csv(study, evaluations, weights: dict[int, float]) -> str:
    out = io.StringIO()
    w = csv.writer(out, lineterminator="\n")
    w.writerow(["evaluation", "stage", *study.keys, study.column, "event", "weight", "status", "command"])
    for k, e in enumerate(evaluations):
        weight = weights.get(k)
        w.writerow([k, e.stage, *(repr(v) for v in e.values), repr(e.g), int(e.g < 0), "" if weight is None else repr(weight), e.status, e.command])
    return out.getvalue()


def fmt(x: float | None, digits: int) -> str:
    return "-" if x is None else f"{x:#.{digits}g}"  # "#": trailing zeros kept (1.0e-04, not 0.0001)


def outcome_lines(e: Estimate) -> list[str]:
    """What an estimate says, with no more digits than its CoV supports."""
    d = digits_for(e.cov)
    lines = [f"estimate {e.name}: P({e.event}) by {e.method}, {e.runs} runs ({e.events} with {e.limit_state} < 0), seed {e.seed}, stopped by {e.stopped_by}"]
    if e.probability is None:
        lines.append(f"  no event observed: P({e.event}) <= {e.upper_bound:.2g} (one-sided 95 % Clopper-Pearson upper bound; not an estimate, a bound)")
    elif e.cov is None:
        lines.append(f"  P({e.event}) = {fmt(e.probability, 2)}: {e.interval}")
    else:
        lines.append(f"  P({e.event}) = {fmt(e.probability, d)}  CoV {e.cov:.2f}  95 % interval [{fmt(e.low, d)}, {fmt(e.high, d)}] ({e.interval})")
        lines.append(f"  plain Monte Carlo would need (1 - p) / (p CoV^2) = {e.mc_equivalent_runs:,.0f} runs for this CoV: {e.mc_ratio:.3g} x the {e.runs} flown")
    if e.note:
        lines.append(f"  {e.note}")
    if e.risk_ratio:
        rr = e.risk_ratio["risk_ratio"]
        shown = "undefined" if rr["ratio"] is None else f"{rr['ratio']:.3g}"
        interval = f"[{fmt(rr['low'], 3)}, {'-' if rr['high'] is None else fmt(rr['high'], 3)}]"
        lines.append(f"  risk ratio against navigation_only ({rr['method']}, {rr['n']} encounters/runs): {shown}, 95 % interval {interval}; "
                     f"P(law) {fmt(rr['p_law'], 3)}, P(reference) {fmt(rr['p_reference'], 3)}; {rr['note']}")
    return lines


def _running(evaluations, final, weights):
    """The final stage's running estimate and its interval after each sample (weighted for importance)."""
    import numpy as np

    y = np.array([(evaluations[k].g < 0) * w for k, w in zip(final, weights)], dtype=float)
    n = np.arange(1, len(y) + 1)
    p = np.cumsum(y) / n
    var = np.maximum(np.cumsum(y * y) / n - p * p, 0.0) / n
    with np.errstate(divide="ignore", invalid="ignore"):
        cov = np.sqrt(var) / p
    bands = [lognormal_interval(pi, ci) if pi > 0 and math.isfinite(ci) else (math.nan, math.nan) for pi, ci in zip(p, cov)]
    return n, p, np.array(bands)


def _plot(study, flown, path: Path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    e, o = flown.estimate, flown.outcome
    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    if e.method == "subset":
        levels = [s for s in e.stages if s.probability is not None]
        ks = list(range(len(levels)))
        ax.semilogy(ks, [s.probability for s in levels], "o-", label="P(g < threshold), cumulative")
        ax.set_xlabel("subset level")
        ax.set_ylabel(f"probability that {study.column} < the level's threshold")
        ax2 = ax.twinx()
        ax2.plot(ks, [s.threshold_m for s in levels], "s--", color="tab:orange", label="threshold, m")
        ax2.set_ylabel(f"level threshold on {study.column}, m")
        ax.set_xticks(ks)
        ax.legend(loc="upper right", fontsize=8)
        ax2.legend(loc="lower left", fontsize=8)
    else:
        n, p, bands = _running(flown.evaluations, o.final, o.weights)
        offset = len(flown.evaluations) - len(o.final)  # runs of the adaptive stages before the final one
        x = n + offset
        ax.plot(x, p, label="running estimate")
        ax.fill_between(x, bands[:, 0], bands[:, 1], alpha=0.3, label="95 % interval (log-normal from the CoV)")
        ax.set_xlabel("runs" + (f" (the first {offset}: adaptive stages)" if offset else ""))
        ax.set_ylabel(f"P({e.event}) (probability)")
        if p.max() > 0:
            ax.set_yscale("log")
        ax.legend(fontsize=8)
    ax.set_title(f"{e.name}: P({e.event}) by {e.method}", fontsize=10)
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)


def _report_md(study, e: Estimate) -> str:
    d = digits_for(e.cov)
    rows = [["probability", fmt(e.probability, d) if e.probability is not None else f"none observed; <= {e.upper_bound:.2g} (95 % upper bound)"],
            ["coefficient of variation", fmt(e.cov, 2)], ["95 % interval", f"[{fmt(e.low, d)}, {fmt(e.high, d)}]"],
            ["interval", e.interval], ["runs", str(e.runs)], ["runs in the event", str(e.events)],
            ["plain Monte Carlo runs for this CoV", "-" if e.mc_equivalent_runs is None else f"{e.mc_equivalent_runs:,.0f}"],
            ["ratio to the runs flown", "-" if e.mc_ratio is None else f"{e.mc_ratio:.3g}"],
            ["seed", str(e.seed)], ["stopped by", e.stopped_by]]
    inputs = [[k, f"{m[0]}({', '.join(str(v) for v in m[1:])})"] for k, m in zip(study.keys, study.marginals)]
    lines = [f"# Estimate `{e.name}`: P({e.event}) by {e.method}", "", f"File `{e.source}`; the event: `{e.limit_state} < 0`.", "",
             *markdown_table(["input", "distribution"], inputs), "", *markdown_table(["figure", "value"], rows), ""]
    if e.note:
        lines += [e.note, ""]
    if e.stages:
        lines += markdown_table(["stage", "runs", "threshold, m", "P(g < threshold)", "CoV"],
                                [[s.label, str(s.runs), f"{s.threshold_m:.4g}", fmt(s.probability, 3), fmt(s.cov, 2)] for s in e.stages]) + [""]
    if e.risk_ratio:
        lines += ["## Risk ratio against navigation_only", "", *outcome_lines(e)[-1:], ""]
    lines += ["Every run: `samples.csv` (its `command` reruns it alone); the figures: `estimate.json`.", ""]
    return "\n".join(lines)


def write_outputs(study, flown, folder: Path) -> list[Path]:
    folder.mkdir(parents=True, exist_ok=True)
    o = flown.outcome
    weights = dict(zip(o.final, o.weights)) if flown.estimate.method == "importance" else {}
    write_text_atomic(folder / SAMPLES, _samples_csv(study, flown.evaluations, weights))
    written = [folder / SAMPLES]
    if flown.reference:
        write_text_atomic(folder / REFERENCE_SAMPLES, _samples_csv(study, flown.reference, {}))
        written.append(folder / REFERENCE_SAMPLES)
    write_json_atomic(folder / ESTIMATE, flown.estimate.to_json())
    write_text_atomic(folder / REPORT, _report_md(study, flown.estimate))
    _plot(study, flown, folder / PLOT)
    return written + [folder / ESTIMATE, folder / REPORT, folder / PLOT]
