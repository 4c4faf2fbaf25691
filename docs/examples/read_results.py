"""Read a campaign's results and a run's time series with pandas, and plot them.

    python docs/examples/read_results.py OUT_DIR

runs the small sweep beside this script (``small_sweep.toml``: the head-on
pair against Ra, 8 unicycle runs) and one 6-DOF head-on run, both into
``OUT_DIR``, then writes into ``OUT_DIR``:

* ``margin_vs_ra.png``: the minimum separation margin of every run against the swept Ra;
* ``bank_and_turn_rate.png``: one aircraft's bank, and its turn-rate command and
  the turn rate it flew, over time.

A second call reuses the campaign's finished runs (sweeps resume) and flies the
6-DOF run again.
"""

import argparse
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from harness import run, sweep

HERE = Path(__file__).resolve().parent
SCENARIO = HERE.parent.parent / "scenarios" / "paper_head_on.toml"


def margin_against_ra(results, path: Path) -> None:
    """Every run's minimum margin (one dot per seed) and the worst per Ra."""
    done = results[results["status"] == "completed"]
    worst = done.groupby("law.Ra_m")["min_margin_m"].min()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    ax.plot(done["law.Ra_m"], done["min_margin_m"], "o", alpha=0.6, label="one run (seed)")
    ax.plot(worst.index, worst.to_numpy(), "-", color="black", label="worst over seeds")
    ax.axhline(0.0, color="red", lw=1, label="0: collision radii touch")
    ax.set_xlabel("avoidance-only range Ra (m)")
    ax.set_ylabel("minimum separation margin (m)")
    ax.set_title("head-on pair, noisy sensor: margin against Ra")
    ax.grid(True, alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def bank_and_turn_rate(series, agent: str, path: Path) -> None:
    """One aircraft while it flies: bank (top), turn-rate command and achieved turn rate (bottom)."""
    one = series[(series["world"] == "6dof") & (series["agent"] == agent) & series["active"]]
    fig, (top, bottom) = plt.subplots(2, 1, sharex=True, figsize=(8, 6))
    top.plot(one["time_s"], one["bank_deg"], color="tab:purple")
    top.set_ylabel("bank (deg, right wing down +)")
    top.set_title(f"{agent}: bank and turn rate, 6-DOF head-on")
    bottom.plot(one["time_s"], one["turn_rate_cmd_dps"], label="law's command")
    bottom.plot(one["time_s"], one["turn_rate_dps"], label="flown", alpha=0.8)
    bottom.set_xlabel("time (s)")
    bottom.set_ylabel("turn rate (deg/s, right +)")
    bottom.legend()
    for ax in (top, bottom):
        ax.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", type=Path, help="folder for the campaign, the run and the PNGs")
    parser.add_argument("--workers", type=int, default=1, help="local processes for the sweep (default 1)")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)

    campaign = sweep(HERE / "small_sweep.toml", workers=args.workers, out=args.out)
    print(campaign.results[["law.Ra_m", "seed", "min_margin_m", "intrusions"]].to_string(index=False))
    margin_against_ra(campaign.results, args.out / "margin_vs_ra.png")

    result = run(SCENARIO, "6dof", out=args.out, record=False)
    series = result.timeseries
    agent = result.summary.agents[0].id
    bank_and_turn_rate(series, agent, args.out / "bank_and_turn_rate.png")
    flying = series[series["active"]]
    print(f"{agent}: largest |bank| {flying[flying.agent == agent].bank_deg.abs().max():.1f} deg;"
          f" min margin {result.summary.min_margin_m:.1f} m (series at law steps: {flying.margin_m.min():.1f} m)")
    print(f"wrote {args.out / 'margin_vs_ra.png'} and {args.out / 'bank_and_turn_rate.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
