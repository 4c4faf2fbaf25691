"""The linear figures of the inner-loop gains a campaign flies, beside its separation figures.

A 6-DOF or twin campaign flies each aircraft under the gains of its effective
profile (``RunSetup.profiles``: the aircraft's profile with the scenario's
overrides). For every distinct gain set among them the analysis of
``harness gains`` (:func:`harness.gains.analysis.analyse`, at the profile's
v_min, cruise and v_max) runs once per campaign, on the campaign's executor,
and is stored as ``OUT/<sweep>/linear/<key>.json``. The key digests all the
analysis reads: the profile's name, model, envelope, defaults and gains, the
analysis's rates and window, the JSBSim version and, for a project model, its
files. A resumed or repeated campaign reads the stored figures back.

Every row of a design point then carries, over its fleet's gain sets, their
loops and the analysis's design speeds:

- ``linear_gain_margin_db``: the smallest gain margin, upward or downward
  (``min(GM, -GM_low)``: a loop that is only conditionally stable also goes
  unstable when its gain falls);
- ``linear_phase_margin_deg``: the smallest phase margin, and
  ``linear_phase_margin_at`` the loop and speed that have it;
- ``linear_turn_bandwidth_rad_s``: the slowest closed turn-rate loop (the law's
  command u to the achieved turn rate, -3 dB);
- ``law_bandwidth_rad_s``: the bandwidth of the law's heading loop, its gain K
  as the aircraft fly it (K x S / L in paper units);
- ``turn_bandwidth_over_law``: the ratio of the two (the slowest agent's loop
  over K). This is not the ratio ``harness gains`` checks, which divides by
  ``max(K, 2 Vmax / Ra)`` at the paper's K and Ra: here it is the run's own K;
- ``linear_step_error_pct``: the largest difference between the linear closed
  loop and JSBSim over the same small steps, in % of the response's peak;
- ``gains_checks_passed``: whether every check of ``harness gains`` holds;
- ``linear_gain_sets``: the keys of the fleet's gain sets (their files in
  ``linear/``), and ``linear_error``: why an analysis did not complete.

A design point's profiles and K do not depend on the replicate's seed (it moves
starts and draws noise, not aircraft), so they are read once per design point.
"""

import dataclasses
import json
import math
import warnings
from dataclasses import dataclass
from pathlib import Path

from harness.campaigns.keys import digest, model_digest
from harness.campaigns.rows import NO_ERROR
from harness.campaigns.sweep import Campaign, value_text
from harness.config.profiles import Profile
from harness.output.files import clear_partials, save_figure, write_json_atomic
from harness.output.tables import cell, markdown_table, text_table

LINEAR_DIR = "linear"
COLUMNS = (
    "linear_gain_sets", "linear_gain_margin_db", "linear_phase_margin_deg", "linear_phase_margin_at", "linear_turn_bandwidth_rad_s",
    "law_bandwidth_rad_s", "turn_bandwidth_over_law", "linear_step_error_pct", "gains_checks_passed", "linear_error",
)
PLOT = "margin_vs_linear.png"
LABELLED_POINTS_MAX = 40  # beyond this many design points the plot's labels would cover it


def applies(campaign: Campaign) -> bool:
    """Aircraft fly (6-DOF, twin): unicycles have no inner loops."""
    return campaign.mode != "unicycle"


# ---- the key of a gain set ----------------------------------------------------------------------


def gain_set_key(profile: Profile) -> str:
    """Digest of everything :func:`analyse` reads of a profile, and of its rates and window."""
    from harness.gains.analysis import AUTOPILOT_RATE_HZ, FDM_RATE_HZ, STEP_WINDOW_S

    read = {f: dataclasses.asdict(getattr(profile, f)) for f in ("model", "envelope", "defaults", "gains")}
    read["name"] = profile.name  # the figures carry it (errors name their profile)
    read["rates"] = [AUTOPILOT_RATE_HZ, FDM_RATE_HZ, STEP_WINDOW_S]
    read["model_files"] = model_digest(profile.jsbsim_model())
    return digest(json.dumps(read, sort_keys=True).encode())


# ---- one gain set's figures -----------------------------------------------------------------------


@dataclass(frozen=True)
class GainSetFigures:
    """The headline of one analysis (worst over loops and design speeds), and its detail per speed."""

    key: str
    profile: str
    gains: dict  # name -> value, the gain set analysed
    status: str  # "completed" or "error"
    error: str
    gain_margin_db: float = math.nan
    gain_margin_at: str = ""
    phase_margin_deg: float = math.nan
    phase_margin_at: str = ""
    turn_bandwidth_rad_s: float = math.nan  # nan: a closed turn-rate loop without a -3 dB point
    turn_bandwidth_at: str = ""
    step_error_pct: float = math.nan
    step_error_at: str = ""
    checks_passed: bool | None = None
    points: tuple = ()  # per design speed: loops' margins and bandwidths, step errors

    def to_doc(self) -> dict:
        return _encode(dataclasses.asdict(self))

    @classmethod
    def from_doc(cls, doc: dict) -> "GainSetFigures":
        doc = _decode(doc)
        return cls(**(doc | {"points": tuple(doc["points"])}))


_NOT_FINITE = {"inf": math.inf, "-inf": -math.inf, "nan": math.nan}


def _encode(value):
    """JSON has no infinity (a loop whose phase never reaches -180 deg has an infinite gain margin): as text."""
    if isinstance(value, float) and not math.isfinite(value):
        return repr(value)
    if isinstance(value, dict):
        return {k: _encode(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_encode(v) for v in value]
    return value


def _decode(value):
    if isinstance(value, str) and value in _NOT_FINITE:
        return _NOT_FINITE[value]
    if isinstance(value, dict):
        return {k: _decode(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_decode(v) for v in value]
    return value


def _worst(items, lowest: bool = True) -> tuple[float, str]:
    """(value, where) of the smallest (or largest) value; a nan wins: a figure that is undefined somewhere is undefined."""
    items = list(items)
    for value, where in items:
        if math.isnan(value):
            return value, where
    return (min if lowest else max)(items, key=lambda item: item[0])


def figures_of(key: str, analysis) -> GainSetFigures:
    """The campaign's figures of one :class:`harness.gains.analysis.GainAnalysis`."""
    at = lambda p, what: f"{what} at {p.point.speed_mps:g} m/s"  # noqa: E731
    loops = [(lp, p) for p in analysis.points for lp in p.loops]
    gm = _worst((min(lp.margins.gain_margin_db, -lp.margins.lower_gain_margin_db), at(p, lp.loop)) for lp, p in loops)
    pm = _worst((lp.margins.phase_margin_deg, at(p, lp.loop)) for lp, p in loops)
    bw = _worst((p.law.turn_bandwidth_rad_s, at(p, "turn rate")) for p in analysis.points)
    step = _worst(((100.0 * s.error, at(p, f"{s.name} step")) for p in analysis.points for s in p.steps), lowest=False)
    points = tuple(
        {
            "speed_mps": p.point.speed_mps,
            "max_pole_magnitude": p.max_pole_magnitude,
            "loops": [
                {"loop": lp.loop, "broken_at": lp.broken_at, "gain_margin_db": lp.margins.gain_margin_db,
                 "lower_gain_margin_db": lp.margins.lower_gain_margin_db, "phase_margin_deg": lp.margins.phase_margin_deg,
                 "bandwidth_rad_s": lp.bandwidth_rad_s}
                for lp in p.loops
            ],
            "turn_bandwidth_rad_s": p.law.turn_bandwidth_rad_s,
            "step_error_pct": {s.name: 100.0 * s.error for s in p.steps},
            "passed": p.passed,
        }
        for p in analysis.points
    )
    gains = analysis.profile.gains
    return GainSetFigures(
        key=key, profile=analysis.profile.name, gains=dataclasses.asdict(gains), status="completed", error=NO_ERROR,
        gain_margin_db=gm[0], gain_margin_at=gm[1], phase_margin_deg=pm[0], phase_margin_at=pm[1],
        turn_bandwidth_rad_s=bw[0], turn_bandwidth_at=bw[1], step_error_pct=step[0], step_error_at=step[1],
        checks_passed=analysis.passed, points=points,
    )


def analyse_gain_set(key: str, profile: Profile) -> dict:
    """One gain set's figures as a stored document (the executor's task); never raises: an
    analysis that cannot complete (a trim that fails, say) is stored with its cause."""
    from harness.gains.analysis import analyse

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # python-control's notes on discrete-time margins, as in harness gains
            analysis = analyse(profile, profile.autopilot_gains())
        return figures_of(key, analysis).to_doc()
    except Exception as exc:  # noqa: BLE001 - one gain set that cannot be analysed must not stop a campaign
        return GainSetFigures(key, profile.name, dataclasses.asdict(profile.gains), "error", f"{type(exc).__name__}: {exc}").to_doc()


# ---- a campaign's gain sets -----------------------------------------------------------------------


@dataclass(frozen=True)
class Fleet:
    """What one design point flies: its agents' gain-set keys and profiles, and the law's K as flown."""

    keys: tuple[str, ...]
    profiles: tuple[Profile, ...]
    law_bandwidth_rad_s: float


def fleet_of(campaign: Campaign, point: int) -> Fleet:
    setup = campaign.prepare(point)  # as its runs find their aircraft
    return Fleet(tuple(gain_set_key(p) for p in setup.profiles), setup.profiles, float(setup.law.navigation.K_per_s))


def _stored(path: Path, key: str) -> GainSetFigures | None:
    try:
        figures = GainSetFigures.from_doc(json.loads(path.read_text()))
    except (OSError, ValueError, TypeError, KeyError):
        return None
    return figures if figures.key == key and figures.status in ("completed", "error") else None


@dataclass(frozen=True)
class LinearFigures:
    gain_sets: dict  # key -> GainSetFigures
    columns: dict  # design point -> its rows' linear columns
    computed: int  # analyses run in this pass (the others were stored)


def linear_figures(campaign: Campaign, out_dir: Path, executor, progress=None) -> LinearFigures:
    """Every distinct gain set's figures, each analysed once and stored; the columns of every design point."""
    folder = out_dir / LINEAR_DIR
    folder.mkdir(parents=True, exist_ok=True)
    clear_partials(folder)  # writes an interrupt cut short: those gain sets are redone
    fleets = [fleet_of(campaign, p) for p in range(campaign.n_points)]
    profiles = {}
    for fleet in fleets:
        for key, profile in zip(fleet.keys, fleet.profiles):
            profiles.setdefault(key, profile)
    figures = {}
    for key in profiles:
        stored = _stored(folder / f"{key}.json", key)
        if stored is not None:
            figures[key] = stored
    todo = [key for key in profiles if key not in figures]
    failed = sum(f.status != "completed" for f in figures.values())
    if progress:
        progress(len(figures), len(profiles), failed)
    for key, doc in executor.run(((key, (key, profiles[key])) for key in todo), fn=analyse_gain_set):
        write_json_atomic(folder / f"{key}.json", doc)
        figures[key] = GainSetFigures.from_doc(doc)
        failed += figures[key].status != "completed"
        if progress:
            progress(len(figures), len(profiles), failed)
    columns = {p: _columns(fleet, figures) for p, fleet in enumerate(fleets)}
    return LinearFigures(figures, columns, len(todo))


def _columns(fleet: Fleet, figures: dict) -> dict:
    keys = tuple(dict.fromkeys(fleet.keys))  # distinct, in agent order
    sets = [figures[k] for k in keys]
    out = dict.fromkeys(COLUMNS)
    out["linear_gain_sets"] = " ".join(keys)
    out["law_bandwidth_rad_s"] = fleet.law_bandwidth_rad_s
    errors = [f"{f.profile} {f.key}: {f.error}" for f in sets if f.status != "completed"]
    if errors:
        out["linear_error"] = "; ".join(errors)
        return out
    name = (lambda f, at: f"{f.profile} {at}") if len(sets) > 1 else (lambda f, at: at)
    gm = _worst((f.gain_margin_db, "") for f in sets)
    pm = _worst((f.phase_margin_deg, name(f, f.phase_margin_at)) for f in sets)
    bw = _worst((f.turn_bandwidth_rad_s, "") for f in sets)
    step = _worst(((f.step_error_pct, "") for f in sets), lowest=False)
    out |= {
        "linear_gain_margin_db": gm[0], "linear_phase_margin_deg": pm[0], "linear_phase_margin_at": pm[1],
        "linear_turn_bandwidth_rad_s": bw[0], "turn_bandwidth_over_law": bw[0] / fleet.law_bandwidth_rad_s,
        "linear_step_error_pct": step[0], "gains_checks_passed": all(f.checks_passed for f in sets), "linear_error": NO_ERROR,
    }
    return out


# ---- outputs --------------------------------------------------------------------------------------


def present(rows) -> bool:
    return any("linear_gain_sets" in r for r in rows)


def result_columns(rows) -> tuple[str, ...]:
    """The linear columns of ``results.csv``: none for a unicycle campaign."""
    return COLUMNS if present(rows) else ()


def with_columns(points: list[dict], rows) -> list[dict]:
    """The aggregate's entries with their design point's linear columns (the same for every replicate)."""
    if not present(rows):
        return points
    first = {}
    for r in rows:
        first.setdefault(r["point"], r)
    return [p | {c: first[p["point"]].get(c) for c in COLUMNS} for p in points]


def _point_margin(point: dict, rows) -> tuple[float, bool]:
    """(smallest margin, from completed runs?): a design point none of whose runs completed
    shows the margin its runs kept until they ended."""
    if point["completed"]:
        return point["margin_min_m"], True
    margins = [r["min_margin_m"] for r in rows if r["point"] == point["point"] and r.get("min_margin_m") is not None]
    return (min(margins) if margins else math.nan), False


def table_rows(campaign: Campaign, points, rows):
    header = [*campaign.keys, "GM dB", "PM deg", "PM at", "turn bw rad/s", "bw / K", "step err %", "gains checks", "margin min m", "intr. runs"]
    body = []
    for p in points:
        margin, completed = _point_margin(p, rows)
        body.append([
            *(value_text(p.get(k)) for k in campaign.keys), cell(p["linear_gain_margin_db"], ".1f"), cell(p["linear_phase_margin_deg"], ".1f"),
            cell(p["linear_phase_margin_at"]) if p["linear_error"] == NO_ERROR else f"error: {p['linear_error']}",
            cell(p["linear_turn_bandwidth_rad_s"], ".3f"), cell(p["turn_bandwidth_over_law"], ".2f"), cell(p["linear_step_error_pct"], ".1f"),
            "pass" if p["gains_checks_passed"] else ("FAIL" if p["gains_checks_passed"] is False else "-"),
            cell(margin, ".1f") + ("" if completed else " (no run completed)"), f"{p['runs_with_intrusion']}/{p['completed']}",
        ])
    return header, body


def table(campaign: Campaign, points, rows) -> str:
    return "\n".join(text_table(*table_rows(campaign, points, rows)))


NOTE = (
    "Linear figures of each design point's gain sets (`harness gains`' analysis at the profile's v_min, cruise and v_max; worst over "
    "loops, speeds and the fleet's gain sets): GM the smallest gain margin up or down, PM the smallest phase margin and where; turn bw the "
    "slowest closed turn-rate loop (-3 dB); bw / K that over the law's heading gain K as flown; step err the largest linear-against-JSBSim "
    "step difference in % of the peak; gains checks whether every check of `harness gains` holds. Margin min is over the completed runs "
    "(where none completed: until the runs ended); intr. runs: runs with an intrusion of those completed."
)


def markdown(campaign: Campaign, points, rows) -> list[str]:
    return ["## Linear figures of the inner-loop gains", "", NOTE, "", *markdown_table(*table_rows(campaign, points, rows)), ""]


def write_plot(campaign: Campaign, points, rows, out_dir: Path, plt) -> str:
    """:func:`figure`, written as ``OUT/<sweep>/margin_vs_linear.png``."""
    fig = figure(campaign, points, rows, plt)
    save_figure(fig, out_dir / PLOT)
    plt.close(fig)
    return PLOT


def figure(campaign: Campaign, points, rows, plt):
    """Separation margin against the worst phase margin and against the bandwidth ratio, one marker per design point."""
    from harness.gains.analysis import LAW_SEPARATION, MIN_PHASE_MARGIN_DEG

    fig, axes = plt.subplots(1, 2, figsize=(12, 4.8), sharey=True)
    # The ratio plotted is over the run's own K; harness gains' rule divides by max(K, 2 Vmax / Ra)
    # at the paper's K and Ra, so the line marks the rule's factor on K alone, and says so.
    panels = (
        (axes[0], "linear_phase_margin_deg", "worst phase margin (deg; over loops and design speeds)", MIN_PHASE_MARGIN_DEG,
         f"harness gains' floor ({MIN_PHASE_MARGIN_DEG:g} deg)", "against the worst phase margin"),
        (axes[1], "turn_bandwidth_over_law", "closed turn-rate bandwidth / law's K as flown (rad/s over rad/s)", LAW_SEPARATION,
         f"{LAW_SEPARATION:g} x K as flown (harness gains: {LAW_SEPARATION:g} x max(K, 2 Vmax/Ra))", "against the turn-rate bandwidth over the law's"),
    )
    label = len(points) <= LABELLED_POINTS_MAX
    for ax, column, xlabel, floor, floor_label, title in panels:
        shown = {"no intrusion": False, "intrusion": False, "no run completed": False}
        hidden = 0
        for p in points:
            x = p.get(column)
            margin, completed = _point_margin(p, rows)
            if x is None or not math.isfinite(x) or not math.isfinite(margin):
                hidden += 1
                continue
            kind = "no run completed" if not completed else ("intrusion" if p["runs_with_intrusion"] else "no intrusion")
            style = {"no intrusion": dict(color="tab:blue", marker="o"), "intrusion": dict(color="tab:red", marker="o"),
                     "no run completed": dict(color="0.4", marker="x")}[kind]
            legend = "no run completed (margin until they ended)" if kind == "no run completed" else kind
            ax.scatter([x], [margin], s=36, label=None if shown[kind] else legend, **style)
            shown[kind] = True
            if label and campaign.keys:
                ax.annotate(", ".join(value_text(p.get(k)) for k in campaign.keys), (x, margin), xytext=(4, 3), textcoords="offset points", fontsize=6)
        ax.axhline(0.0, color="k", lw=0.6)
        ax.axvline(floor, color="0.5", lw=0.8, ls="--", label=floor_label)
        ax.set_xlabel(xlabel)
        ax.set_title(title + (f"\n({hidden} design point(s) without a finite value not shown)" if hidden else ""), fontsize=9)
        ax.legend(fontsize=7)
    axes[0].set_ylabel("min separation margin (m; < 0: intrusion)")
    keys = ", ".join(campaign.keys)
    fig.suptitle(f"{campaign.name}: separation margin against the inner loops' linear figures" + (f"\n(labels: {keys})" if label and keys else ""), fontsize=10)
    fig.tight_layout()
    return fig
