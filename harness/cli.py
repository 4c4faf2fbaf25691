"""Command line: ``harness run``, ``harness check``, ``harness reference``.

Exit status: 0 when the run completed and its [expect] holds, 1 when it does
not (or the run failed), 2 on bad input (with a message, never a traceback).
"""

import argparse
import sys
import time
from pathlib import Path

from harness.scenario import load_scenario
from harness.simulation import MODES
from harness.schema import ConfigError

EXIT_OK, EXIT_EXPECT_FAILED, EXIT_BAD_INPUT = 0, 1, 2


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


def cmd_run(args) -> int:
    from harness.run import run_scenario
    from harness.summary import render, write_json_atomic

    scenario = load_scenario(args.scenario, args.set)
    started = time.monotonic()
    progress = _progress_printer(scenario.name)
    summary = run_scenario(scenario, args.mode, str(args.scenario), args.set, progress=progress)
    if progress is not None:
        progress(1.0)
    out_dir = Path(args.out) / scenario.name
    write_json_atomic(out_dir / "summary.json", summary)
    print(render(summary))
    print(f"\nwrote {out_dir / 'summary.json'}  ({time.monotonic() - started:.1f} s wall)")
    return EXIT_OK if summary["expect"]["passed"] else EXIT_EXPECT_FAILED


def cmd_check(args) -> int:
    scenario = load_scenario(args.scenario, args.set)
    print(f"{args.scenario}: ok ({len(scenario.agents)} agents, {scenario.simulation.duration_s:g} s, law {scenario.law.kind})")
    return EXIT_OK


def cmd_reference(args) -> int:
    from harness.reference import scenario_reference

    print(scenario_reference())
    return EXIT_OK


def cmd_bench(args) -> int:
    from harness.bench import bench_6dof

    bench_6dof(sizes=args.sizes, aircraft=args.aircraft, duration_s=args.duration, repeats=args.repeats)
    return EXIT_OK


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
    run.set_defaults(func=cmd_run)

    check = sub.add_parser("check", help="validate a scenario file without running it")
    scenario_args(check)
    check.set_defaults(func=cmd_check)

    bench = sub.add_parser("bench", help="performance benchmarks (wall time)")
    bench.add_argument("what", choices=("6dof",), help="6dof: bare JSBSim stepping against the full harness")
    bench.add_argument("--sizes", type=int, nargs="+", default=[1, 10, 50], metavar="N", help="fleet sizes (default 1 10 50)")
    bench.add_argument("--aircraft", default="c172p", help="aircraft profile (default c172p)")
    bench.add_argument("--duration", type=float, default=30.0, metavar="S", help="simulated seconds per run (default 30)")
    bench.add_argument("--repeats", type=int, default=3, help="best of this many runs (default 3)")
    bench.set_defaults(func=cmd_bench)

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
