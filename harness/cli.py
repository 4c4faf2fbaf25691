"""The command line: ``harness run``, ``check``, ``view``, ``snapshot``, ``bench``, ``gains``,
``sweep``, ``baseline``, ``aircraft``, ``reference``, ``plot``, ``figure``, ``falsify``.

Exit status: 0 when the run completed and its [expect] holds, 1 when it does
not (or the run failed), 2 on bad input (with a message, never a traceback),
3 when this machine lacks what the command needs (a display, Vulkan),
130 / 143 when interrupted by SIGINT / SIGTERM.
"""

import argparse
import os
import signal
import sys
import time
from pathlib import Path

from harness.airframes.arguments import add_parser as add_aircraft_parser
from harness.campaigns import baseline
from harness.campaigns.resume import resumable
from harness.config.schema import ABSENT, ConfigError, Problem
from harness.output.interrupts import (
    EXIT_BAD_INPUT,
    EXIT_FAILED,
    EXIT_OK,
    EXIT_UNAVAILABLE,
    Interrupted,
    interrupts,
)
from harness.output.progress import campaign_progress, progress_printer
from harness.output.text import printable
from harness.sim.setup import MODES


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # argparse's own exit status is 2 as well; keep its usage line
        self.print_usage(sys.stderr)
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message}\n")


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("deconfliction-harness")
    except PackageNotFoundError:  # run from a source tree without installing
        return "unknown (not installed)"




def cmd_run(args) -> int:
    from harness.config.scenario import load_scenario
    from harness.config.search import extra_dirs
    from harness.flight import check_step, fly, record_every_ticks
    from harness.output.files import RunFolder, write_json_atomic
    from harness.results.console import render
    from harness.results.convergence import render_step_check
    from harness.results.timeseries import FILE_NAME, ParquetSink
    from harness.sim.setup import prepare_run

    scenario = load_scenario(args.scenario, args.set, extra_dirs(args.aircraft_path))
    setup = prepare_run(scenario, args.mode, str(args.scenario), args.set)
    _note_unflown_overrides(scenario, args.mode)
    record = not args.no_record
    if record:
        record_every_ticks(setup, args.record_rate)  # a bad rate is bad input, before anything is written
    started = time.monotonic()
    folder = RunFolder(Path(args.out), scenario.name)
    progress = progress_printer(scenario.name)
    with interrupts():  # the cleanup below runs with further signals ignored
        try:
            series = ParquetSink(folder.staging / FILE_NAME, setup)
            summary = fly(setup, progress=progress, record_dir=folder.staging if record else None, record_rate_hz=args.record_rate, series=series)
            step = check_step(setup, summary, progress_printer(f"{scenario.name} at twice the rates")) if args.check_step else None
            write_json_atomic(folder.staging / "summary.json", summary.to_json())
            if step is not None:
                write_json_atomic(folder.staging / "step_check.json", step.to_json())
            folder.commit()
        except Interrupted as exc:
            return _interrupted_run(folder, exc)
        except BaseException:
            folder.abandon({"recording.error.rrd": "recording.error.rrd"})
            raise
    print(render(summary))
    if step is not None:
        print("\n" + render_step_check(step))
    wrote = "summary.json, timeseries.parquet" + (" and recording.rrd" if record else "") + (" and step_check.json" if step else "")
    print(f"\nwrote {printable(folder.target)}/{wrote}  ({time.monotonic() - started:.1f} s wall)")
    passed = summary.expect.passed and (step is None or step.converged)
    return EXIT_OK if passed else EXIT_FAILED


def _interrupted_run(folder, exc: Interrupted) -> int:
    if folder.committed:  # the signal came after the run's files were in place
        print(f"\nharness: interrupted after the run finished; {printable(folder.target)} holds its summary", file=sys.stderr)
        return exc.status
    kept = folder.abandon({"recording.interrupted.rrd": "recording.interrupted.rrd"})
    note = f"; {printable(kept[0])} is closed and complete up to the interruption" if kept else ""
    print(f"\nharness: interrupted; no summary written, {printable(folder.target)} is as it was{note}", file=sys.stderr)
    return exc.status


def _note_unflown_overrides(scenario, mode: str) -> None:
    """Profile overrides are applied or refused, never ignored: a mode that flies no aircraft says so."""
    from harness.config.fleet import unflown_overrides_note

    note = unflown_overrides_note(scenario, mode)
    if note:
        print(printable(f"harness: {note}"), file=sys.stderr)


def cmd_check(args) -> int:
    from harness.config.fleet import describe_fleet
    from harness.config.scenario import load_scenario
    from harness.config.search import extra_dirs
    from harness.sim.setup import prepare_run

    scenario = load_scenario(args.scenario, args.set, extra_dirs(args.aircraft_path))
    setup = prepare_run(scenario, args.mode, str(args.scenario), args.set)
    flown = setup.flown
    how = "" if args.mode == "unicycle" else f"; flown for {flown.simulation.duration_s:g} s by {', '.join(sorted(set(setup.agents.aircraft)))}"
    print(printable(f"{args.scenario}: ok for {args.mode} ({len(scenario.agents)} agents, {scenario.simulation.duration_s:g} s, law {scenario.law.kind}{how})"))
    for line in describe_fleet(scenario) if args.mode != "unicycle" else ():  # where each type's profile and model came from
        print(printable(f"  {line}"))
    _note_unflown_overrides(scenario, args.mode)
    return EXIT_OK


def cmd_reference(args) -> int:
    from harness.config.reference import (
        law_command,
        profile_reference,
        scenario_reference,
        sweep_reference,
    )

    if args.law is not None or args.what == "laws":
        return law_command(args.law or "")
    print({"scenario": scenario_reference, "sweep": sweep_reference, "profile": profile_reference}[args.what]())
    return EXIT_OK


def _recording_of(run_dir: str) -> Path:
    path = Path(run_dir)
    path = path / "recording.rrd" if path.is_dir() else path
    if not path.is_file():
        raise ConfigError(run_dir, [Problem("", ABSENT, "no recording.rrd here: run `harness run SCENARIO` first (without --no-record)")])
    return path


def _rerun_binary() -> str:
    exe = Path(sys.executable).with_name("rerun")
    return str(exe) if exe.exists() else "rerun"


def _has_display() -> bool:
    return sys.platform in ("darwin", "win32") or bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def cmd_view(args) -> int:
    import subprocess

    recording = _recording_of(args.run)
    env = dict(os.environ, RERUN_ANALYTICS="0")
    if args.web:
        print(f"serving {printable(recording)} to a browser at http://127.0.0.1:{args.port} (listening on 127.0.0.1 only); Ctrl-C stops", file=sys.stderr)
        cmd = [_rerun_binary(), "--web-viewer", "--bind", "127.0.0.1", "--web-viewer-port", str(args.port), str(recording)]
        return _viewer_status(subprocess.call(cmd, env=env))
    if not _has_display():
        print(
            "harness view: no display here (neither DISPLAY nor WAYLAND_DISPLAY is set), so the native viewer cannot open.\n"
            f"  In a browser instead: harness view {printable(args.run)} --web   (then open http://127.0.0.1:{args.port}, via an SSH tunnel if remote)\n"
            f"  Or copy {printable(recording)} to a machine with a display and run `rerun` there.",
            file=sys.stderr,
        )
        return EXIT_UNAVAILABLE
    return _viewer_status(subprocess.call([_rerun_binary(), "--bind", "127.0.0.1", str(recording)], env=env))


def _viewer_status(code: int) -> int:
    if code in (0, -signal.SIGINT, 130):
        return EXIT_OK
    print(f"harness view: the Rerun viewer exited with status {code} (its own message is above)", file=sys.stderr)
    return EXIT_UNAVAILABLE


def cmd_snapshot(args) -> int:
    """A PNG of the recording at its end (or at --time) through the headless viewer."""
    import subprocess
    import tempfile

    from harness.recording.snapshot import (
        UnreadableRecording,
        snapshot_blueprint,
        static_scene,
    )

    recording = _recording_of(args.run)
    size = args.size.lower().split("x")
    if len(size) != 2 or not all(p.isdigit() and 0 < int(p) <= 8192 for p in size):
        raise ConfigError("--size", [Problem("", args.size, "WIDTHxHEIGHT in pixels, each 1-8192, e.g. 1600x900")])
    out = Path(args.output) if args.output else recording.with_name("snapshot.png")
    with tempfile.TemporaryDirectory() as tmp:
        source = Path(tmp) / "scene.rrd"
        try:
            look_at, extent = static_scene(recording, source, args.time)
        except UnreadableRecording as exc:
            raise ConfigError(str(recording), [Problem("", ABSENT, str(exc).split(": ", 1)[1])]) from None
        blueprint = Path(tmp) / "snapshot.rbl"
        snapshot_blueprint(blueprint, look_at, extent)
        shot = subprocess.run(
            [_rerun_binary(), "--headless", "--bind", "127.0.0.1", "--renderer", "vulkan", "--screenshot-to", str(out), "--window-size", args.size, str(source), str(blueprint)],
            capture_output=True, text=True, env=dict(os.environ, RERUN_ANALYTICS="0"), timeout=300,
        )
    if shot.returncode != 0 or not out.exists():
        cause = _viewer_cause(shot.stderr) or f"exit status {shot.returncode}, no message"
        vulkan = any(word in cause.lower() for word in ("vulkan", "adapter", "wgpu", "gpu"))
        hint = " It needs a Vulkan driver: on Debian, `apt-get install mesa-vulkan-drivers libvulkan1` (software rendering will do)." if vulkan else ""
        print(f"harness snapshot: the headless viewer could not render.{hint}\nits message: {printable(cause)}", file=sys.stderr)
        return EXIT_UNAVAILABLE
    print(f"wrote {printable(out)}")
    return EXIT_OK


def _viewer_cause(stderr: str) -> str:
    """The line of the viewer's output that says what went wrong (a panic, an error), colours stripped."""
    import re

    lines = [re.sub(r"\x1b\[[0-9;]*m", "", line).strip() for line in stderr.splitlines()]
    for marker in ("panicked at", "error", "Error"):
        found = [line for line in lines if marker in line]
        if found:
            return found[0]
    useful = [line for line in lines if line and not line.startswith(("Troubleshooting", "Report bugs"))]
    return useful[-1] if useful else ""


def cmd_bench(args) -> int:
    problems = []
    if args.sizes is not None and any(n < 1 for n in args.sizes):
        problems.append(Problem("--sizes", args.sizes, "fleet sizes >= 1"))
    if args.repeats is not None and args.repeats < 1:
        problems.append(Problem("--repeats", args.repeats, "a number of repeats >= 1"))
    if args.duration is not None and not 0 < args.duration <= 3600:
        problems.append(Problem("--duration", args.duration, "simulated seconds > 0 and <= 3600"))
    if (args.runs is not None and args.runs < 1) or (args.workers is not None and args.workers < 1):
        problems.append(Problem("--runs/--workers", [args.runs, args.workers], "integers >= 1"))
    if problems:
        raise ConfigError("harness bench", problems)
    from harness import bench

    # each benchmark's own defaults where not given
    given = {"sizes": args.sizes, "duration_s": args.duration, "repeats": args.repeats}
    given = {k: v for k, v in given.items() if v is not None}
    if args.what == "unicycle":
        bench.bench_unicycle(**given)
    elif args.what == "record":
        bench.bench_record(aircraft=args.aircraft or "aerosonde", **given)
    elif args.what == "sweep":
        bench.bench_sweep(runs=args.runs or 24, workers=args.workers or 2)
    elif args.what == "falsify":
        bench.bench_falsify(runs=args.runs or 300, workers=args.workers or 1, **({"repeats": args.repeats} if args.repeats else {}))
    elif args.what == "compare":
        bench.bench_compare(sizes=args.sizes, laws=_bench_laws(args.laws), **({"repeats": args.repeats} if args.repeats else {}))
    else:
        bench.bench_6dof(aircraft=args.aircraft, **given)
    return EXIT_OK


def _bench_laws(text: str | None):
    """``--laws A,B``: every one resolved (exit 2 naming a law that is not), None for every installed law."""
    if text is None:
        return None
    from harness.campaigns.compare import parse_laws

    return list(parse_laws(text)[0])


def cmd_gains(args) -> int:
    from harness.config.search import extra_dirs
    from harness.gains.command import gains_command

    dirs = extra_dirs(args.aircraft_path)
    return gains_command(args.aircraft, args.set or [], args.write, Path(args.out), progress_printer(f"gains {args.aircraft}"), dirs)


def cmd_sweep(args) -> int:
    from harness.campaigns.executors import executor_for
    from harness.campaigns.report import print_outcome, write_outputs
    from harness.campaigns.runner import run_campaign
    from harness.campaigns.sweep import load_sweep
    from harness.config.search import extra_dirs

    campaign = load_sweep(args.file, extra_dirs(args.aircraft_path))
    out_dir = Path(args.out) / campaign.name
    executor = executor_for(args.workers, args.scheduler)
    flown, status = resumable("sweep", out_dir, "*.json", lambda: run_campaign(
        campaign, out_dir, executor, progress=campaign_progress(f"sweep {campaign.name}"),
        linear_progress=campaign_progress(f"sweep {campaign.name}: linear figures", unit="gain sets"),
    ))
    if flown is None:
        return status
    rows, ran = flown
    outputs = write_outputs(campaign, rows, out_dir)
    return print_outcome(campaign, rows, ran, outputs)


def cmd_compare(args) -> int:
    from harness.campaigns.compare import load_comparison, run_comparison
    from harness.campaigns.compare_report import print_outcome, write_outputs
    from harness.campaigns.executors import executor_for
    from harness.config.search import extra_dirs

    comparison = load_comparison(args.suite, args.laws, args.mode, args.name, args.set, args.law_set, args.lookahead_s, extra_dirs(args.aircraft_path))
    out_dir = Path(args.out) / "compare" / comparison.name
    executor = executor_for(args.workers, args.scheduler)
    flown, status = resumable("compare", out_dir, "*/*.json", lambda: run_comparison(
        comparison, out_dir, executor, progress=campaign_progress(f"compare {comparison.name}")))
    if flown is None:
        return status
    rows, ran = flown
    outputs = write_outputs(comparison, rows, out_dir)
    return print_outcome(comparison, rows, ran, outputs)


def make_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="harness", description="Validation harness for the Roelofsen-Martinoli-Gillet deconfliction law.")
    parser.add_argument("--version", action="version", version=f"harness {_version()}")
    sub = parser.add_subparsers(dest="command", parser_class=_Parser, metavar="COMMAND")

    def aircraft_path_arg(p, first="the scenario's own folder"):
        p.add_argument(
            "--aircraft-path", action="append", default=[], metavar="DIR",
            help="also search DIR for profiles (DIR/profiles/NAME.toml) and JSBSim models (DIR/models/aircraft/MODEL/), "
            f"after {first} and before HARNESS_AIRCRAFT_PATH and the package's (repeatable)",
        )

    def scenario_args(p):
        p.add_argument("scenario", help="scenario file (.toml), or a run's summary.json")
        p.add_argument(
            "--set", action="append", default=[], metavar="KEY=VALUE",
            help="override a scenario key by its path in the file, e.g. law.K_per_s=0.8 or agents[1].v_min_mps=1.0 (repeatable)",
        )
        p.add_argument("--mode", choices=MODES, default="unicycle", help="unicycle (the paper's model), 6dof (JSBSim aircraft) or twin (both, compared); default unicycle")
        aircraft_path_arg(p)

    run = sub.add_parser("run", help="fly a scenario and write OUT/<name>/summary.json, timeseries.parquet and recording.rrd")
    scenario_args(run)
    run.add_argument("--out", default="runs", help="output directory (default: runs)")
    run.add_argument("--no-record", action="store_true", help="do not write OUT/<name>/recording.rrd")
    run.add_argument("--record-rate", type=int, metavar="HZ", help="recorded samples per second (default: the law rate, 20 Hz, up to 64 agents, 5 Hz beyond; the tick rate, 120 Hz, is full rate)")
    run.add_argument(
        "--check-step", action="store_true",
        help="fly again at twice the tick, law and autopilot rates and report how far every headline figure moves (exit 1 beyond its tolerance)",
    )
    run.set_defaults(func=cmd_run)

    check = sub.add_parser("check", help="validate a scenario for a mode without flying it")
    scenario_args(check)
    check.set_defaults(func=cmd_check)

    view = sub.add_parser("view", help="open a run's recording in the Rerun viewer")
    view.add_argument("run", help="run directory (runs/<name>) or .rrd file")
    view.add_argument("--web", action="store_true", help="serve the web viewer on 127.0.0.1 instead of opening a window (no display needed)")
    view.add_argument("--port", type=int, default=9090, help="the web viewer's port (default 9090)")
    view.set_defaults(func=cmd_view)

    snap = sub.add_parser("snapshot", help="write a PNG of a run's recording through the headless viewer")
    snap.add_argument("run", help="run directory (runs/<name>) or .rrd file")
    snap.add_argument("--time", type=float, metavar="T", help="show the recording up to T seconds of sim_time (default: its end)")
    snap.add_argument("--output", "-o", metavar="PNG", help="default: RUN/snapshot.png")
    snap.add_argument("--size", default="1600x900", help="window size (default 1600x900)")
    snap.set_defaults(func=cmd_snapshot)

    bench = sub.add_parser("bench", help="performance benchmarks (CPU time beside wall time; ratios of CPU times in one process)")
    bench.add_argument(
        "what", choices=("unicycle", "record", "6dof", "sweep", "compare", "falsify"),
        help="unicycle: throughput, scaling, memory and per-stage split of unicycle fleets; record: the cost and size of recording; "
        "6dof: bare JSBSim stepping against the full harness; sweep: parallel speed-up of a 6-DOF campaign; "
        "compare: one law step of each law against the paper's law; falsify: runs CMA-ES and random sampling need to reach the lowest margin",
    )
    bench.add_argument("--laws", metavar="A,B,...", help="compare: the laws timed (default: every installed law; roelofsen2015 always, as the ratios' base)")
    bench.add_argument(
        "--runs", type=int, default=None,
        help="sweep: runs in the campaign (default 24: enough that starting the workers does not dominate); falsify: each search's budget (default 300)",
    )
    bench.add_argument(
        "--workers", type=int, default=None,
        help="sweep: processes to compare against one (default 2); falsify: local processes (default 1: all the CPU time in this process)",
    )
    bench.add_argument(
        "--sizes", type=int, nargs="+", default=None, metavar="N",
        help="fleet sizes (default: unicycle 2 10 100 1000 5000; 6dof 1 10 50; compare 10 100; record: unicycle 100 and 1000, 6-DOF 10; "
        "given, record flies each size in both)",
    )
    bench.add_argument("--aircraft", default=None, help="aircraft profile (default: 6dof both shipped, aerosonde and c172p; record aerosonde)")
    bench.add_argument("--duration", type=float, metavar="S", help="simulated seconds per run (default: unicycle 200 s at 2 agents down to 2 s at 5000; 6dof 30; record 20-120)")
    bench.add_argument("--repeats", type=int, default=None, help="best of this many runs (default: 3; record 2); falsify: seeds per method (default 5)")
    bench.set_defaults(func=cmd_bench)

    gains = sub.add_parser("gains", help="linearize an aircraft, check (or design) its inner-loop gains, write a report")
    gains.add_argument("aircraft", metavar="AIRCRAFT", help="aircraft profile: a name on the search path (DIR/profiles/NAME.toml), or a profile file")
    gains.add_argument("--write", action="store_true", help="design the gains from the profile's [design] targets and, if they pass, store them in the profile")
    gains.add_argument(
        "--set", action="append", metavar="NAME=VALUE",
        help="try a changed gain, a key of the profile's [gains] within its bounds (repeatable), e.g. --set roll_kp=0.3; "
        "with --write, stored as set by hand over the design",
    )
    gains.add_argument("--out", default="runs/gains", help="report directory (default runs/gains; the report goes in OUT/AIRCRAFT/)")
    aircraft_path_arg(gains, first="the working directory")
    gains.set_defaults(func=cmd_gains)

    sweep = sub.add_parser("sweep", help="run a campaign (grid or random design x seeds) and tabulate it")
    sweep.add_argument("file", metavar="FILE", help="sweep file (scenarios/sweeps/*.toml)")
    sweep.add_argument("--workers", type=int, default=os.cpu_count() or 1, help="local processes (default: one per core)")
    sweep.add_argument("--scheduler", metavar="ADDRESS", help="run on this Dask distributed scheduler instead, e.g. tcp://10.0.0.1:8786")
    sweep.add_argument("--out", default="runs", help="output directory (default runs/; the campaign goes in OUT/<name>/)")
    aircraft_path_arg(sweep)
    sweep.set_defaults(func=cmd_sweep)

    from harness.campaigns.compare import DEFAULT_LOOKAHEAD_S, REFERENCE_LAW
    from harness.campaigns.compare import MODES as COMPARE_MODES

    compare = sub.add_parser("compare", help="fly the same encounters with several laws and tabulate them against the navigation_only reference")
    compare.add_argument("suite", metavar="SUITE", help="a scenario file, a folder of scenario files, or a sweep file (its design x seeds)")
    compare.add_argument("--laws", required=True, metavar="A,B,...", help=f"the laws, comma-separated: installed names or package.module:function ({REFERENCE_LAW} is always flown too)")
    compare.add_argument("--mode", choices=COMPARE_MODES, default=None, help="the world (default: a sweep's own mode, else unicycle)")
    compare.add_argument("--law-set", action="append", default=[], metavar="LAW.KEY=VALUE", help="a [law] key for one law only, e.g. mvp.lookahead_s=20 (repeatable)")
    compare.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a scenario key for every run, as harness run --set (repeatable); law.X keys go to every law that takes X")
    compare.add_argument(
        "--lookahead-s", type=float, default=DEFAULT_LOOKAHEAD_S, metavar="S",
        help=f"look-ahead of the state-based conflict detection behind DEP, paper units (default {DEFAULT_LOOKAHEAD_S:g}; x the time scale in 6-DOF paper units)",
    )
    compare.add_argument("--workers", type=int, default=os.cpu_count() or 1, help="local processes (default: one per core)")
    compare.add_argument("--scheduler", metavar="ADDRESS", help="run on this Dask distributed scheduler instead, e.g. tcp://10.0.0.1:8786")
    compare.add_argument("--out", default="runs", help="output directory (default runs/; the comparison goes in OUT/compare/<name>/)")
    compare.add_argument("--name", help="the comparison's folder name (default: the sweep's name, the scenario file's stem or the folder's name)")
    aircraft_path_arg(compare)
    compare.set_defaults(func=cmd_compare)

    baseline.add_parser(sub, aircraft_path_arg)

    add_aircraft_parser(sub)

    ref = sub.add_parser("reference", help="print a file reference (Markdown), generated from the schema")
    ref.add_argument("what", nargs="?", choices=("scenario", "sweep", "profile", "laws"), default="scenario", help="which file (default: scenario), or the installed laws")
    ref.add_argument("--law", nargs="?", const="", metavar="NAME", help="one law's own [law] keys (NAME: installed, or package.module:function); without NAME, the installed laws")
    ref.set_defaults(func=cmd_reference)

    from harness.plot import add_parser as add_plot_parser

    add_plot_parser(sub)

    from harness.figures import add_parser as add_figure_parser

    add_figure_parser(sub, MODES)

    from harness.reliability.command import add_parser as add_estimate_parser

    add_estimate_parser(sub, aircraft_path_arg, MODES)

    from harness.search.command import add_parser as add_falsify_parser

    add_falsify_parser(sub, aircraft_path_arg)
    return parser


class _QuietPipe:
    """stdout that stops writing, silently, once the reader has gone (``harness run ... | head``)."""

    def __init__(self, stream):
        self._stream = stream
        self.broken = False

    def write(self, text):
        if not self.broken:
            try:
                return self._stream.write(text)
            except BrokenPipeError:
                self.broken = True
        return len(text)

    def flush(self):
        if not self.broken:
            try:
                self._stream.flush()
            except BrokenPipeError:
                self.broken = True

    def __getattr__(self, name):
        return getattr(self._stream, name)


def main(argv=None) -> int:
    parser = make_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return EXIT_OK
    stdout, sys.stdout = sys.stdout, _QuietPipe(sys.stdout)
    try:
        return args.func(args)
    except ConfigError as exc:
        print("\n".join(printable(line) for line in exc.render().split("\n")), file=sys.stderr)
        return EXIT_BAD_INPUT
    except OSError as exc:  # e.g. an output directory that cannot be written
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"harness: {printable(where)}{exc.strerror or exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except (KeyboardInterrupt, Interrupted) as exc:
        print("\nharness: interrupted; nothing partial was written", file=sys.stderr)
        return exc.status if isinstance(exc, Interrupted) else 130
    finally:
        broken = getattr(sys.stdout, "broken", False)
        sys.stdout = stdout
        if broken:  # keep the interpreter's own flush at exit quiet as well
            os.dup2(os.open(os.devnull, os.O_WRONLY), stdout.fileno())
