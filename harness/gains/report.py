"""``harness gains`` output: a printed table, and ``report.md`` with Bode and step plots."""

from pathlib import Path

import control as ct
import numpy as np

from harness.output.files import save_figure, write_text_atomic
from harness.gains.analysis import (
    AUTOPILOT_RATE_HZ, FDM_RATE_HZ, LAW_SEPARATION, MIN_GAIN_MARGIN_DB, MIN_PHASE_MARGIN_DEG, STEP_AGREEMENT, STEP_WINDOW_S, GainAnalysis,
)
from harness.gains.design import DesignResult
from harness.gains.loops import frequency_grid, frequency_response
from harness.config.profiles import Gains
from harness.output.tables import cell, markdown_table, text_table


STEP_UNITS = {"turn rate": "rad/s", "airspeed": "m/s", "altitude": "m"}


def _ok(flag: bool) -> str:
    return "pass" if flag else "FAIL"


def loop_rows(analysis: GainAnalysis):
    header = (
        "speed m/s", "loop", "broken at", "GM dB", "GM low dB", "PM deg", "crossover rad/s", "bandwidth rad/s",
        "rise s", "settle s", "overshoot %", f"y({STEP_WINDOW_S:g} s) / cmd", "",
    )
    rows = []
    for p in analysis.points:
        for lp in p.loops:
            m = lp.margins
            rows.append((
                cell(p.point.speed_mps, "g"), lp.loop, lp.broken_at, cell(m.gain_margin_db, ".1f"), cell(m.lower_gain_margin_db, ".1f"),
                cell(m.phase_margin_deg, ".1f"), cell(m.crossover_rad_s, ".3f"), cell(lp.bandwidth_rad_s, ".3f"),
                cell(lp.rise_s, ".2f"), cell(lp.settling_s, ".2f"), cell(lp.overshoot_pct, ".1f"), cell(lp.final_over_command, ".2f"), _ok(lp.passed),
            ))
    return header, rows


STEP_NOTE = (
    f"Rise (10-90 %), 2 % settling and overshoot are measured on the unit step of each closed loop against its value at the end of the "
    f"{STEP_WINDOW_S:g} s window, y({STEP_WINDOW_S:g} s), not the DC gain, which a slow mode may reach only long after the window "
    "(the pitch loop closed alone, the altitude loop open, settles near 1 and drifts to its DC gain on the phugoid); "
    "y over the command is in its own column."
)


def check_rows(analysis: GainAnalysis):
    header = ("speed m/s", "closed loop |z|max", "Dutch-roll damping", "law bw rad/s", "turn-rate bw rad/s", "ratio", "turn step err %", "speed step err %", "altitude step err %", "")
    rows = []
    for p in analysis.points:
        errs = {s.name: s.error for s in p.steps}
        rows.append((
            cell(p.point.speed_mps, "g"), cell(p.max_pole_magnitude, ".5f"), cell(p.dutch_roll_damping, ".3f"),
            cell(p.law.law_bandwidth_rad_s, ".3f"), cell(p.law.turn_bandwidth_rad_s, ".3f"), cell(p.law.ratio, ".2f"),
            cell(100 * errs["turn rate"], ".1f"), cell(100 * errs["airspeed"], ".1f"), cell(100 * errs["altitude"], ".1f"), _ok(p.passed),
        ))
    return header, rows


def gains_rows(shipped: Gains, designed: Gains | None):
    names = [n for n in shipped.__dataclass_fields__]
    header = ("gain", "profile", "designed") if designed else ("gain", "profile")
    rows = [(n, f"{getattr(shipped, n):.4g}") + ((f"{getattr(designed, n):.4g}",) if designed else ()) for n in names]
    return header, rows


def _text(header, rows) -> str:
    return "\n".join(text_table(header, rows))


def md_table(header, rows) -> str:
    return "\n".join(markdown_table(header, rows))


def render(analysis: GainAnalysis, design: DesignResult | None) -> str:
    a = analysis
    lines = [f"gains of {a.profile.name}: {'PASS' if a.passed else 'FAIL'}", ""]
    lines.append(_text(*gains_rows(a.profile.gains, design.gains if design else None)))
    lines += ["", _text(*loop_rows(a)), STEP_NOTE, "", _text(*check_rows(a))]
    cruise = a.points[len(a.points) // 2].law
    lines += [
        "",
        f"law: K = {cruise.K_per_s:.3f} 1/s, 2 Vmax / Ra = {cruise.avoidance_rate_rad_s:.3f} rad/s; the avoidance term at Ra asks "
        f"{cruise.avoidance_turn_rate_rad_s:.3f} rad/s, the bank limit allows {cruise.turn_rate_limit_rad_s:.3f} rad/s at cruise"
        + (" (it saturates there)" if cruise.avoidance_turn_rate_rad_s > cruise.turn_rate_limit_rad_s else ""),
    ]
    if not a.passed:
        lines += ["", "failing:"] + [f"  {f}" for f in a.failures()]
    return "\n".join(lines)


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def bode_figure(a: GainAnalysis):
    """Return ratios at each loop's break point, every design point, margins marked."""
    plt = _pyplot()
    loops = [lp.loop for lp in a.points[0].loops]
    fig, axes = plt.subplots(2, len(loops), figsize=(3.2 * len(loops), 6), sharex="col")
    for j, name in enumerate(loops):
        for p in a.points:
            lp = next(x for x in p.loops if x.loop == name)
            w = frequency_grid(lp.L.dt, 1e-2, 800)
            h = frequency_response(lp.L, w)
            mag, phase = 20 * np.log10(np.abs(h)), np.degrees(np.unwrap(np.angle(h)))
            line = axes[0, j].semilogx(w, mag, label=f"{p.point.speed_mps:g} m/s")[0]
            axes[1, j].semilogx(w, phase, color=line.get_color())
            m = lp.margins
            # the margins where they are read: phase margin at the gain crossover, gain margin at the phase crossover
            if np.isfinite(m.crossover_rad_s):
                ph = np.interp(np.log(m.crossover_rad_s), np.log(w), phase)
                axes[1, j].plot([m.crossover_rad_s] * 2, [ph, ph - m.phase_margin_deg], color=line.get_color(), lw=2)
                axes[1, j].plot(m.crossover_rad_s, ph, "o", color=line.get_color(), ms=3)
            if np.isfinite(m.phase_crossover_rad_s) and np.isfinite(m.gain_margin_db):
                axes[0, j].plot([m.phase_crossover_rad_s] * 2, [0.0, -m.gain_margin_db], color=line.get_color(), lw=2)
                axes[0, j].plot(m.phase_crossover_rad_s, -m.gain_margin_db, "s", color=line.get_color(), ms=3)
        worst = min((next(x for x in p.loops if x.loop == name).margins for p in a.points), key=lambda m: m.phase_margin_deg)
        axes[0, j].axhline(0, color="k", lw=0.6)
        low, high = axes[1, j].get_ylim()
        for level in range(-180 + 360 * int(np.floor((low + 180) / 360)), int(high) + 1, 360):  # -180 deg, modulo 360
            axes[1, j].axhline(level, color="k", lw=0.6)
        axes[1, j].set_ylim(low, high)
        axes[0, j].set_title(f"{name} (at {lp.broken_at})\nworst GM {cell(worst.gain_margin_db, '.1f')} dB, PM {cell(worst.phase_margin_deg, '.1f')} deg", fontsize=9)
        axes[1, j].set_xlabel("frequency (rad/s)")
    axes[0, 0].set_ylabel("|L| (dB)")
    axes[1, 0].set_ylabel("phase of L (deg)")
    axes[0, 0].legend(fontsize=7)
    fig.suptitle(f"{a.profile.name}: return ratios, loop broken at each signal, all others closed; bars: gain margin (top) at the phase "
                 "crossover, phase margin (bottom) at the gain crossover", fontsize=9)
    fig.tight_layout()
    return fig



def steps_figure(a: GainAnalysis):
    """Unit steps of every closed loop, every design point."""
    plt = _pyplot()
    loops = [lp.loop for lp in a.points[0].loops]
    closed = [name for name in loops if next(x for x in a.points[0].loops if x.loop == name).T is not None]
    fig, axes = plt.subplots(1, len(closed), figsize=(3.2 * len(closed), 3.2))
    for j, name in enumerate(closed):
        for p in a.points:
            lp = next(x for x in p.loops if x.loop == name)
            t = np.arange(0.0, STEP_WINDOW_S, lp.T.dt)
            r = ct.step_response(lp.T, t)
            axes[j].plot(r.time, np.asarray(r.outputs).ravel(), label=f"{p.point.speed_mps:g} m/s")
        axes[j].set_title(f"{name}: unit step", fontsize=9)
        axes[j].set_xlabel("time (s)")
        axes[j].set_ylabel("output / command (unit step)")
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    return fig



def comparison_figure(a: GainAnalysis):
    """The same small steps on the linear closed loop and on JSBSim."""
    plt = _pyplot()
    steps = [s.name for s in a.points[0].steps]
    fig, axes = plt.subplots(len(a.points), len(steps), figsize=(3.6 * len(steps), 2.6 * len(a.points)), squeeze=False)
    for i, p in enumerate(a.points):
        for j, s in enumerate(p.steps):
            ax = axes[i, j]
            ax.plot(s.t_s, s.linear, label="linear")
            ax.plot(s.t_s, s.nonlinear, "--", label="JSBSim")
            unit = STEP_UNITS[s.name]
            ax.set_title(f"{p.point.speed_mps:g} m/s, {s.name} step {s.size:.3g} {unit}: differ by {100 * s.error:.1f} % of the peak", fontsize=9)
            ax.set_xlabel("time (s)")
            ax.set_ylabel(f"{s.name} change ({unit})")
    axes[0, 0].legend(fontsize=7)
    fig.tight_layout()
    return fig


FIGURES = {"bode.png": bode_figure, "steps.png": steps_figure, "linear_vs_jsbsim.png": comparison_figure}


def write_report(analysis: GainAnalysis, design: DesignResult | None, out_dir: Path) -> Path:
    out_dir.mkdir(parents=True, exist_ok=True)
    a = analysis
    plt = _pyplot()
    for name, figure in FIGURES.items():
        fig = figure(a)
        save_figure(fig, out_dir / name)
        plt.close(fig)

    cruise = a.points[len(a.points) // 2]
    md = [
        f"# Inner-loop gains: {a.profile.name}",
        "",
        f"Result: **{'PASS' if a.passed else 'FAIL'}**. Design points: "
        + ", ".join(f"{p.point.speed_mps:g} m/s" for p in a.points)
        + f" at {cruise.point.altitude_m:g} m. Autopilot {AUTOPILOT_RATE_HZ} Hz, FDM {FDM_RATE_HZ} Hz.",
        "",
        f"Requirements: gain margin >= {MIN_GAIN_MARGIN_DB:g} dB (and <= -{MIN_GAIN_MARGIN_DB:g} dB where the loop is only conditionally stable), "
        f"phase margin >= {MIN_PHASE_MARGIN_DEG:g} deg at every loop's break point with all other loops closed; closed loop stable; "
        f"turn-rate bandwidth >= {LAW_SEPARATION:g} x the law's; linear and JSBSim small-step responses within {100 * STEP_AGREEMENT:g} % of the peak.",
        "",
        "## Gains",
        "",
        md_table(*gains_rows(a.profile.gains, design.gains if design else None)),
        "",
        "## Loops",
        "",
        md_table(*loop_rows(a)),
        "",
        STEP_NOTE,
        "",
        "![Bode](bode.png)",
        "",
        "![Steps](steps.png)",
        "",
        "## The law's demand, the Dutch roll, linear against JSBSim",
        "",
        md_table(*check_rows(a)),
        "",
        f"The law's bandwidth is max(K, 2 Vmax / Ra) = max({cruise.law.K_per_s:.3f}, {cruise.law.avoidance_rate_rad_s:.3f}) rad/s "
        f"for the paper's parameters scaled to this aircraft. The avoidance term at Ra asks for {cruise.law.avoidance_turn_rate_rad_s:.3f} rad/s; "
        f"the bank limit allows {cruise.law.turn_rate_limit_rad_s:.3f} rad/s at cruise.",
        "",
        "![Linear against JSBSim](linear_vs_jsbsim.png)",
        "",
        f"Linear models: JSBSim's FGLinearization about each trim; powerplant lag identified from a throttle step "
        f"({cruise.model.thrust_lag_s:.2f} s at cruise); sampled by a zero-order hold without delay (the autopilot runs "
        f"inside the FDM, after the motion is integrated); longitudinal-lateral coupling "
        f"{cruise.model.coupling():.2g} of the largest entry of A.",
    ]
    if design and (design.zeroed or design.notes):
        md += ["", "## Design notes", ""] + [f"- {n}" for n in design.notes] + [f"- {z} set to 0: its formula came out negative" for z in design.zeroed]
    if not a.passed:
        md += ["", "## Failing", ""] + [f"- {f}" for f in a.failures()]
    path = out_dir / "report.md"
    write_text_atomic(path, "\n".join(md) + "\n")
    return path
