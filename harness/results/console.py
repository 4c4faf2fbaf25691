"""A summary as the console shows it: headline, closest pairs, agents, the aircraft, the twin, [expect]."""

import math

from harness.output.tables import cell, text_table
from harness.output.text import printable
from harness.results.summary import Summary, WorldResult


def _f(value, digits=3) -> str:
    return cell(value, f".{digits}f")


def _deg(rad, digits=1) -> str:
    return "-" if rad is None else f"{math.degrees(rad):.{digits}f}"


def _headline(w: WorldResult) -> str:
    return (f"min separation {_f(w.min_separation_m)} m   min margin {_f(w.min_margin_m)} m"
            f"   intrusions {w.intrusions}   all arrived {cell(w.all_arrived)}")


def render(summary: Summary, max_pairs: int = 10) -> str:
    s = summary
    out = [printable(f"{s.name}  [{s.mode}, law {s.law}, seed {s.seed}]")]
    if s.description:
        out.append(printable(s.description))
    if s.failure:
        f = s.failure
        out.append(printable(f"RUN FAILED: agent {f.agent} at t = {f.time_s:.3f} s: {f.cause}"))
    world = "the aircraft (6-DOF): " if s.mode == "twin" else ""
    out.append(world + _headline(s.world))
    t = s.time
    if t.ended_by == "all arrived":
        out.append(f"ended at {t.ended_s:.2f} s of {t.duration_s:g} s: every agent had arrived")
    if s.twin is not None:
        u = s.twin.unicycle
        out.append("the unicycle twin:     " + _headline(u))
        gap = s.twin.divergence.max_gap_m
        out.append(f"twin gap: the aircraft strayed up to {gap:.1f} m from their unicycle twins"
                   + (f" ({gap / s.scaling.length_scale_m:.2f} collision radii)" if s.scaling else ""))
    out += [printable(line) for line in _volumes(s)]
    out.append("")
    pairs = s.pairs[:max_pairs]
    out.append("closest pairs" + (f" ({max_pairs} of {len(s.pairs)})" if len(s.pairs) > max_pairs else ""))
    out += text_table(
        ["pair", "min dist m", "margin m", "t_CPA s", "intrusions"],
        [[" - ".join(p.pair), _f(p.min_distance_m), _f(p.min_margin_m), _f(p.time_of_closest_approach_s, 2), str(len(p.intrusions))] for p in pairs],
    )
    out.append("")
    header = ["agent", "arrived s", "path/route", "max |u| deg/s", "limited s", "reversals", "blocked s"]
    aircraft = s.agents and s.agents[0].inner is not None
    if aircraft:
        header += ["bank-limited", "max bank deg", "over limit s", "alt dev max m", "max load g"]
    rows = []
    for a in s.agents:
        row = [a.id, _f(a.arrival_time_s, 2), _f(a.path_ratio), _deg(a.max_turn_rate_rad_s), _f(a.turn_rate_limited_s, 2), str(a.turn_command_reversals), _f(a.blocked_s, 2)]
        if aircraft:
            i = a.inner
            over = sum(e.above_limit_s for e in i.bank_limit_exceedances)
            row += [f"{100 * i.bank_limited_fraction:.0f}%", f"{_deg(i.max_bank_rad)} ({_deg(i.bank_limit_rad, 0)})", _f(over, 2), _f(i.altitude_deviation_max_m, 1), _f(i.max_load_factor, 2)]
        rows.append(row)
    out += text_table(header, rows)
    if aircraft:
        out += _exceedances(s)
    checks = s.expect.checks
    if checks:
        out.append("")
        out.append("expect: " + ("PASS" if s.expect.passed else "FAIL") + (" (judged on the aircraft)" if s.mode == "twin" else ""))
        for c in checks:
            out.append(f"  {'ok  ' if c.passed else 'FAIL'} {c.name}: {_f(c.actual) if not isinstance(c.actual, str) else c.actual} (required {c.required})")
    return "\n".join(out)


def _volumes(s: Summary) -> list[str]:
    """One line per named volume checked: its size as checked, its margin, the pairs that entered
    (a unicycle run in paper units: the sizes in metres over the length scale, said once)."""
    volumes = s.volumes or ()
    scale = volumes[0].scale if volumes else None
    lines = []
    if scale is not None:
        lines.append(f"volumes in paper units, metres / L: L = {scale.length_scale_m:g} m, {scale.source}")
    unit = "" if scale is None else " paper units"
    for v in volumes:
        if scale is None:
            size = f"{v.horizontal_m:g} m x {v.vertical_m:g} m"
        else:
            L = scale.length_scale_m
            size = f"{v.horizontal_m * L:g} m x {v.vertical_m * L:g} m = {v.horizontal_m:.4g} x {v.vertical_m:.4g}"
        head = f"volume {v.name} ({size}): min margin {_f(v.min_margin_m)}{unit or ' m'}, "
        if not v.pairs:
            lines.append(head + "no pair entered")
            continue
        e = v.pairs[0]
        lines.append(head + f"{v.pairs_entered} pair{'s' if v.pairs_entered > 1 else ''} entered; deepest {' - '.join(e.pair)}: "
                     f"from {e.first_entry_s:.2f} s, {e.duration_s:.2f} s inside ({e.episodes} episode{'s' if e.episodes > 1 else ''}), "
                     f"penetration {e.worst_horizontal_penetration_m:.3g} horizontally, {e.worst_vertical_penetration_m:.3g} vertically{unit or ' m'}")
    return lines


def _exceedances(s: Summary) -> list[str]:
    """Every stretch an aircraft flew beyond its bank limit: the limit cuts the command, not the bank."""
    lines = []
    for a in s.agents:
        for e in a.inner.bank_limit_exceedances:
            lines.append(
                f"  {a.id}: {math.degrees(e.peak_bank_rad):.1f} deg against {math.degrees(a.inner.bank_limit_rad):g}, "
                f"{e.above_limit_s:.2f} s above it between {e.start_s:.2f} and {e.end_s:.2f} s"
            )
    if not lines:
        return []
    head = f"bank beyond the bank limit ({len(lines)} stretch{'es' if len(lines) > 1 else ''}; the autopilot limits the bank command, and the roll loop overshoots it):"
    shown = lines[:10] + ([f"  ... and {len(lines) - 10} more (summary.json: agents[].bank_limit_exceedances)"] if len(lines) > 10 else [])
    return ["", head, *shown]
