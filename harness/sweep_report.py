"""A campaign's outputs: ``results.csv``, ``aggregate.csv``, a printed table, plots, ``report.md``."""

import csv
import io
import math
from pathlib import Path

import numpy as np

from harness.campaign_stats import CONFIDENCE
from harness.files import save_figure, write_text_atomic
from harness.sweep import Campaign
from harness.tables import cell, text_table

RESULT_COLUMNS = (
    "status", "min_margin_m", "min_separation_m", "intrusions", "all_arrived", "arrived_fraction", "max_blocked_s",
    "route_efficiency", "max_turn_rate_rad_s", "max_bank_limited_fraction", "max_altitude_deviation_m", "error", "command",
)


def _csv(rows, columns) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    for r in rows:
        w.writerow(["" if r.get(c) is None else (repr(r[c]) if isinstance(r.get(c), float) else r.get(c, "")) for c in columns])
    return buf.getvalue()


def write_tables(campaign: Campaign, rows, points, out_dir: Path):
    keys = list(campaign.keys)
    write_text_atomic(out_dir / "results.csv", _csv(rows, ["index", "point", "replicate", "seed", *keys, *RESULT_COLUMNS]))
    # the columns are what campaign_stats.aggregate gives, in its order
    write_text_atomic(out_dir / "aggregate.csv", _csv(points, list(points[0]) if points else ["point", *keys]))


def table(campaign: Campaign, points) -> str:
    header = [*campaign.keys, "runs", "done", "intr.", f"rate <= ({CONFIDENCE:.0%})", "margin min", "p5", "p50", "arrived", "blocked max s", "route eff."]
    body = []
    for p in points:
        body.append([
            *(cell(p[k]) for k in campaign.keys), str(p["runs"]), str(p["completed"]), str(p["runs_with_intrusion"]),
            cell(p["intrusion_rate_upper_95"], ".3f"), cell(p["margin_min_m"]), cell(p["margin_p05_m"]), cell(p["margin_p50_m"]),
            cell(p["arrival_rate"], ".0%"), cell(p["blocked_max_s"], ".1f"), cell(p["route_efficiency_mean"], ".3f"),
        ])
    return "\n".join(text_table(header, body))


def _numeric(values) -> bool:
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)


def write_plots(campaign: Campaign, rows, points, out_dir: Path) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []
    done = [r for r in rows if r["status"] == "completed"]
    for key in campaign.keys:
        xs = [r[key] for r in done]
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
                if not math.isnan(p["margin_p50_m"]):
                    med.setdefault(p[key], []).append(p["margin_p50_m"])
            order = sorted(med)
            ax.plot(order, [np.median(med[x]) for x in order], "k-", lw=1, label="median of design points")
        ax.axhline(0.0, color="k", lw=0.6)
        ax.set_xlabel(key)
        ax.set_ylabel("min margin m (< 0: intrusion)")
        ax.set_title(f"{campaign.name}:\nmargin against {key}", fontsize=10)
        ax.legend(fontsize=7)
        fig.tight_layout()
        name = f"margin_vs_{key.replace('.', '_').replace('[', '_').replace(']', '')}.png"
        save_figure(fig, out_dir / name)
        plt.close(fig)
        written.append(name)
    if campaign.design == "grid" and len(campaign.keys) == 2:
        kx, ky = campaign.keys
        xs = sorted({p[kx] for p in points}, key=str)
        ys = sorted({p[ky] for p in points}, key=str)
        if _numeric(xs):
            xs = sorted(xs)
        if _numeric(ys):
            ys = sorted(ys)
        grid = np.full((len(ys), len(xs)), np.nan)
        rate = np.full_like(grid, np.nan)
        for p in points:
            grid[ys.index(p[ky]), xs.index(p[kx])] = p["margin_p50_m"]
            rate[ys.index(p[ky]), xs.index(p[kx])] = p["intrusion_rate"]
        fig, ax = plt.subplots(figsize=(1.2 * len(xs) + 3, 0.8 * len(ys) + 2.5))
        # red below zero (an intrusion), green above: a colour means the same in every campaign
        span = float(np.nanmax(np.abs(grid))) if np.isfinite(grid).any() else 1.0
        norm = matplotlib.colors.TwoSlopeNorm(vmin=-span, vcenter=0.0, vmax=span)
        im = ax.imshow(grid, origin="lower", cmap="RdYlGn", norm=norm, aspect="auto")
        for (yi, xi), v in np.ndenumerate(grid):
            ax.text(xi, yi, f"{cell(v)}\n{cell(rate[yi, xi] * 100, '.0f')}%", ha="center", va="center", fontsize=7)
        ax.set_xticks(range(len(xs)), [str(x) for x in xs])
        ax.set_yticks(range(len(ys)), [str(y) for y in ys])
        ax.set_xlabel(kx)
        ax.set_ylabel(ky)
        fig.colorbar(im, label="median min margin m")
        ax.set_title(f"{campaign.name}:\nmedian margin (intrusion rate)", fontsize=10)
        fig.tight_layout()
        save_figure(fig, out_dir / "heatmap.png")
        plt.close(fig)
        written.append("heatmap.png")
    return written


def write_report(campaign: Campaign, rows, points, out_dir: Path, plots: list[str]):
    errors = [r for r in rows if r["status"] != "completed"]
    md = [
        f"# Sweep {campaign.name}",
        "",
        campaign.description,
        "",
        f"Base `{campaign.base}`, mode `{campaign.mode}`, {len(points)} design points x {campaign.seeds} seeds = {len(rows)} runs"
        f" ({len(errors)} failed or in error). Rates are over completed runs; the bound is the one-sided {CONFIDENCE:.0%} Clopper-Pearson upper bound.",
        "",
        "```",
        table(campaign, points),
        "```",
        "",
    ]
    md += [f"![{p}]({p})" for p in plots]
    if errors:
        md += ["", "## Runs that did not complete", ""] + [f"- run {r['index']} ({r['status']}): {r['error']}  \n  `{r['command']}`" for r in errors[:50]]
    write_text_atomic(out_dir / "report.md", "\n".join(md) + "\n")
