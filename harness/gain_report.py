"""``harness gains`` output: a printed table, and ``report.md`` with Bode and step plots."""

from pathlib import Path

import control as ct
import numpy as np

from harness.files import save_figure, write_text_atomic
from harness.gain_analysis import (
    AUTOPILOT_RATE_HZ, FDM_RATE_HZ, LAW_SEPARATION, MIN_GAIN_MARGIN_DB, MIN_PHASE_MARGIN_DEG, STEP_AGREEMENT, STEP_WINDOW_S, GainAnalysis,
)
from harness.gain_design import DesignResult
from harness.loops import frequency_grid, frequency_response
from harness.profiles import Gains
from harness.tables import cell, text_table


def _ok(flag: bool) -> str:
    return "pass" if flag else "FAIL"


def loop_rows(analysis: GainAnalysis):
    header = ("speed m/s", "loop", "broken at", "GM dB", "GM low dB", "PM deg", "crossover rad/s", "bandwidth rad/s", "rise s", "settle s", "overshoot %", "")
    rows = []
    for p in analysis.points:
        for lp in p.loops:
            m = lp.margins
            rows.append((
                cell(p.point.speed_mps, "g"), lp.loop, lp.broken_at, cell(m.gain_margin_db, ".1f"), cell(m.lower_gain_margin_db, ".1f"),
                cell(m.phase_margin_deg, ".1f"), cell(m.crossover_rad_s, ".3f"), cell(lp.bandwidth_rad_s, ".3f"),
                cell(lp.rise_s, ".2f"), cell(lp.settling_s, ".2f"), cell(lp.overshoot_pct, ".1f"), _ok(lp.passed),
            ))
    return header, rows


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
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(out)


def render(analysis: GainAnalysis, design: DesignResult | None) -> str:
    a = analysis
    lines = [f"gains of {a.profile.name}: {'PASS' if a.passed else 'FAIL'}", ""]
    lines.append(_text(*gains_rows(a.profile.gains, design.gains if design else None)))
    lines += ["", _text(*loop_rows(a)), "", _text(*check_rows(a))]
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


def write_report(analysis: GainAnalysis, design: DesignResult | None, out_dir: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir.mkdir(parents=True, exist_ok=True)
    a = analysis
    loops = [lp.loop for lp in a.points[0].loops]

    fig, axes = plt.subplots(2, len(loops), figsize=(3.2 * len(loops), 6), sharex="col")
    for j, name in enumerate(loops):
        for p in a.points:
            lp = next(x for x in p.loops if x.loop == name)
            w = frequency_grid(lp.L.dt, 1e-2, 800)
            h = frequency_response(lp.L, w)
            axes[0, j].semilogx(w, 20 * np.log10(np.abs(h)), label=f"{p.point.speed_mps:g} m/s")
            axes[1, j].semilogx(w, np.degrees(np.unwrap(np.angle(h))))
        axes[0, j].axhline(0, color="k", lw=0.6)
        axes[1, j].axhline(-180, color="k", lw=0.6)
        axes[0, j].set_title(f"{name} (at {lp.broken_at})")
        axes[1, j].set_xlabel("rad/s")
    axes[0, 0].set_ylabel("|L| dB")
    axes[1, 0].set_ylabel("phase deg")
    axes[0, 0].legend(fontsize=7)
    fig.suptitle(f"{a.profile.name}: return ratios, loop broken at each signal, all others closed")
    fig.tight_layout()
    save_figure(fig, out_dir / "bode.png")
    plt.close(fig)

    closed = [name for name in loops if next(x for x in a.points[0].loops if x.loop == name).T is not None]
    fig, axes = plt.subplots(1, len(closed), figsize=(3.2 * len(closed), 3.2))
    for j, name in enumerate(closed):
        for p in a.points:
            lp = next(x for x in p.loops if x.loop == name)
            t = np.arange(0.0, STEP_WINDOW_S, lp.T.dt)
            r = ct.step_response(lp.T, t)
            axes[j].plot(r.time, np.asarray(r.outputs).ravel(), label=f"{p.point.speed_mps:g} m/s")
        axes[j].set_title(f"{name}: unit step")
        axes[j].set_xlabel("s")
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, out_dir / "steps.png")
    plt.close(fig)

    steps = [s.name for s in a.points[0].steps]
    fig, axes = plt.subplots(len(a.points), len(steps), figsize=(3.6 * len(steps), 2.6 * len(a.points)), squeeze=False)
    for i, p in enumerate(a.points):
        for j, s in enumerate(p.steps):
            ax = axes[i, j]
            ax.plot(s.t_s, s.linear, label="linear")
            ax.plot(s.t_s, s.nonlinear, "--", label="JSBSim")
            ax.set_title(f"{p.point.speed_mps:g} m/s, {s.name} step {s.size:.3g}: {100 * s.error:.1f} %", fontsize=9)
    axes[0, 0].legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, out_dir / "linear_vs_jsbsim.png")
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
