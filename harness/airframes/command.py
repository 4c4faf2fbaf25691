"""``harness aircraft new MODEL``: a profile for any JSBSim model, from where it trims to checked gains.

1. check the ``--set`` values (keys and schema, before any trim), find the model
   (``harness.airframes.models``) and scan level FULL trims over a speed range;
2. propose the envelope and the rest of the profile (``harness.airframes.propose``), the
   envelope from the speeds ``--set`` gives, with ``--set`` replacing any proposed value;
   a band the paper's speeds (0.8-1 cruise) scale out of is refused;
3. trim at the three design points, design the gains at cruise (``harness.gains.design``),
   judge them at all three (``harness.gains.analysis``), write the gains report;
4. write ``OUT/profiles/NAME.toml`` only if every check passes; otherwise say which
   failed and print the command that retries with changed targets.

Exit 0 when the profile is written, 1 when the gains fail their checks (or cannot be
designed to the targets), 2 on bad input, an unknown model or a speed that does not trim.
"""

import copy
import dataclasses
import math
import re
import shlex
import sys
import warnings
from pathlib import Path

from aircraft.jsbsim_fleet import SetupError
from aircraft.linear_model import linearize
from harness.airframes.arguments import DEFAULT_ALTITUDE_M, DEFAULT_SPEEDS
from harness.airframes.models import locate_model
from harness.airframes.profile_file import profile_of, render_profile, write_profile
from harness.airframes.propose import PAPER_SPEED_RATIO, PITCH_MAX_DEG, SPEEDS, NoUsableBand, layout, propose
from harness.airframes.trim_scan import TrimScan, scan_speeds, trim_at, trim_scan
from harness.config.overrides import apply_overrides, parse_key_path
from harness.config.profiles import Gains, Profile, load_profile_file
from harness.config.schema import ABSENT, NAME_DOC, NAME_PATTERN, ConfigError, Problem, build
from harness.config.search import ENV_VAR, PACKAGE_DIR, model_file
from harness.gains.analysis import LAW_SEPARATION, GainAnalysis, analyse, design_points
from harness.gains.design import DesignError, design_gains
from harness.gains.report import md_table, render, write_report
from harness.output.files import write_text_atomic
from harness.output.tables import cell, text_table

EXIT_OK, EXIT_FAILED = 0, 1
MAX_ALTITUDE_M = 30000.0  # sixdof.altitude_m's bound
MAX_SPEED_MPS = 2000.0
MAX_TRIMS = 2000
SETTABLE = ("description", "envelope", "limits", "design", "defaults")
RETRY_FACTOR = 0.7  # a suggested bandwidth is this fraction of the failing one (a separation, its inverse)


def _speeds(text: str, problems: list) -> tuple[float, ...]:
    try:
        lo, hi, step = (float(x) for x in text.split(":"))
        if not (0 < lo < hi <= MAX_SPEED_MPS and step > 0 and math.isfinite(step)):
            raise ValueError
        speeds = scan_speeds(lo, hi, step)
        if len(speeds) > MAX_TRIMS:
            raise ValueError
        return speeds
    except ValueError:
        problems.append(Problem("--speeds", text, f"LO:HI:STEP in m/s with 0 < LO < HI <= {MAX_SPEED_MPS:g}, STEP > 0 and at most {MAX_TRIMS} speeds"))
        return ()


def _grouped_failures(scan: TrimScan, rows) -> list:
    """Consecutive failures saying the same thing as one row (their speed range)."""
    out, run = [], []

    def flush():
        if run:
            speeds = f"{run[0].speed_mps:g}" if len(run) == 1 else f"{run[0].speed_mps:g}-{run[-1].speed_mps:g}"
            out.append((speeds, "fails", "-", "-", "-", "-", run[0].complaint))
            run.clear()

    for r in rows:
        if r.trimmed or (run and r.complaint != run[0].complaint):
            flush()
        if r.trimmed:
            out.append((f"{r.speed_mps:g}", "trims", cell(100 * r.throttle, ".0f"), cell(r.alpha_deg, ".2f"), cell(r.pitch_trim, ".3f"), cell(r.elevator_deg, ".2f"), ""))
        else:
            run.append(r)
    flush()
    return out


SCAN_HEADER = ("speed m/s", "level trim", "throttle %", "alpha deg", "pitch trim", "elevator deg", "JSBSim said")


def scan_table(scan: TrimScan, grouped: bool = True, pad: bool = True) -> tuple:
    rows = _grouped_failures(scan, scan.results) if grouped else [
        (f"{r.speed_mps:g}", "trims" if r.trimmed else "fails", cell(100 * r.throttle, ".0f"), cell(r.alpha_deg, ".2f"),
         cell(r.pitch_trim, ".3f"), cell(r.elevator_deg, ".2f"), r.complaint)
        for r in scan.results
    ]
    if pad:  # JSBSim's words read left to right: pad them so the table's right alignment keeps them left
        width = max(len(SCAN_HEADER[-1]), *(len(r[-1]) for r in rows))
        return SCAN_HEADER[:-1] + (SCAN_HEADER[-1].ljust(width),), [r[:-1] + (r[-1].ljust(width),) for r in rows]
    return SCAN_HEADER, rows


def _said(scan: TrimScan) -> str:
    return "; ".join(f"{row[0]} m/s: {row[6]}" for row in _grouped_failures(scan, scan.results))


def aircraft_new(model_name, out: Path, altitude_m, aircraft_path, name, speeds_text, sets, force=False, progress_of=lambda label: None) -> int:
    source = f"harness aircraft new {model_name}"
    name = name or model_name
    problems: list[Problem] = []
    if not re.fullmatch(NAME_PATTERN, name) or len(name) > 100:
        problems.append(Problem("--name", name, f"a profile name: {NAME_DOC}, at most 100 characters"))
    if not (isinstance(altitude_m, float) and 0 < altitude_m <= MAX_ALTITUDE_M):
        problems.append(Problem("--altitude", altitude_m, f"an altitude in m, > 0 and <= {MAX_ALTITUDE_M:g}"))
    speeds = _speeds(speeds_text, problems)
    if not re.fullmatch(NAME_PATTERN, model_name):
        problems.append(Problem("MODEL", model_name, f"a JSBSim model name: {NAME_DOC}"))
    for text in sets:
        try:
            head = parse_key_path(text.partition("=")[0].strip())[0]
        except ValueError:
            continue  # apply_overrides reports it below
        if head not in SETTABLE or text.startswith("defaults.altitude_m"):
            problems.append(Problem("--set", text, f"a proposed key under {', '.join(SETTABLE)} (the altitude is --altitude; the gains are designed)"))
    if problems:
        raise ConfigError(source, problems)
    given = _checked_sets(sets, name, model_name, altitude_m, source)  # before any trim: a typo costs no scan
    model, model_source, search_dirs = locate_model(model_name, aircraft_path, source)
    path = out / "profiles" / f"{name}.toml"
    if path.exists() and not force:
        raise ConfigError(source, [Problem("--name", name, f"a profile not yet written: {path} exists (--force replaces it)")])

    scan = trim_scan(model, altitude_m, speeds, progress_of(f"trim scan {model_name}"))
    print(f"{model_name} ({model_source}: {model_file(model)}): level FULL trim at {altitude_m:g} m, {len(speeds)} speeds")
    print("\n".join(text_table(*scan_table(scan))))
    if scan.band is None:
        raise ConfigError(source, [Problem(
            "--altitude", altitude_m,
            f"{model_name} does not trim level at any speed from {speeds[0]:g} to {speeds[-1]:g} m/s at {altitude_m:g} m; JSBSim said: {_said(scan)}. "
            "Try a lower --altitude or another --speeds range.", note=True,
        )])
    lowest, highest = scan.band
    gaps = scan.gaps()
    print(f"\ntrimmable band: {lowest:g}-{highest:g} m/s" + (f" (outside it, also trims at some speeds; fails at {', '.join(f'{g:g}' for g in gaps)} m/s)" if gaps else ""))

    kind = "bundled JSBSim model" if model_source == "bundled" else "JSBSim model on the aircraft search path"
    description = f"{model_name} ({kind}), proposed from its trim scan"
    try:
        proposal = propose(scan, name, model_source, description, given)
    except NoUsableBand as exc:
        key, value = next(((f"envelope.{k}", v) for k, v in given.items()), ("--altitude", altitude_m))
        retry = "Try other envelope speeds." if given else "Try another --altitude."
        raise ConfigError(source, [Problem(key, value, f"{model_name} at {altitude_m:g} m: {exc}. {retry}", note=True)], frozenset(given and [key])) from None
    table = copy.deepcopy(proposal.table)
    why = dict(proposal.why)
    problems = []
    overridden = apply_overrides(table, sets, problems)
    if problems:
        raise ConfigError(source, problems)
    _check_paper_speeds(table["envelope"], source, overridden)
    for key in overridden:
        if key.removeprefix("envelope.") in given:  # the proposal derived the rest of the band from it, and says so
            continue
        section, _, leaf = key.partition(".")
        proposed = proposal.table.get(section, {}).get(leaf, ABSENT) if leaf else proposal.table.get(section, ABSENT)
        was = f" (proposed {proposed!r}: {why[key]})" if key in why else ""
        why[key] = f"set by --set{was}"
    placeholder = Gains(**{f.name: 0.0 for f in dataclasses.fields(Gains)} | {"pitch_max_deg": PITCH_MAX_DEG})
    profile = profile_of(table, placeholder, f"{source} (the proposed profile, with --set)", model, overridden)
    for key, point in zip(("v_min_mps", "cruise_mps", "v_max_mps"), design_points(profile)):  # every speed the design and the checks fly must trim
        result, _ = trim_at(model, point.speed_mps, point.altitude_m)
        if not result.trimmed:
            raise ConfigError(source, [Problem(
                f"envelope.{key}", point.speed_mps,
                f"{model_name} does not trim level at this design point, {point.speed_mps:g} m/s at {point.altitude_m:g} m: {result.complaint}", note=True,
            )], overridden)
        why[f"envelope.{key}"] += f"; trims at {100 * result.throttle:.0f} % throttle, alpha {result.alpha_deg:.1f} deg"

    print("\nproposed profile:")
    rows = [(f"{section}.{k}", cell(v, "g"), why.get(f"{section}.{k}", "")) for section in ("envelope", "defaults", "limits", "design") for k, v in table[section].items()]
    widths = [max(len(r[c]) for r in rows) for c in range(2)]
    print("\n".join(f"  {key:<{widths[0]}}  {value:>{widths[1]}}  {source_of}" for key, value, source_of in rows))


    retry = _retry_command(model_name, out, altitude_m, aircraft_path, name, speeds_text, force)
    report_dir = out / "gains" / name
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # python-control's notes on discrete-time margins and unused signals
        try:
            cruise = design_points(profile)[1]
            design = design_gains(linearize(profile.jsbsim_model(), cruise), profile.design, PITCH_MAX_DEG)
        except DesignError as exc:
            print(f"\n{source}: the design cannot meet design.{exc.key} = {exc.value:g}: expected {exc.expected}; no profile written", file=sys.stderr)
            print(f"try: {retry} {_sets(sets, {f'design.{exc.key}': _retry_value(exc.key, exc.value)})}", file=sys.stderr)
            return EXIT_FAILED
        except (SetupError, ValueError) as exc:
            raise ConfigError(source, [Problem("MODEL", model_name, f"a model the gain design can linearize: {exc}", note=True)]) from None
        profile = dataclasses.replace(profile, gains=design.gains)
        try:
            analysis = analyse(profile, profile.autopilot_gains(), progress=progress_of(f"gains {name}"))
        except (SetupError, ValueError) as exc:
            raise ConfigError(source, [Problem("MODEL", model_name, f"a model the gain checks can fly: {exc}", note=True)]) from None
    print("\n" + render(analysis, design))
    report = write_report(analysis, design, report_dir)
    write_text_atomic(report_dir / "trim_scan.md", _scan_markdown(scan, model_name))
    print(f"report: {report} (trim table: {report_dir / 'trim_scan.md'})")
    if not analysis.passed:
        print(f"\n{source}: the designed gains fail their checks (above); no profile written", file=sys.stderr)
        tried = []
        for hint, change in _suggestions(analysis, table):
            if change in tried:  # two checks asking for the same change: one retry
                continue
            tried.append(change)
            print(f"  {hint}", file=sys.stderr)
            print(f"    try: {retry} {_sets(sets, change)}", file=sys.stderr)
        return EXIT_FAILED

    header = [
        f"{description}.",
        f"Proposed by `harness aircraft new {model_name}` from a level FULL trim scan at {altitude_m:g} m: trims from {lowest:g} to {highest:g} m/s",
        f"({speeds_text} m/s scanned; the table: ../gains/{name}/trim_scan.md). Each value says where it came from.",
    ]
    text = render_profile(table, design.gains, why, header, f"designed by `harness aircraft new {model_name}` from [design]")
    write_profile(path, text, table, design.gains)
    print(f"profile written to {path}")
    _say_where_runs_find(path, model, model_source, search_dirs, out)
    return EXIT_OK


def _checked_sets(sets, name: str, model_name: str, altitude_m: float, source: str) -> dict:
    """The ``--set`` values checked against the proposal's keys and the profile schema, before
    the scan (on a stand-in of the proposal: the scan-independent values as proposed, the
    unset envelope speeds where the set ones allow); returns the envelope speeds set, which the
    proposal derives the rest of the band from."""
    envelope = dict.fromkeys(SPEEDS, 50.0)
    table = layout(name, "", model_name, "bundled", envelope, 150.0, altitude_m)
    problems: list[Problem] = []
    overridden = apply_overrides(table, sets, problems)
    if problems:
        raise ConfigError(source, problems)
    env = table["envelope"]
    numbers = lambda v: isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
    given = {k: env[k] for k in SPEEDS if f"envelope.{k}" in overridden}
    if numbers(given.get("v_min_mps")) and numbers(given.get("v_max_mps")) and given["v_min_mps"] > given["v_max_mps"]:
        raise ConfigError(source, [Problem("envelope.v_min_mps", given["v_min_mps"], f"a number <= envelope.v_max_mps = {given['v_max_mps']:g} (m/s)")], overridden)
    set_speeds = [v for v in given.values() if numbers(v)]
    lo, hi = (min(set_speeds), max(set_speeds)) if set_speeds else (50.0, 50.0)
    for key, stand_in in zip(SPEEDS, (lo, lo, hi)):  # unset: never the cause of a cross-check's complaint
        if key not in given:
            env[key] = stand_in
    placeholder = Gains(**{f.name: 1.0 for f in dataclasses.fields(Gains)} | {"pitch_max_deg": PITCH_MAX_DEG})
    build(Profile, dict(table, gains=dataclasses.asdict(placeholder)), "", problems)
    if problems:
        raise ConfigError(source, problems, overridden)
    min_agl_m = table["limits"]["min_agl_m"]
    if not altitude_m > min_agl_m:  # the ground is at sea level: JSBSim's default terrain
        raise ConfigError(source, [Problem(
            "--altitude", altitude_m,
            f"an altitude in m above limits.min_agl_m = {min_agl_m:g} m: lower, the profile's aircraft start inside the height "
            "that counts as ground impact, and every run fails at its first step",
        )], overridden)
    if "cruise_mps" in given and "v_min_mps" in given:
        _check_paper_speeds(env, source, overridden, v_max_known="v_max_mps" in given)
    return {k: float(v) for k, v in given.items()}


def _check_paper_speeds(envelope: dict, source: str, overridden, v_max_known: bool = True) -> None:
    """Refuse a band whose v_min lies above 0.8 cruise: scenarios in paper units fly it."""
    cruise, v_min = envelope["cruise_mps"], envelope["v_min_mps"]
    if PAPER_SPEED_RATIO * cruise >= v_min - 1e-9:  # 1e-9: 0.8 x a 0.5 m/s multiple rounds in the last bit
        return
    key = next((k for k in ("envelope.cruise_mps", "envelope.v_min_mps") if k in overridden), "envelope.cruise_mps")
    raise ConfigError(source, [Problem(
        key, envelope[key.removeprefix("envelope.")],
        f"{PAPER_SPEED_RATIO:g} x envelope.cruise_mps = {PAPER_SPEED_RATIO * cruise:g} m/s lies below envelope.v_min_mps = {v_min:g} m/s. "
        f"A scenario in the paper's units flies its speeds scaled by cruise (the paper's Vmax = 1 becomes cruise, its Vmin = "
        f"{PAPER_SPEED_RATIO:g} becomes {PAPER_SPEED_RATIO:g} cruise), and the autopilot may not be asked for less than v_min: "
        f"a cruise_mps of at least v_min_mps / {PAPER_SPEED_RATIO:g} = {v_min / PAPER_SPEED_RATIO:g} m/s"
        + (f" (and at most envelope.v_max_mps = {envelope['v_max_mps']:g})" if v_max_known else "") + ", or a lower v_min_mps",
        note=True,
    )], frozenset(overridden))


def _say_where_runs_find(path: Path, model, model_source: str, search_dirs, out: Path) -> None:
    """How runs find the written profile and its model: read back as a run reads it."""
    flown = load_profile_file(path, search_dirs).jsbsim_model()
    if model_file(flown).resolve() != model_file(model).resolve():  # OUT's own models/ come first for its profiles
        print(f"note: the written profile flies {model_file(flown)}, found before the scanned {model_file(model)}")
    print(f'scenarios in {out} fly it as aircraft = "{path.stem}", others with --aircraft-path {out} (or {out} on ${ENV_VAR}); '
          f"`harness gains {path.stem} --aircraft-path {out}` judges it again")
    home = model.aircraft_path.parent.parent.resolve()  # the search directory D of D/models/aircraft/
    if model_source == "path" and home not in (PACKAGE_DIR, out.resolve()):
        print(f"its model is {model_file(model)}: keep {home} on --aircraft-path or ${ENV_VAR} too")


def _scan_markdown(scan: TrimScan, model_name: str) -> str:
    band = scan.band
    head = f"# Level FULL trim of {model_name} at {scan.altitude_m:g} m\n\nTrimmable band: {band[0]:g}-{band[1]:g} m/s. Wingspan {scan.wingspan_m:.2f} m.\n\n"
    return head + "\n".join(md_table(*scan_table(scan, grouped=False, pad=False)).split("\n")) + "\n"


def _retry_value(key: str, value: float) -> float:
    return float(f"{(value / RETRY_FACTOR if key.endswith('separation') else value * RETRY_FACTOR):.3g}")


def _suggestions(analysis: GainAnalysis, table: dict) -> list[tuple[str, dict]]:
    """(what to try, {key: value}) for each kind of failed check, from the targets that act on it."""
    design, out, seen = table["design"], [], set()
    loop_key = {
        "roll": "roll_bandwidth_rad_s", "turn rate": "turn_separation", "pitch": "pitch_bandwidth_rad_s",
        "altitude": "altitude_separation", "airspeed": "airspeed_bandwidth_rad_s", "yaw damper": "dutch_roll_damping",
    }
    for p in analysis.points:
        at = f"{p.point.speed_mps:g} m/s"
        for lp in p.loops:
            key = loop_key[lp.loop]
            if not lp.passed and key not in seen:
                seen.add(key)
                slower = "raise" if key.endswith("separation") else "lower"
                out.append((f"{lp.loop} loop margins fail at {at}: {slower} design.{key}", {f"design.{key}": _retry_value(key, design[key])}))
        if not p.law.passed and "law" not in seen:
            seen.add("law")
            # the law's bandwidth scales as 1 / radius (K V / r, 2 V / Ra): the radius that brings the ratio to LAW_SEPARATION
            radius = math.ceil(table["defaults"]["collision_radius_m"] * LAW_SEPARATION / p.law.ratio / 5.0) * 5.0
            out.append((
                f"turn-rate loop only {p.law.ratio:.2f}x the law's bandwidth at {at} (need {LAW_SEPARATION:g}x): a larger collision radius slows the law",
                {"defaults.collision_radius_m": radius},
            ))
        if not p.stable and "stable" not in seen:
            seen.add("stable")
            out.append((f"closed loop unstable at {at}: slower roll and pitch loops", {
                "design.roll_bandwidth_rad_s": _retry_value("roll_bandwidth_rad_s", design["roll_bandwidth_rad_s"]),
                "design.pitch_bandwidth_rad_s": _retry_value("pitch_bandwidth_rad_s", design["pitch_bandwidth_rad_s"]),
            }))
        env = table["envelope"]
        edge = "v_min_mps" if p.point.speed_mps == env["v_min_mps"] else "v_max_mps" if p.point.speed_mps == env["v_max_mps"] else None
        for s in p.steps:
            if s.passed or (s.name, "steps") in seen:
                continue
            seen.add((s.name, "steps"))
            failing_at = [q.point.speed_mps for q in analysis.points if not next(x for x in q.steps if x.name == s.name).passed]
            if edge and len(failing_at) == 1:
                inward = env[edge] + 0.25 * (env["cruise_mps"] - env[edge])  # a quarter of the way to cruise
                out.append((
                    f"{s.name} step: JSBSim departs from the linear model at {at}, the band's edge only: a narrower band",
                    {f"envelope.{edge}": float(f"{inward:.3g}")},
                ))
            else:
                out.append((
                    f"{s.name} step: JSBSim departs from the linear model at {', '.join(f'{v:g}' for v in failing_at)} m/s: this model has a "
                    "nonlinearity its linearization lacks (an actuator's hysteresis or rate limit, its own flight control system) that "
                    "no design target removes; the linear margins above cannot be trusted for it. Slower loops may bring it within the bound",
                    {"design.roll_bandwidth_rad_s": _retry_value("roll_bandwidth_rad_s", design["roll_bandwidth_rad_s"])}
                    if s.name == "turn rate" else {"design.airspeed_bandwidth_rad_s": _retry_value("airspeed_bandwidth_rad_s", design["airspeed_bandwidth_rad_s"])}
                    if s.name == "airspeed" else {"design.altitude_separation": _retry_value("altitude_separation", design["altitude_separation"])},
                ))
    return out


def _sets(sets, change: dict) -> str:
    kept = [s for s in sets if s.partition("=")[0].strip() not in change]
    return " ".join(shlex.quote(f"--set={s}") for s in kept + [f"{k}={v!r}" for k, v in change.items()])


def _retry_command(model_name, out, altitude_m, aircraft_path, name, speeds_text, force) -> str:
    words = ["harness", "aircraft", "new", model_name, "--out", str(out)]
    if altitude_m != DEFAULT_ALTITUDE_M:
        words += ["--altitude", f"{altitude_m:g}"]
    for d in aircraft_path:
        words += ["--aircraft-path", str(d)]
    if name != model_name:
        words += ["--name", name]
    if speeds_text != DEFAULT_SPEEDS:
        words += ["--speeds", speeds_text]
    return shlex.join(words)
