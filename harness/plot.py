"""``harness plot RUN_DIR``: a run's tracks and separation margin as PNGs, from its files.

Reads ``timeseries.parquet`` and ``summary.json`` (nothing is flown) and
writes ``track.png`` (top-down east/north, equal aspect) and
``separation.png`` (margin over time); a run that failed says so in both titles
(agent, time, cause) and marks the failing agent's last point. A twin run draws its unicycle world
beside the aircraft, dashed. Positions are the world's own (6-DOF: the
mapped scenario's SI metres).
"""

from pathlib import Path

import numpy as np

from harness.config.schema import ABSENT, ConfigError, Problem
from harness.output.text import printable

TRACK, SEPARATION = "track.png", "separation.png"
MAX_LEGEND_AGENTS = 12  # beyond this a legend hides the plot


def _grid(frame, world: str, column: str) -> np.ndarray:
    """``column`` of ``world`` as an array (law steps, agents): every agent has a row at every step."""
    rows = frame[frame["world"] == world]
    n = len(frame["agent"].cat.categories)
    return rows[column].to_numpy().reshape(-1, n)


def _worlds(frame, summary) -> list[str]:
    """The worlds in the file, the summary's headed world first."""
    present = [w for w in ("6dof", "unicycle") if (frame["world"] == w).any()]
    return present if summary.mode != "unicycle" else ["unicycle"]


def _failures(summary, worlds) -> dict:
    """world -> its Failure, for the worlds drawn that ended in one."""
    out = {worlds[0]: summary.failure}
    if summary.twin is not None and "unicycle" in worlds:
        out["unicycle"] = summary.twin.unicycle.failure
    return {w: f for w, f in out.items() if f is not None}


def _title(summary, worlds, what: str) -> str:
    """``what`` of the run, and each failure that ended a world (agent, time, cause) on a line of its own."""
    lines = [f"{summary.name} ({summary.mode}): {what}"]
    for world, f in _failures(summary, worlds).items():
        lines.append(f"FAILED{f' ({world} world)' if len(worlds) > 1 else ''}: {f.agent} at {f.time_s:.2f} s, {f.cause}")
    return "\n".join(lines)


def _failing_step(frame, world: str, failure, ids) -> tuple[int, int]:
    """(law step, agent index) of the failing agent's last row: the state that ended the run."""
    k = ids.index(failure.agent)
    return len(_grid(frame, world, "time_s")) - 1, k


def _flown_agents(summary) -> list[dict]:
    return (summary.flown_scenario or summary.scenario)["agents"]


def _at(times_s: np.ndarray, values: np.ndarray, t: float) -> np.ndarray:
    """``values`` (steps, ...) at time ``t``, linear between law steps (the separation monitor's chord)."""
    if len(times_s) < 2:
        return values[0]
    k = int(np.clip(np.searchsorted(times_s, t) - 1, 0, len(times_s) - 2))
    s = np.clip((t - times_s[k]) / (times_s[k + 1] - times_s[k]), 0.0, 1.0)
    return values[k] + s * (values[k + 1] - values[k])


def plot_track(frame, summary, path: Path) -> None:
    """Top-down tracks: one line per agent while it flies, start (o) and end (x) markers,
    waypoints (+) and destinations (*), and the closest-approach pair with its collision circles."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle

    from harness.output.files import save_figure

    ids = list(frame["agent"].cat.categories)
    worlds = _worlds(frame, summary)
    colours = plt.get_cmap("tab10")(np.arange(len(ids))) if len(ids) <= 10 else plt.get_cmap("turbo")(np.linspace(0, 1, len(ids)))
    fig, ax = plt.subplots(figsize=(11, 7.5))
    head = worlds[0]
    for world in worlds:
        east, north, active = (_grid(frame, world, c) for c in ("east_m", "north_m", "active"))
        ghost = world != head
        for k, agent in enumerate(ids):
            flying = active[:, k]
            if not flying.any():
                continue
            x, y = east[flying, k], north[flying, k]
            label = None if ghost or len(ids) > MAX_LEGEND_AGENTS else agent
            ax.plot(x, y, color=colours[k], lw=1.0 if ghost else 1.6, ls="--" if ghost else "-", alpha=0.5 if ghost else 0.95, label=label)
            if not ghost:
                ax.plot(x[0], y[0], "o", color=colours[k], ms=6)
                ax.plot(x[-1], y[-1], "x", color=colours[k], ms=8, mew=2)
    for k, agent in enumerate(_flown_agents(summary)):
        route = np.array(agent["waypoints_m"], dtype=float)
        if len(route) > 1:
            ax.plot(route[:-1, 0], route[:-1, 1], "+", color=colours[k], ms=9, mew=1.5)
        ax.plot(route[-1, 0], route[-1, 1], "*", color=colours[k], ms=12, mec="black", mew=0.5)
    if summary.closest_pair is not None:
        _mark_closest(ax, frame, summary, head, ids, Circle)
    for world, f in _failures(summary, worlds).items():
        step, k = _failing_step(frame, world, f, ids)
        x, y = _grid(frame, world, "east_m")[step, k], _grid(frame, world, "north_m")[step, k]
        if np.isfinite(x) and np.isfinite(y):  # a non-finite state has no place to mark
            ax.plot(x, y, "X", color="red", ms=13, mec="black", mew=0.8, zorder=5, label=f"failure{f' ({world})' if len(worlds) > 1 else ''}: {f.agent} at {f.time_s:.2f} s")
    ax.plot([], [], "o", color="grey", label="start")
    ax.plot([], [], "x", color="grey", mew=2, label="end")
    ax.plot([], [], "*", color="grey", mec="black", ms=10, label="destination")
    if len(worlds) > 1:
        ax.plot([], [], "--", color="grey", label=f"{worlds[1]} world (twin)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.set_title(_title(summary, worlds, "tracks flown"))
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8)  # outside: nothing of the tracks hidden
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)


def _mark_closest(ax, frame, summary, world, ids, Circle):
    pair = summary.pairs[0]
    a, b = (ids.index(name) for name in pair.pair)
    times = _grid(frame, world, "time_s")[:, 0]
    east, north = _grid(frame, world, "east_m"), _grid(frame, world, "north_m")
    radii = frame.attrs["radius_m"]
    t = pair.time_of_closest_approach_s
    points = [(float(_at(times, east[:, k], t)), float(_at(times, north[:, k], t))) for k in (a, b)]
    for (x, y), k in zip(points, (a, b)):
        ax.add_patch(Circle((x, y), radii[k], fill=False, color="red", lw=1.5))
    (xa, ya), (xb, yb) = points
    ax.plot([xa, xb], [ya, yb], color="red", lw=1, label=(
        f"closest approach {pair.pair[0]}-{pair.pair[1]} at {t:.2f} s:\n{pair.min_distance_m:.3f} m apart, margin {pair.min_margin_m:.3f} m\n(circles: collision radii)"
    ))


def plot_separation(frame, summary, path: Path) -> None:
    """Separation margin over time: the minimum over pairs, each agent's nearest margin faintly,
    the zero line (the collision radii touch) and Ra (inside it the law only avoids)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection

    from harness.output.files import save_figure

    worlds = _worlds(frame, summary)
    fig, ax = plt.subplots(figsize=(11, 5))
    for world in worlds:
        ghost = world != worlds[0]
        times = _grid(frame, world, "time_s")[:, 0]
        margin = _grid(frame, world, "margin_m")
        if not ghost:
            segments = [np.column_stack((times, margin[:, k])) for k in range(margin.shape[1])]
            ax.add_collection(LineCollection(segments, colors="tab:blue", linewidths=0.7, alpha=0.25, label="each agent's nearest margin"))
        seen = np.isfinite(margin).any(axis=1)
        lowest = np.full(len(times), np.nan)
        lowest[seen] = np.nanmin(margin[seen], axis=1)
        ax.plot(times, lowest, color="black" if not ghost else "tab:orange", lw=1.6, ls="--" if ghost else "-",
                label=f"minimum over pairs ({world} world)" if len(worlds) > 1 else "minimum over pairs")
    ax.axhline(0.0, color="red", lw=1.2, label="0: collision radii touch\n(margin = distance - r_i - r_j)")
    ra_m = (summary.flown_scenario or summary.scenario).get("law", {}).get("Ra_m")
    if ra_m is not None:
        ax.axhline(ra_m, color="grey", lw=1, ls=":", label=f"Ra = {ra_m:g} m: inside it the law only avoids")
    if summary.closest_pair is not None:
        pair = summary.pairs[0]
        ax.plot(pair.time_of_closest_approach_s, pair.min_margin_m, "v", color="red", ms=8,
                label=f"summary's minimum: {pair.min_margin_m:.3f} m\n({pair.pair[0]}-{pair.pair[1]} at {pair.time_of_closest_approach_s:.2f} s)")
    ids = list(frame["agent"].cat.categories)
    for world, f in _failures(summary, worlds).items():
        step, k = _failing_step(frame, world, f, ids)
        ax.axvline(f.time_s, color="red", lw=1, ls="--", label=f"failure{f' ({world})' if len(worlds) > 1 else ''}: {f.agent} at {f.time_s:.2f} s")
        last = _grid(frame, world, "margin_m")[step, k]
        if np.isfinite(last):  # NaN: no neighbour flying, or a non-finite state
            ax.plot(f.time_s, last, "X", color="red", ms=11, mec="black", mew=0.8, zorder=5, label=f"{f.agent}'s last margin: {last:.3f} m")
    ax.autoscale_view()
    ax.set_xlabel("time (s)")
    ax.set_ylabel("separation margin (m)")
    ax.set_title(_title(summary, worlds, f"separation margin, {summary.intrusions} intrusion(s)"))
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8)
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)


def plot_run(run_dir, output=None) -> tuple[Path, Path]:
    """Write ``track.png`` and ``separation.png`` of the run in ``run_dir`` into ``output``
    (default: the run's folder); returns their paths.

        track, separation = plot_run("runs/paper_five_crossing", "docs/images")
    """
    from harness.api import read_run

    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise ConfigError(str(run_dir), [Problem("", ABSENT, "a run folder (runs/<name>) written by `harness run`")])
    result = read_run(run_dir)
    if result.timeseries.empty:  # a run that fails at t = 0 (a trim) writes a series without rows
        failure = result.summary.failure
        said = f"{failure.agent}: {failure.cause}" if failure is not None else "it has no law step"
        raise ConfigError(str(run_dir), [Problem("", ABSENT, f"the run failed at t = 0: {said}; nothing to plot", note=True)])
    out = Path(output) if output is not None else run_dir
    track, separation = out / TRACK, out / SEPARATION
    plot_track(result.timeseries, result.summary, track)
    plot_separation(result.timeseries, result.summary, separation)
    return track, separation


def plot_command(args) -> int:
    track, separation = plot_run(args.run, args.output)
    print(f"wrote {printable(track)} and {printable(separation)}")
    return 0


def add_parser(sub) -> None:
    plot = sub.add_parser("plot", help="draw a run's tracks and separation margin (track.png, separation.png) from its timeseries.parquet")
    plot.add_argument("run", metavar="RUN_DIR", help="run directory (runs/<name>) holding summary.json and timeseries.parquet")
    plot.add_argument("--output", "-o", metavar="DIR", help="folder for the two PNGs (default: RUN_DIR)")
    plot.set_defaults(func=plot_command)
