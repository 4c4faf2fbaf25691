"""Command line: ``harness run``, ``check``, ``view``, ``snapshot``, ``bench``, ``gains``, ``sweep``, ``baseline``, ``reference``.

Exit status: 0 when the run completed and its [expect] holds, 1 when it does
not (or the run failed), 2 on bad input (with a message, never a traceback).
"""

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from harness.scenario import load_scenario
from harness.simulation import MODES, WORLD_MODES
from harness.schema import ABSENT, ConfigError, Problem

EXIT_OK, EXIT_EXPECT_FAILED, EXIT_BAD_INPUT = 0, 1, 2
EXIT_SKIPPED = 3  # snapshot: no Vulkan renderer on this machine


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # argparse's own exit status is 2 as well; keep its usage line
        self.print_usage(sys.stderr)
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message}\n")


def _progress_printer(label: str):
    if not sys.stderr.isatty():
        return None
    start = time.monotonic()

    def show(fraction: float):
        elapsed = time.monotonic() - start
        sys.stderr.write(f"\r{label}: {fraction:6.1%}  {elapsed:6.1f} s")
        sys.stderr.flush()
        if fraction >= 1.0:
            sys.stderr.write("\n")

    return show


def _terminate(signum, frame):
    # SIGTERM unwinds like SIGINT does, so recordings are closed, not truncated
    raise SystemExit(128 + signum)


def _interrupted_status(exc) -> int:
    """Exit status of a run stopped by SIGTERM (128 + 15) or SIGINT (130)."""
    return exc.code if isinstance(exc, SystemExit) and isinstance(exc.code, int) else 130


def cmd_run(args) -> int:
    from harness.run import run_scenario
    from harness.files import write_json_atomic
    from harness.summary import render

    scenario = load_scenario(args.scenario, args.set)
    started = time.monotonic()
    progress = _progress_printer(scenario.name)
    out_dir = Path(args.out) / scenario.name
    record_dir = None if args.no_record else out_dir
    signal.signal(signal.SIGTERM, _terminate)
    try:
        summary = run_scenario(scenario, args.mode, str(args.scenario), args.set, progress=progress, record_dir=record_dir, record_rate_hz=args.record_rate)
    except (KeyboardInterrupt, SystemExit) as exc:
        kept = f"; {out_dir / 'recording.interrupted.rrd'} is closed and complete up to the interruption" if record_dir else ""
        print(f"\nharness: interrupted; no summary written{kept}", file=sys.stderr)
        return _interrupted_status(exc)
    if progress is not None:
        progress(1.0)
    write_json_atomic(out_dir / "summary.json", summary)
    print(render(summary))
    wrote = "summary.json" + (" and recording.rrd" if record_dir else "")
    print(f"\nwrote {out_dir}/{wrote}  ({time.monotonic() - started:.1f} s wall)")
    return EXIT_OK if summary["expect"]["passed"] else EXIT_EXPECT_FAILED


def _recording_of(run_dir: str) -> Path:
    path = Path(run_dir)
    path = path / "recording.rrd" if path.is_dir() else path
    if not path.is_file():
        raise ConfigError(run_dir, [Problem("", ABSENT, "no recording.rrd here: run `harness run SCENARIO` first (without --no-record)")])
    return path


def _rerun_binary() -> str:
    exe = Path(sys.executable).with_name("rerun")
    return str(exe) if exe.exists() else "rerun"


def cmd_view(args) -> int:
    recording = _recording_of(args.run)
    return subprocess.call([_rerun_binary(), str(recording)], env=dict(os.environ, RERUN_ANALYTICS="0"))


def cmd_snapshot(args) -> int:
    """A PNG of the recording at its end (or at --time) through the headless viewer."""
    from harness.recording import snapshot_blueprint, static_scene

    recording = _recording_of(args.run)
    out = Path(args.output) if args.output else recording.with_name("snapshot.png")
    with tempfile.TemporaryDirectory() as tmp:
        source = Path(tmp) / "scene.rrd"
        look_at, extent = static_scene(recording, source, args.time)
        blueprint = Path(tmp) / "snapshot.rbl"
        snapshot_blueprint(blueprint, look_at, extent)
        shot = subprocess.run(
            [_rerun_binary(), "--headless", "--renderer", "vulkan", "--screenshot-to", str(out), "--window-size", args.size, str(source), str(blueprint)],
            capture_output=True, text=True, env=dict(os.environ, RERUN_ANALYTICS="0"), timeout=300,
        )
    if shot.returncode != 0 or not out.exists():
        print(
            "harness: the headless viewer could not render (it needs Vulkan: `apt-get install mesa-vulkan-drivers libvulkan1`)\n"
            + "\n".join(shot.stderr.strip().splitlines()[-3:]),
            file=sys.stderr,
        )
        return EXIT_SKIPPED
    print(f"wrote {out}")
    return EXIT_OK


def cmd_check(args) -> int:
    scenario = load_scenario(args.scenario, args.set)
    print(f"{args.scenario}: ok ({len(scenario.agents)} agents, {scenario.simulation.duration_s:g} s, law {scenario.law.kind})")
    return EXIT_OK


def cmd_reference(args) -> int:
    from harness.reference import scenario_reference

    print(scenario_reference())
    return EXIT_OK


def cmd_bench(args) -> int:
    from harness.bench import bench_6dof, bench_record, bench_sweep

    duration = {} if args.duration is None else {"duration_s": args.duration}  # else each benchmark's own
    if args.what == "record":
        bench_record(aircraft=args.aircraft, repeats=args.repeats, **duration)
    elif args.what == "sweep":
        bench_sweep(runs=args.runs, workers=args.workers)
    else:
        bench_6dof(sizes=args.sizes, aircraft=args.aircraft, repeats=args.repeats, **duration)
    return EXIT_OK


def cmd_gains(args) -> int:
    import dataclasses
    import warnings

    from aircraft.linear_model import linearize
    from harness.gain_analysis import analyse, design_points
    from harness.gain_design import DesignError, design_gains
    from harness.gain_report import render, write_report
    from harness.profiles import PROFILE_DIR, Gains, available_profiles, load_profile, write_gains

    if args.aircraft not in available_profiles():
        raise ConfigError("harness gains", [Problem("AIRCRAFT", args.aircraft, f"one of {', '.join(available_profiles())}")])
    profile = load_profile(args.aircraft)
    overrides = {}
    names = {f.name for f in dataclasses.fields(Gains)}
    for item in args.set or []:
        key, sep, value = item.partition("=")
        try:
            if not sep or key not in names:
                raise ValueError
            overrides[key] = float(value)
        except ValueError:
            raise ConfigError("--set", [Problem(key, value if sep else ABSENT, f"NAME=NUMBER with NAME one of {', '.join(sorted(names))}")]) from None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # python-control's notes on discrete-time margins and unused signals
        cruise = design_points(profile)[1]
        try:
            design = design_gains(linearize(profile.jsbsim_model(), cruise), profile.design, profile.gains.pitch_max_deg)
        except DesignError as exc:
            raise ConfigError(str(PROFILE_DIR / f"{profile.name}.toml"), [Problem(f"design.{exc.key}", exc.value, exc.expected)]) from None
        gains = design.gains if args.write else dataclasses.replace(profile.gains, **overrides)
        if args.write and overrides:
            gains = dataclasses.replace(gains, **overrides)
        analysis = analyse(profile, profile.autopilot_gains(gains), progress=_progress_printer(f"gains {profile.name}"))
    analysis = dataclasses.replace(analysis, profile=dataclasses.replace(profile, gains=gains))  # the report shows what was judged
    print(render(analysis, design))
    out = write_report(analysis, design, Path(args.out) / profile.name)
    print(f"report: {out}")
    if args.write:
        if not analysis.passed:
            print(f"harness gains: the designed gains fail their checks; {PROFILE_DIR / (profile.name + '.toml')} left unchanged", file=sys.stderr)
            return EXIT_EXPECT_FAILED
        path = PROFILE_DIR / f"{profile.name}.toml"
        write_gains(path, gains, f"designed by `harness gains {profile.name} --write` from [design]")
        print(f"gains written to {path}")
    return EXIT_OK if analysis.passed else EXIT_EXPECT_FAILED


def _campaign_progress(label: str):
    """``show(done, total, failed)``: a live line on a terminal, a line per tenth otherwise."""
    start = time.monotonic()
    tty = sys.stderr.isatty()
    last = [-1]

    def show(done: int, total: int, failed: int):
        elapsed = time.monotonic() - start
        tenth = (10 * done) // max(total, 1)
        if not tty and tenth == last[0] and done < total:
            return
        last[0] = tenth
        text = f"{label}: {done}/{total} runs ({failed} not completed)  {elapsed:6.1f} s"
        sys.stderr.write(("\r" + text) if tty else text + "\n")
        if tty and done >= total:
            sys.stderr.write("\n")
        sys.stderr.flush()

    return show


def cmd_sweep(args) -> int:
    from harness.campaign_stats import aggregate
    from harness.sweep import CampaignAborted, DaskExecutor, LocalExecutor, load_campaign, run_campaign
    from harness.sweep_report import table, write_plots, write_report, write_tables

    campaign = load_campaign(args.file)
    if args.workers < 1:
        raise ConfigError("--workers", [Problem("", args.workers, "a number of processes >= 1")])
    executor = DaskExecutor(args.scheduler) if args.scheduler else LocalExecutor(args.workers)
    out_dir = Path(args.out) / campaign.name
    signal.signal(signal.SIGTERM, _terminate)
    try:
        rows, ran = run_campaign(campaign, out_dir, executor, progress=_campaign_progress(f"sweep {campaign.name}"))
    except (KeyboardInterrupt, SystemExit, CampaignAborted) as exc:
        done = len(list((out_dir / "runs").glob("*.json")))
        why = f"stopped: {exc}" if isinstance(exc, CampaignAborted) else "interrupted"
        print(f"\nharness sweep: {why}; {done} finished runs are kept in {out_dir / 'runs'}: run the same command to resume", file=sys.stderr)
        if isinstance(exc, CampaignAborted):
            return EXIT_EXPECT_FAILED
        return _interrupted_status(exc)
    points = aggregate(rows, campaign.keys)
    write_tables(campaign, rows, points, out_dir)
    plots = write_plots(campaign, rows, points, out_dir)
    write_report(campaign, rows, points, out_dir, plots)
    print(f"sweep {campaign.name}: {len(rows)} runs ({ran} run now, {len(rows) - ran} from a previous pass), mode {campaign.mode}")
    print(table(campaign, points))
    bad = [r for r in rows if r["status"] != "completed"]
    for r in bad[:10]:
        print(f"  run {r['index']} {r['status']}: {r['error']}")
    if len(bad) > 10:
        print(f"  ... and {len(bad) - 10} more (results.csv)")
    print(f"wrote {out_dir / 'results.csv'}, aggregate.csv, report.md" + (f", {len(plots)} plot(s)" if plots else ""))
    return EXIT_OK if not bad else EXIT_EXPECT_FAILED


def cmd_baseline(args) -> int:
    from harness.baseline import MODES, compare, diff_table, fly_all, read_baselines, shipped_scenarios, write_baselines
    from harness.sweep import LocalExecutor

    scenarios = shipped_scenarios()
    if args.scenario:
        known = {p.stem: p for p in scenarios}
        unknown = [n for n in args.scenario if n not in known]
        if unknown:
            raise ConfigError("--scenario", [Problem("", n, f"one of {', '.join(known)}") for n in unknown])
        scenarios = [known[n] for n in args.scenario]
    modes = args.mode or list(MODES)
    if args.action == "update" and args.set:
        raise ConfigError("--set", [Problem("", " ".join(args.set), "no overrides for update: a baseline records the shipped scenarios as they are")])
    measured = fly_all(LocalExecutor(args.workers), scenarios, modes, args.set or (), progress=_campaign_progress(f"baseline {args.action}"))
    if args.action == "update":
        for path in write_baselines(measured):
            print(f"wrote {path}")
        return EXIT_OK
    baselines = {name: {m: v for m, v in modes_.items() if m in modes} for name, modes_ in read_baselines().items() if name in {p.stem for p in scenarios}}
    verdicts = compare(baselines, measured)
    print(diff_table(verdicts))
    failed = [v for v in verdicts if not v.ok]
    print(f"baseline check: {len(verdicts) - len(failed)} of {len(verdicts)} hold" + (f"; {len(failed)} FAIL" if failed else ""))
    return EXIT_OK if not failed else EXIT_EXPECT_FAILED


def make_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="harness", description="Validation harness for the Roelofsen-Martinoli-Gillet deconfliction law.")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    def scenario_args(p):
        p.add_argument("scenario", help="scenario file (.toml)")
        p.add_argument(
            "--set",
            action="append",
            default=[],
            metavar="KEY=VALUE",
            help="override a scenario key by its path in the file, e.g. law.K_per_s=0.8 or agents[1].v_min_mps=1.0 (repeatable)",
        )

    run = sub.add_parser("run", help="fly a scenario and write OUT/<name>/summary.json")
    scenario_args(run)
    run.add_argument("--mode", choices=MODES, default="unicycle", help="unicycle (the paper's model), 6dof (JSBSim aircraft) or twin (both, compared); default unicycle")
    run.add_argument("--out", default="runs", help="output directory (default: runs)")
    run.add_argument("--no-record", action="store_true", help="do not write OUT/<name>/recording.rrd")
    run.add_argument(
        "--record-rate", type=int, metavar="HZ", help="recorded samples per second (default: the law rate, 20 Hz; the tick rate, 120 Hz, is full rate)"
    )
    run.set_defaults(func=cmd_run)

    view = sub.add_parser("view", help="open a run's recording in the Rerun viewer")
    view.add_argument("run", help="run directory (runs/<name>) or .rrd file")
    view.set_defaults(func=cmd_view)

    snap = sub.add_parser("snapshot", help="write a PNG of a run's recording through the headless viewer")
    snap.add_argument("run", help="run directory (runs/<name>) or .rrd file")
    snap.add_argument("--time", type=float, metavar="T", help="show the recording up to T seconds of sim_time (default: its end)")
    snap.add_argument("--output", "-o", metavar="PNG", help="default: RUN/snapshot.png")
    snap.add_argument("--size", default="1600x900", help="window size (default 1600x900)")
    snap.set_defaults(func=cmd_snapshot)

    check = sub.add_parser("check", help="validate a scenario file without running it")
    scenario_args(check)
    check.set_defaults(func=cmd_check)

    bench = sub.add_parser("bench", help="performance benchmarks (wall time)")
    bench.add_argument(
        "what", choices=("6dof", "record", "sweep"),
        help="6dof: bare JSBSim stepping against the full harness; record: the cost of recording; sweep: parallel speed-up of a 6-DOF campaign",
    )
    bench.add_argument("--runs", type=int, default=8, help="sweep: runs in the campaign (default 8)")
    bench.add_argument("--workers", type=int, default=2, help="sweep: processes to compare against one (default 2)")
    bench.add_argument("--sizes", type=int, nargs="+", default=[1, 10, 50], metavar="N", help="fleet sizes (default 1 10 50)")
    bench.add_argument("--aircraft", default="aerosonde", help="aircraft profile (default aerosonde)")
    bench.add_argument("--duration", type=float, metavar="S", help="simulated seconds per run (default 30; record: 300)")
    bench.add_argument("--repeats", type=int, default=3, help="best of this many runs (default 3)")
    bench.set_defaults(func=cmd_bench)

    gains = sub.add_parser("gains", help="linearize an aircraft, check (or design) its inner-loop gains, write a report")
    gains.add_argument("aircraft", metavar="AIRCRAFT", help="aircraft profile name (aircraft/profiles/NAME.toml)")
    gains.add_argument("--write", action="store_true", help="design the gains from the profile's [design] targets and, if they pass, store them in the profile")
    gains.add_argument("--set", action="append", metavar="NAME=VALUE", help="try a changed gain (repeatable), e.g. --set roll_kp=0.3")
    gains.add_argument("--out", default="runs/gains", help="report directory (default runs/gains; the report goes in OUT/AIRCRAFT/)")
    gains.set_defaults(func=cmd_gains)

    sweep = sub.add_parser("sweep", help="run a campaign (grid or random design x seeds) and tabulate it")
    sweep.add_argument("file", metavar="FILE", help="sweep file (scenarios/sweeps/*.toml)")
    sweep.add_argument("--workers", type=int, default=os.cpu_count() or 1, help="local processes (default: one per core)")
    sweep.add_argument("--scheduler", metavar="ADDRESS", help="run on this Dask distributed scheduler instead, e.g. tcp://10.0.0.1:8786")
    sweep.add_argument("--out", default="runs", help="output directory (default runs/; the campaign goes in OUT/<name>/)")
    sweep.set_defaults(func=cmd_sweep)

    base = sub.add_parser("baseline", help="record (update) or check the separation margins of every shipped scenario")
    base.add_argument("action", choices=("update", "check"))
    base.add_argument("--mode", action="append", choices=WORLD_MODES, help="only this mode (repeatable; default both)")
    base.add_argument("--scenario", action="append", metavar="NAME", help="only this shipped scenario (repeatable)")
    base.add_argument("--set", action="append", metavar="KEY=VALUE", help="check: fly every scenario with this override, e.g. law.Ra_m=2")
    base.add_argument("--workers", type=int, default=os.cpu_count() or 1, help="local processes (default: one per core)")
    base.set_defaults(func=cmd_baseline)

    ref = sub.add_parser("reference", help="print the scenario file reference (Markdown)")
    ref.set_defaults(func=cmd_reference)
    return parser


def main(argv=None) -> int:
    args = make_parser().parse_args(argv)
    try:
        return args.func(args)
    except ConfigError as exc:
        print(exc.render(), file=sys.stderr)
        return EXIT_BAD_INPUT
    except OSError as exc:  # e.g. an output directory that cannot be written
        print(f"harness: {exc.filename or ''}: {exc.strerror or exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("\nharness: interrupted; nothing partial was written", file=sys.stderr)
        return 130
