"""What a falsification writes and prints: history.csv, convergence.png, falsify.json, report.md, the outcome line."""

import csv
import io
import math
from pathlib import Path

from harness.output.files import save_figure, write_json_atomic, write_text_atomic
from harness.output.tables import cell, markdown_table
from harness.campaigns.points import volume_of
from harness.search.falsify import WORST, Outcome

NO_VIOLATION_CAVEAT = "this is not evidence of safety outside the points flown"


def _finite(x) -> float | None:
    return None if x is None or (isinstance(x, float) and not math.isfinite(x)) else x


def history_csv(outcome: Outcome) -> str:
    f = outcome.falsification
    keys = f.space.keys
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["evaluation", "generation", *keys, "objective", "best_so_far", "status", "intrusions", "error", "command"])
    for e, best, row in zip(outcome.result.evaluations, outcome.result.best_so_far(), outcome.rows):
        values = dict(e.point)
        w.writerow([
            e.index + 1, e.generation + 1, *(repr(values[k]) for k in keys),
            "" if math.isnan(e.objective) else repr(e.objective), "" if math.isnan(best) else repr(best),
            row.get("status"), "" if row.get("intrusions") is None else row["intrusions"], row.get("error", ""), row.get("command", ""),
        ])
    return buf.getvalue()


def document(outcome: Outcome, worst_summary=None) -> dict:
    f = outcome.falsification
    best, row = outcome.best, outcome.best_row
    doc = {
        "settings": f.settings(),
        "command": f.command(),
        "evaluations": len(outcome.result.evaluations),
        "runs_flown": outcome.flown,
        "runs_reused": outcome.reused,
        "restarts": outcome.result.restarts,
        "violation_found": outcome.violation,
        "errors": len(outcome.errors()),
        "diverged": [i + 1 for i in outcome.diverged()],
        "no_pair_within_reach": [i + 1 for i in outcome.unobserved()],
        # the margins' length unit (objective, min_margin_m): metres, or paper units with the L that maps them onto metres
        "unit": outcome.unit.to_json(),
        "best": None,
    }
    if best is not None:
        doc["best"] = {
            "evaluation": best.index + 1, "values": dict(best.point),
            "objective": _finite(best.objective),  # None: no pair came within reach (+inf in history.csv)
            "objective_m": _finite(_metres(outcome, best.objective)),  # in metres (paper units x L); None without an L
            "status": row.get("status"), "intrusions": row.get("intrusions"), "command": row.get("command"),
        }
    if worst_summary is not None:
        doc["worst"] = {"scenario": f"{WORST}/scenario.toml", "min_margin_m": _finite(worst_summary.min_margin_m), "status": worst_summary.status}
    return doc


def _metres(outcome: Outcome, value: float) -> float | None:
    unit = outcome.unit
    if not unit.paper:
        return value
    return None if unit.length_scale_m is None else value * unit.length_scale_m


def convergence_plot(outcome: Outcome, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    f = outcome.falsification
    n = np.arange(1, len(outcome.result.evaluations) + 1)
    values = np.array([e.objective for e in outcome.result.evaluations])
    best = np.array(outcome.result.best_so_far())
    best[~np.isfinite(best)] = np.nan  # +inf (no pair within reach yet) is not drawn
    fig, ax = plt.subplots(figsize=(7, 4.2))
    ok = np.isfinite(values)
    ax.plot(n[ok], values[ok], ".", color="0.6", ms=4, label="each run")
    ax.step(n, best, where="post", color="tab:blue", lw=1.8, label="lowest so far")
    diverged = outcome.diverged()
    if diverged:
        d = np.array(diverged)
        ax.plot(n[d], values[d], "x", color="tab:orange", ms=6, label="diverged run (margin reached)")
    ax.axhline(0.0, color="tab:red", lw=1.0)
    ax.annotate("requirement violated below", xy=(0.01, 0.0), xycoords=("axes fraction", "data"), va="top", color="tab:red", fontsize=8)
    ax.set_xlabel("runs (evaluations, in order)")
    ax.set_ylabel(f"{f.objective} ({f.column}), {outcome.unit.axis()}")
    ax.set_title(f"{f.name}: {f.method} (seed {f.seed}), {len(n)} runs, {f.base.mode}")
    ax.legend(fontsize=8, loc="upper right")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)


def outcome_text(outcome: Outcome) -> str:
    """The one-line verdict: what was found and what it does not mean."""
    n = len(outcome.result.evaluations)
    best = outcome.best
    if best is None:
        return f"no run of the {n} gave a {outcome.falsification.objective} value (every one is an error): nothing was found"
    where = ", ".join(f"{k}={cell(v, '.6g')}" for k, v in best.point)
    objective, lowest = outcome.falsification.objective, outcome.unit.text(best.objective)
    if outcome.violation:
        return f"found a violation: {objective} {lowest} at {where} after {n} runs (evaluation {best.index + 1})"
    if best.objective == math.inf:
        volume = volume_of(objective)
        reach = "the collision radius" if volume is None else f"the {volume} volume"
        return (f"no violation found in {n} runs: no run observed a pair within reach of {reach} "
                f"(a fleet over 64 agents observes only the pairs near enough): {NO_VIOLATION_CAVEAT}")
    return f"no violation found in {n} runs (lowest {objective} {lowest} at {where}): {NO_VIOLATION_CAVEAT}"


def report_md(outcome: Outcome, worst_summary=None) -> str:
    f = outcome.falsification
    res = outcome.result
    unit = outcome.unit
    lines = [f"# Falsification: {f.name}", "", outcome_text(outcome) + ".", ""]
    if unit.note():
        lines += [unit.note()[0].upper() + unit.note()[1:] + ".", ""]
    lines += [
        f"- base: `{f.base.base_text}` ({f.base.mode}), fixed overrides: {', '.join(f'`{s}`' for s in f.base.fixed) or 'none'}",
        f"- objective: `{f.objective}`, the run's `{f.column}` (negative exactly when the requirement was violated)",
        f"- method: {f.method}, seed {f.seed}, population {f.population}, budget {f.budget} runs"
        + (f", {res.restarts} restart(s) from a random point" if f.method == "cmaes" else ""),
        f"- runs: {len(res.evaluations)} evaluations, {outcome.flown} flown by this invocation, {outcome.reused} read back from `runs/`",
        f"- command: `{f.command()}`", "",
        "| key | low | high |", "|---|---|---|",
        *(f"| `{d.key}` | {d.low} | {d.high}{' (integers)' if d.integer else ''} |" for d in f.space.dims), "",
    ]
    best, row = outcome.best, outcome.best_row
    if best is not None:
        lines += ["## Worst case", "", f"Evaluation {best.index + 1}: {f.objective} {unit.text(best.objective, '+.6g')}, status {row.get('status')}, "
                  f"{row.get('intrusions')} intrusion(s).", "", f"    {row.get('command')}", ""]
        if worst_summary is not None:
            lines += [f"Standalone: `{WORST}/scenario.toml`, flown again into `{WORST}/` (summary.json, timeseries.parquet, recording.rrd): "
                      f"min margin {unit.text(worst_summary.min_margin_m, '+.6g') if worst_summary.min_margin_m is not None else 'none (no pair observed)'}, "
                      f"status {worst_summary.status}.", ""]
    ranked = sorted((e for e in res.evaluations if not math.isnan(e.objective)), key=lambda e: e.objective)[:10]
    if ranked:
        keys = f.space.keys
        lines += ["## Lowest ten", ""]
        lines += markdown_table(["evaluation", *keys, f"{f.objective}, {unit.name}", "status"],
                                [[str(e.index + 1), *(cell(dict(e.point)[k], ".6g") for k in keys), cell(e.objective, "+.4g"), outcome.rows[e.index].get("status")] for e in ranked])
        lines.append("")
    diverged, errors = outcome.diverged(), outcome.errors()
    if diverged:
        lines += ["## Runs that diverged", "", "Each keeps the margin it reached before it ended (it counts in the search):", ""]
        lines += markdown_table(["evaluation", f"{f.objective}, {unit.name}", "how it ended"],
                                [[str(i + 1), cell(res.evaluations[i].objective, "+.4g"), outcome.rows[i].get("error", "")] for i in diverged])
        lines.append("")
    unobserved = outcome.unobserved()
    if unobserved:
        lines += ["## Runs with no pair within reach", "", f"{len(unobserved)} completed run(s) observed no pair near enough to measure "
                  f"(`{f.column}` empty: a fleet over 64 agents observes only the pairs within reach): objective +inf, ranked after every "
                  "margin, not errors; e.g. evaluations " + ", ".join(str(i + 1) for i in unobserved[:10]) + ".", ""]
    if errors:
        lines += ["## Runs in error", "", f"{len(errors)} point(s) whose run is an error have no objective (ranked last by the search), e.g.:", ""]
        lines += [f"- evaluation {i + 1}: {outcome.rows[i].get('error', '')}" for i in errors[:5]]
        lines.append("")
    if not outcome.violation:
        lines += [f"No run of the search violated the requirement: {NO_VIOLATION_CAVEAT}.", ""]
    return "\n".join(lines)


def write_outputs(outcome: Outcome, worst_summary=None) -> list[Path]:
    out = outcome.falsification.out_dir
    out.mkdir(parents=True, exist_ok=True)
    written = [out / "history.csv", out / "falsify.json", out / "report.md", out / "convergence.png"]
    write_text_atomic(written[0], history_csv(outcome))
    write_json_atomic(written[1], document(outcome, worst_summary))
    write_text_atomic(written[2], report_md(outcome, worst_summary))
    convergence_plot(outcome, written[3])
    return written
