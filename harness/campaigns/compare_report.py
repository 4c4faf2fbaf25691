"""A comparison's outputs: ``results.csv``, ``laws.csv``, ``report.md``, a printed table and plots.

``margin_distribution.png`` shows every law's minimum margins over the
encounters as cumulative distributions on one axis; a sweep suite also gets
``margin_vs_<key>.png`` per numeric swept key, one series per law.
"""

import math
from pathlib import Path

import numpy as np

from harness.campaigns.compare import REFERENCE_LAW, Comparison
from harness.campaigns.compare_stats import law_table
from harness.campaigns.report import _csv, _numeric, _unit, margin_plot_name, print_ending
from harness.campaigns.stats import CONFIDENCE, volume_columns
from harness.output.files import save_figure, write_text_atomic
from harness.output.tables import cell, markdown_table, text_table
from harness.output.text import printable

RESULT_COLUMNS = (
    "status", "intrusions", "min_margin_m", "min_separation_m", "los_severity_max", "los_severity_mean", "conflicts",
    "lookahead_flown_s", "all_arrived", "arrived_fraction", "route_efficiency", "max_blocked_s", "max_turn_rate_limited_s",
    "max_turn_rate_rad_s", "max_turn_command_reversals", "max_bank_limited_fraction", "max_bank_rad", "bank_over_limit_s",
    "max_altitude_deviation_m", "expect_passed", "dropped_keys", "error", "command",
)


def write_tables(comparison: Comparison, rows, laws, out_dir: Path):
    head = ["law", "encounter", "scenario", "point", "replicate", "seed", *comparison.keys]
    present = [c for c in RESULT_COLUMNS if any(c in r for r in rows) or c in ("status", "error", "command")]
    present[present.index("error"):present.index("error")] = volume_columns(rows)  # after the figures, before the error and command
    write_text_atomic(out_dir / "results.csv", _csv(rows, head + present))
    write_text_atomic(out_dir / "laws.csv", _csv(laws, list(laws[0])))


def _ratio(value, paired: int) -> str:
    return "n/a" if isinstance(value, float) and math.isnan(value) else (f"{value:+.3f}" if paired else "-")


def _risk_volumes(laws) -> list[str]:
    return [c[: -len("_risk_ratio")] for c in laws[0] if c.endswith("_risk_ratio")] if laws else []


def _risk(p: dict, prefix: str = "") -> str:
    """A risk ratio with its interval: ``0.12 [0.05, 0.31]``; n/a where the reference has no event."""
    ratio = p[f"{prefix}risk_ratio"]
    if math.isnan(ratio):
        return "n/a"
    return f"{ratio:.3g} [{p[f'{prefix}risk_ratio_low']:.3g}, {p[f'{prefix}risk_ratio_high']:.3g}]"


def table(laws) -> str:
    volumes = _risk_volumes(laws)
    header = ["law", "runs", "done", "LoS runs", f"rate <= ({CONFIDENCE:.0%})", "LoS", "margin min", "p5", "p50", "p95",
              "severity", "conflicts", "IPR", "DEP", "route eff.", "arrived", "blocked max s", "turn-lim. max s",
              f"risk ratio ({CONFIDENCE:.0%})", *(f"{v} risk ratio" for v in volumes)]
    body = []
    for p in laws:
        body.append([
            p["law"], str(p["runs"]), str(p["completed"]), str(p["runs_with_intrusion"]), cell(p["intrusion_rate_upper_95"], ".3f"),
            str(p["los"]), cell(p["margin_min_m"]), cell(p["margin_p05_m"]), cell(p["margin_p50_m"]), cell(p["margin_p95_m"]),
            cell(p["los_severity_mean"], ".3f"), str(p["conflicts"]), _ratio(p["ipr"], p["paired_encounters"]),
            _ratio(p["dep"], p["paired_encounters"]), cell(p["route_efficiency_mean"], ".3f"), cell(p["arrival_rate"], ".0%"),
            cell(p["blocked_max_s"], ".1f"), cell(p["turn_limited_max_s"], ".1f"),
            _risk(p), *(_risk(p, f"{v}_") for v in volumes),
        ])
    return "\n".join(text_table(header, body))


def notes(comparison: Comparison, laws) -> list[str]:
    """What the table's n/a and the look-ahead mean, in words (printed and in the report)."""
    out = []
    if comparison.skipped:
        out.append(f"not flown: {', '.join(comparison.skipped)} (their expect.modes exclude {comparison.mode})")
    ref = next(p for p in laws if p["law"] == REFERENCE_LAW)
    if ref["reference_los"] == 0:
        out.append(f"IPR n/a: {REFERENCE_LAW} has no loss of separation on these encounters, so there is none to prevent")
    if ref["reference_conflicts"] == 0:
        out.append(f"DEP n/a: {REFERENCE_LAW} has no conflict on these encounters (look-ahead {comparison.lookahead_s:g} s)")
    events = [("", "risk ratio", "loss of separation")] + [(f"{v}_", f"{v} risk ratio", f"entry into {v}") for v in _risk_volumes(laws)]
    for prefix, label, what in events:
        if math.isnan(ref[f"{prefix}risk_ratio"]):
            out.append(f"{label} n/a: {REFERENCE_LAW} has no {what} on these encounters")
        zero = [p["law"] for p in laws if p[f"{prefix}risk_ratio"] == 0.0]
        if zero:
            out.append(f"{label} 0 ({', '.join(zero)}): no {what} where {REFERENCE_LAW} had some; "
                       f"the high limit is an upper bound (one-sided {0.5 + CONFIDENCE / 2:.1%})")
    out.append(f"risk ratio: P(run with a {' / '.join(what for _, _, what in events)} | law) / P(the same | {REFERENCE_LAW}) on the "
               f"encounters both completed, its {CONFIDENCE:.0%} Tang-Tang-Chan paired score interval in brackets (docs/risk.md)")
    scaled = " (paper units: x the scenario's time scale L / S as flown, column lookahead_flown_s)" if comparison.mode != "unicycle" else ""
    out.append(f"conflicts: state-based detection at law steps, look-ahead {comparison.lookahead_s:g} s{scaled}; "
               f"IPR and DEP against {REFERENCE_LAW} on the encounters both completed")
    return out


def _law_colours(comparison: Comparison) -> dict:
    import matplotlib

    cmap = matplotlib.colormaps["tab10"]
    return {law: cmap(k % 10) for k, law in enumerate(comparison.laws)}


def _completed(rows):
    return [r for r in rows if r["status"] == "completed" and r.get("min_margin_m") is not None]


def write_plots(comparison: Comparison, rows, out_dir: Path) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    colours = _law_colours(comparison)
    done = _completed(rows)
    written = []
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for law in comparison.laws:
        margins = np.sort([r["min_margin_m"] for r in done if r["law"] == law])
        if len(margins) == 0:
            continue
        fraction = np.arange(1, len(margins) + 1) / len(margins)
        ax.step(np.concatenate(([margins[0]], margins)), np.concatenate(([0.0], fraction)), where="post", color=colours[law],
                label=f"{law} ({len(margins)} runs)", linestyle="--" if law == REFERENCE_LAW else "-")
    ax.axvline(0.0, color="k", lw=0.6)
    ax.set_xlabel("min margin over the run (m; < 0: loss of separation)")
    ax.set_ylabel("fraction of encounters with min margin <= x")
    ax.set_ylim(0.0, 1.02)
    ax.set_title(f"{comparison.name}: margin distribution per law ({comparison.mode})", fontsize=10)
    ax.legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, out_dir / "margin_distribution.png")
    plt.close(fig)
    written.append("margin_distribution.png")
    for key in comparison.keys:
        xs = [r.get(key) for r in done]
        if not xs or not _numeric(xs):
            continue
        fig, ax = plt.subplots(figsize=(9, 4.8))
        grid = sorted(set(float(v) for v in xs))
        # on a grid, each law's points side by side around the design value, so that the laws do not hide each other
        width = 0.6 * (min(np.diff(grid)) if len(grid) > 1 else 1.0) if comparison.design == "grid" else 0.0
        for k, law in enumerate(comparison.laws):
            mine = [r for r in done if r["law"] == law]
            if not mine:
                continue
            shift = width * ((k + 0.5) / len(comparison.laws) - 0.5)
            x = np.array([r[key] for r in mine], dtype=float)
            y = np.array([r["min_margin_m"] for r in mine])
            ignores = any(key in r.get("dropped_keys", "").split() for r in mine)
            ax.scatter(x + shift, y, s=10, alpha=0.5, color=colours[law], label=f"{law} (does not take {key})" if ignores else law)
            if comparison.design == "grid":
                order = sorted(set(x))
                ax.plot(np.array(order) + shift, [np.median(y[x == v]) for v in order], "-", lw=1.2, color=colours[law])
        ax.axhline(0.0, color="k", lw=0.6)
        unit = _unit(key)
        where = "" if comparison.mode == "unicycle" else ", as in the sweep file"
        ax.set_xlabel(f"{key}" + (f" ({unit}{where})" if unit else (f" ({where[2:]})" if where else "")))
        ax.set_ylabel("min margin (m; < 0: loss of separation)")
        ax.set_title(f"{comparison.name}: margin against {key} per law" + ("\n(each law's points beside the design value; lines: medians)"
                                                                             if comparison.design == "grid" else ""), fontsize=10)
        ax.legend(fontsize=7)
        fig.tight_layout()
        name = margin_plot_name(key)
        save_figure(fig, out_dir / name)
        plt.close(fig)
        written.append(name)
    return written


def write_report(comparison: Comparison, rows, laws, out_dir: Path, plots: list[str]):
    bad = [r for r in rows if r["status"] != "completed"]
    encounters = len(comparison.encounters)
    dropped = sorted({(r["law"], r["dropped_keys"]) for r in rows if r.get("dropped_keys", "none") != "none"})
    md = [
        f"# Comparison {comparison.name}",
        "",
        f"Suite `{comparison.suite}` ({comparison.kind}), mode `{comparison.mode}`: {encounters} encounters x {len(comparison.laws)} laws = "
        f"{len(rows)} runs ({len(bad)} failed or in error), every law on the same encounters and seeds. Rates are over completed runs; "
        f"the bound is the one-sided {CONFIDENCE:.0%} Clopper-Pearson upper bound. Definitions: docs/compare.md.",
        "",
        "```",
        table(laws),
        "```",
        "",
        *(f"- {n}" for n in notes(comparison, laws)),
        *(f"- {law} does not take {keys}: flown without them" for law, keys in dropped),
        "",
    ]
    md += [f"![{p}]({p})" for p in plots]
    if bad:
        md += ["", "## Runs that did not complete", ""]
        md += markdown_table(["law", "encounter", "status", "error", "command"],
                             [[r["law"], r["encounter"], r["status"], r["error"], f"`{r['command']}`"] for r in bad[:50]])
    write_text_atomic(out_dir / "report.md", "\n".join(md) + "\n")


def write_outputs(comparison: Comparison, rows, out_dir: Path) -> dict:
    laws = law_table(rows, comparison.laws, REFERENCE_LAW)
    write_tables(comparison, rows, laws, out_dir)
    plots = write_plots(comparison, rows, out_dir)
    write_report(comparison, rows, laws, out_dir, plots)
    return {"laws": laws, "plots": plots, "out_dir": out_dir}


def print_outcome(comparison: Comparison, rows, ran: int, outputs: dict) -> int:
    """The console's account of a comparison; exit 0 when every run completed, 1 otherwise."""
    print(printable(f"compare {comparison.name}: {len(comparison.encounters)} encounters x {len(comparison.laws)} laws = {len(rows)} runs "
                    f"({ran} run now, {len(rows) - ran} from a previous pass), mode {comparison.mode}"))
    print(table(outputs["laws"]))
    for n in notes(comparison, outputs["laws"]):
        print(printable(f"  {n}"))
    return print_ending(rows, lambda r: f"{r['law']} on encounter {r['encounter']}", "laws.csv", outputs)
