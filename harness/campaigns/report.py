"""A campaign's outputs: ``results.csv``, ``aggregate.csv``, a printed table, plots, ``report.md``.

Where the aircraft flew a swept key in other units than the file's (6-DOF in
paper units: a wind of 0.2 is 5 m/s for an Aerosonde), the tables carry the
flown value beside it and the plots use it, labelled with its unit.
"""

import csv
import io
import math
from pathlib import Path

import numpy as np

from harness.campaigns import linear
from harness.campaigns.stats import CONFIDENCE, aggregate, flown_column, volume_columns
from harness.campaigns.sweep import Campaign, value_text
from harness.output.files import save_figure, write_text_atomic
from harness.output.tables import cell, markdown_table, text_table
from harness.output.text import printable

RESULT_COLUMNS = (
    "status", "min_margin_m", "min_separation_m", "intrusions", "all_arrived", "arrived_fraction", "max_blocked_s",
    "route_efficiency", "max_turn_rate_rad_s", "max_turn_command_reversals", "max_bank_limited_fraction", "max_bank_rad",
    "bank_over_limit_s", "max_altitude_deviation_m", "expect_passed", "error", "command",
)


def margin_plot_name(key: str) -> str:
    """The file of the margin-against-``key`` plot: the key path as a file name."""
    return f"margin_vs_{key.replace('.', '_').replace('[', '_').replace(']', '')}.png"


def _with_volumes(rows) -> list[str]:
    """The result columns with each separation volume's two after the figures, before the error and command."""
    columns = list(RESULT_COLUMNS)
    at = columns.index("error")
    return columns[:at] + volume_columns(rows) + columns[at:]


def _csv(rows, columns) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    for r in rows:
        w.writerow(["" if r.get(c) is None else (repr(r[c]) if isinstance(r.get(c), float) else r.get(c, "")) for c in columns])
    return buf.getvalue()


def flown_keys(campaign: Campaign, rows) -> list[str]:
    """The swept keys the aircraft flew in other units (their flown column is filled)."""
    return [k for k in campaign.keys if any(r.get(flown_column(k)) is not None for r in rows)]


def _unit(key: str) -> str:
    for suffix, unit in (("_mps", "m/s"), ("_dps", "deg/s"), ("_deg", "deg"), ("_per_s", "1/s"), ("_hz", "Hz"), ("_s", "s"), ("_m", "m")):
        if key.endswith(suffix):
            return unit
    return ""


def write_tables(campaign: Campaign, rows, points, out_dir: Path):
    keys = list(campaign.keys)
    flown = [flown_column(k) for k in flown_keys(campaign, rows)]
    write_text_atomic(out_dir / "results.csv", _csv(rows, ["index", "point", "replicate", "seed", *keys, *flown, *_with_volumes(rows), *linear.result_columns(rows)]))
    # the columns are what campaign_stats.aggregate gives, in its order
    write_text_atomic(out_dir / "aggregate.csv", _csv(points, list(points[0]) if points else ["point", *keys]))


def table(campaign: Campaign, points, flown=()) -> str:
    keys = [flown_column(k) if k in flown else k for k in campaign.keys]
    header = [*keys, "runs", "done", "intr.", f"rate <= ({CONFIDENCE:.0%})", "margin min", "p5", "p50", "arrived", "blocked max s", "route eff."]
    body = []
    for p in points:
        body.append([
            *(value_text(p.get(k)) for k in keys), str(p["runs"]), str(p["completed"]), str(p["runs_with_intrusion"]),
            cell(p["intrusion_rate_upper_95"], ".3f"), cell(p["margin_min_m"]), cell(p["margin_p05_m"]), cell(p["margin_p50_m"]),
            cell(p["arrival_rate"], ".0%"), cell(p["blocked_max_s"], ".1f"), cell(p["route_efficiency_mean"], ".3f"),
        ])
    return "\n".join(text_table(header, body))


def _numeric(values) -> bool:
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)


def _axis(campaign: Campaign, key: str, flown) -> tuple[str, str]:
    """(row column, axis label) for a swept key: its flown value where the aircraft flew other units."""
    unit = _unit(key)
    if key in flown:
        return flown_column(key), f"{key} as flown ({unit or 'physical units'}; the file's value x its scale)"
    return key, f"{key}" + (f" ({unit})" if unit else "")


def write_plots(campaign: Campaign, rows, points, out_dir: Path) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    flown = flown_keys(campaign, rows)
    written = []
    done = [r for r in rows if r["status"] == "completed" and r.get("min_margin_m") is not None]
    for key in campaign.keys:
        column, label = _axis(campaign, key, flown)
        xs = [r[column] for r in done]
        if not xs or not _numeric(xs):
            continue
        fig, ax = plt.subplots(figsize=(7, 4.2))
        margin = np.array([r["min_margin_m"] for r in done])
        hit = np.array([r["intrusions"] > 0 for r in done])
        ax.scatter(np.array(xs)[~hit], margin[~hit], s=12, alpha=0.6, label="no intrusion")
        ax.scatter(np.array(xs)[hit], margin[hit], s=16, color="tab:red", label="intrusion")
        if campaign.design == "grid":
            med = {}
            for p in points:
                if not math.isnan(p["margin_p50_m"]) and p.get(column) is not None:
                    med.setdefault(p[column], []).append(p["margin_p50_m"])
            order = sorted(med)
            ax.plot(order, [np.median(med[x]) for x in order], "k-", lw=1, label="median of design points")
        ax.axhline(0.0, color="k", lw=0.6)
        ax.set_xlabel(label)
        ax.set_ylabel("min margin (m; < 0: intrusion)")
        ax.set_title(f"{campaign.name}:\nmargin against {key}", fontsize=10)
        ax.legend(fontsize=7)
        fig.tight_layout()
        name = margin_plot_name(key)
        save_figure(fig, out_dir / name)
        plt.close(fig)
        written.append(name)
    if campaign.design == "grid" and len(campaign.keys) == 2:
        written.append(_heatmap(campaign, points, flown, out_dir, plt, matplotlib))
    if linear.present(rows):
        written.append(linear.write_plot(campaign, points, rows, out_dir, plt))
    return written


def _heatmap(campaign, points, flown, out_dir, plt, matplotlib) -> str:
    (cx, lx), (cy, ly) = (_axis(campaign, k, flown) for k in campaign.keys)
    xs = sorted({p.get(cx) for p in points}, key=str)
    ys = sorted({p.get(cy) for p in points}, key=str)
    if _numeric(xs):
        xs = sorted(xs)
    if _numeric(ys):
        ys = sorted(ys)
    grid = np.full((len(ys), len(xs)), np.nan)
    rate = np.full_like(grid, np.nan)
    for p in points:
        grid[ys.index(p.get(cy)), xs.index(p.get(cx))] = p["margin_p50_m"]
        rate[ys.index(p.get(cy)), xs.index(p.get(cx))] = p["intrusion_rate"]
    fig, ax = plt.subplots(figsize=(1.2 * len(xs) + 3, 0.8 * len(ys) + 2.5))
    # red below zero (an intrusion), green above: a colour means the same in every campaign
    span = float(np.nanmax(np.abs(grid))) if np.isfinite(grid).any() else 1.0
    norm = matplotlib.colors.TwoSlopeNorm(vmin=-span, vcenter=0.0, vmax=span)
    im = ax.imshow(grid, origin="lower", cmap="RdYlGn", norm=norm, aspect="auto")
    for (yi, xi), v in np.ndenumerate(grid):
        ax.text(xi, yi, f"{cell(v)}\n{cell(rate[yi, xi] * 100, '.0f')}%", ha="center", va="center", fontsize=7)
    ax.set_xticks(range(len(xs)), [value_text(x) for x in xs])
    ax.set_yticks(range(len(ys)), [value_text(y) for y in ys])
    ax.set_xlabel(lx)
    ax.set_ylabel(ly)
    fig.colorbar(im, label="median min margin (m)")
    ax.set_title(f"{campaign.name}:\nmedian margin (intrusion rate)", fontsize=10)
    fig.tight_layout()
    save_figure(fig, out_dir / "heatmap.png")
    plt.close(fig)
    return "heatmap.png"


def write_report(campaign: Campaign, rows, points, out_dir: Path, plots: list[str]):
    errors = [r for r in rows if r["status"] != "completed"]
    flown = flown_keys(campaign, rows)
    md = [
        f"# Sweep {campaign.name}",
        "",
        campaign.description,
        "",
        f"Base `{campaign.base_text}`, mode `{campaign.mode}`, {len(points)} design points x {campaign.seeds} seeds = {len(rows)} runs"
        f" ({len(errors)} failed or in error). Rates are over completed runs; the bound is the one-sided {CONFIDENCE:.0%} Clopper-Pearson upper bound."
        + (f" Keys marked (flown) are the values the aircraft flew: {', '.join(flown)} in SI units." if flown else ""),
        "",
        "```",
        table(campaign, points, flown),
        "```",
        "",
    ]
    if linear.present(rows):
        md += linear.markdown(campaign, points, rows)
    md += [f"![{p}]({p})" for p in plots]
    if errors:
        md += ["", "## Runs that did not complete", ""]
        md += markdown_table(["run", "status", "error", "command"], [[r["index"], r["status"], r["error"], f"`{r['command']}`"] for r in errors[:50]])
    write_text_atomic(out_dir / "report.md", "\n".join(md) + "\n")


def write_outputs(campaign: Campaign, rows, out_dir: Path) -> dict:
    points = linear.with_columns(aggregate(rows, campaign.keys), rows)
    write_tables(campaign, rows, points, out_dir)
    plots = write_plots(campaign, rows, points, out_dir)
    write_report(campaign, rows, points, out_dir, plots)
    return {"points": points, "plots": plots, "out_dir": out_dir}


def print_outcome(campaign: Campaign, rows, ran: int, outputs: dict) -> int:
    """The console's account of a campaign; exit 0 when every run completed, 1 otherwise."""
    print(printable(f"sweep {campaign.name}: {len(rows)} runs ({ran} run now, {len(rows) - ran} from a previous pass), mode {campaign.mode}"))
    print(table(campaign, outputs["points"], flown_keys(campaign, rows)))
    if linear.present(rows):
        print(linear.table(campaign, outputs["points"], rows))
    return print_ending(rows, lambda r: f"run {r['index']}", "aggregate.csv", outputs)


def print_ending(rows, describe, table_file: str, outputs: dict) -> int:
    """The runs that did not complete (the first ten, each named by ``describe(row)``) and the files
    written; exit 0 when every run completed, 1 otherwise."""
    bad = [r for r in rows if r["status"] != "completed"]
    for r in bad[:10]:
        print(printable(f"  {describe(r)} {r['status']}: {r['error']}"))
    if len(bad) > 10:
        print(f"  ... and {len(bad) - 10} more (results.csv)")
    plots = outputs["plots"]
    print(f"wrote {printable(outputs['out_dir'] / 'results.csv')}, {table_file}, report.md" + (f", {len(plots)} plot(s)" if plots else ""))
    return 0 if not bad else 1
