"""An estimate's files (``samples.csv``, ``estimate.json``, ``report.md``, ``estimate.png``) and printed outcome."""

import csv
import io
import math
from pathlib import Path

from harness.output.files import save_figure, write_json_atomic, write_text_atomic
from harness.output.tables import markdown_table
from harness.reliability.result import Estimate, clopper_pearson, digits_for, lognormal_interval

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
    stopped = f"stopped by the {e.stopped_by}" if e.stopped_by in ("budget", "target CoV") else f"stopped: {e.stopped_by}"
    lines = [f"estimate {e.name}: P({e.event}) by {e.method}, {e.runs} runs ({e.events} with {e.limit_state} < 0), seed {e.seed}, {stopped}"]
    if e.diverged:
        lines.append(f"  {diverged_note(e.diverged)}")
    if e.probability is None:
        lines.append(f"  no event observed: P({e.event}) <= {e.upper_bound:.2g} (one-sided 95 % Clopper-Pearson upper bound; not an estimate, a bound)")
    elif e.low is None:
        lines.append(f"  P({e.event}) = {fmt(e.probability, 2)}: {e.interval}")
    else:
        cov = "CoV undefined" if e.cov is None else f"CoV {e.cov:.2f}"
        lines.append(f"  P({e.event}) = {fmt(e.probability, d)}  {cov}  95 % interval [{fmt(e.low, d)}, {fmt(e.high, d)}] ({e.interval})")
        if e.mc_equivalent_runs is None:
            lines.append("  no plain Monte Carlo equivalent: the estimate has no CoV (every run in the event, or no variance)")
        else:
            lines.append(f"  plain Monte Carlo would need (1 - p) / (p CoV^2) = {e.mc_equivalent_runs:,.0f} runs for this CoV: "
                         f"{e.mc_ratio:.3g} x the {e.runs} flown")
    if e.note:
        lines.append(f"  {e.note}")
    if e.risk_ratio:
        lines.append(risk_ratio_line(e.risk_ratio))
    return lines


def diverged_note(n: int) -> str:
    return (f"{n} runs diverged (status failed): their limit state is the margin they reached before they ended, "
            "so the estimate may be low")


def risk_ratio_line(table: dict) -> str:
    """The risk ratio with the digits the larger of the two probabilities' CoVs supports."""
    rr = table["risk_ratio"]
    covs = [c for c in (table.get("cov_law"), table.get("cov_reference")) if c is not None]
    d = digits_for(max(covs) if covs else None)
    shown = "undefined" if rr["ratio"] is None else fmt(rr["ratio"], d)
    interval = f"[{fmt(rr['low'], d)}, {'-' if rr['high'] is None else fmt(rr['high'], d)}]"
    diverged = table.get("reference_diverged")
    also = f"; the reference: {diverged_note(diverged)}" if diverged else ""
    return (f"  risk ratio against navigation_only ({rr['method']}, {rr['n']} encounters/runs): {shown}, 95 % interval {interval}; "
            f"P(law) {fmt(rr['p_law'], d)}, P(reference) {fmt(rr['p_reference'], d)}; {rr['note']}{also}")


def _running(evaluations, final, weights, method: str):
    """The final stage's running estimate and its interval after each sample (weighted for importance):
    Clopper-Pearson for Monte Carlo, log-normal from the CoV clipped at 1 otherwise, as the estimate's."""
    import numpy as np

    y = np.array([(evaluations[k].g < 0) * w for k, w in zip(final, weights)], dtype=float)
    n = np.arange(1, len(y) + 1)
    p = np.cumsum(y) / n
    if method == "monte_carlo":
        k = np.cumsum(y > 0)
        return n, p, np.array([clopper_pearson(int(ki), int(ni)) for ki, ni in zip(k, n)])
    var = np.maximum(np.cumsum(y * y) / n - p * p, 0.0) / n
    with np.errstate(divide="ignore", invalid="ignore"):
        cov = np.sqrt(var) / p
    bands = [lognormal_interval(pi, ci) if pi > 0 and math.isfinite(ci) and ci > 0 else (math.nan, math.nan) for pi, ci in zip(p, cov)]
    return n, p, np.minimum(np.array(bands), 1.0)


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
        n, p, bands = _running(flown.evaluations, o.final, o.weights, e.method)
        offset = len(flown.evaluations) - len(o.final)  # runs of the adaptive stages before the final one
        x = n + offset
        ax.plot(x, p, label="running estimate")
        how = "Clopper-Pearson" if e.method == "monte_carlo" else "log-normal from the CoV"
        ax.fill_between(x, bands[:, 0], bands[:, 1], alpha=0.3, label=f"95 % interval ({how})")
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
            ["runs diverged (status failed)", str(e.diverged)], ["seed", str(e.seed)], ["stopped by", e.stopped_by]]
    inputs = [[k, f"{m[0]}({', '.join(str(v) for v in m[1:])})"] for k, m in zip(study.keys, study.marginals)]
    lines = [f"# Estimate `{e.name}`: P({e.event}) by {e.method}", "", f"File `{e.source}`; the event: `{e.limit_state} < 0`.", "",
             *markdown_table(["input", "distribution"], inputs), "", *markdown_table(["figure", "value"], rows), ""]
    if e.note:
        lines += [e.note, ""]
    if e.diverged:
        lines += [diverged_note(e.diverged) + ".", ""]
    if e.stages:
        lines += markdown_table(["stage", "runs", "threshold, m", "P(g < threshold)", "CoV"],
                                [[s.label, str(s.runs), f"{s.threshold_m:.4g}", fmt(s.probability, 3), fmt(s.cov, 2)] for s in e.stages]) + [""]
    if e.risk_ratio:
        lines += ["## Risk ratio against navigation_only", "", risk_ratio_line(e.risk_ratio).strip(), ""]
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
