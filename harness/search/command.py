"""``harness falsify FILE --over KEY=LOW:HIGH ...``: the arguments and the command."""

import os
import sys
from pathlib import Path

from harness.config.schema import ConfigError, Problem

DEFAULT_BUDGET = 200


def add_parser(sub, aircraft_path_arg) -> None:
    from harness.search.falsify import FALSIFY_MODES, OBJECTIVES
    from harness.search.optimizer import METHODS

    p = sub.add_parser(
        "falsify",
        help="search scenario keys for the run closest to (or into) a loss of separation; writes OUT/falsify/<name>/",
    )
    p.add_argument("file", metavar="FILE", help="scenario file (.toml): an [encounter] file or one with [[agents]]")
    p.add_argument(
        "--over", action="append", default=[], metavar="KEY=LOW:HIGH",
        help="a scenario key and its range, e.g. encounter.angle_deg=20.0:160.0; searched over the reals, or the integers "
        "for an integer setting (seed=1:50, encounter.n_agents=3:8); repeatable",
    )
    p.add_argument(
        "--objective", default="margin", metavar="NAME",
        help=f"the limit state minimised: {', '.join(OBJECTIVES)} (the paper's collision radius is margin = intrusion), "
        "or a separation volume's name (default margin)",
    )
    p.add_argument("--budget", type=int, default=DEFAULT_BUDGET, help=f"runs to fly in all (default {DEFAULT_BUDGET})")
    p.add_argument("--method", choices=METHODS, default="cmaes", help="cmaes (CMA-ES, pycma) or random (uniform sampling: the baseline); default cmaes")
    p.add_argument("--seed", type=int, default=0, help="the search's seed (default 0); the same seed replays the same search")
    p.add_argument("--population", type=int, default=None, help="runs per generation, flown in parallel (default pycma's 4 + 3 ln(number of keys))")
    p.add_argument("--mode", choices=FALSIFY_MODES, default="unicycle", help="the world (default unicycle)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a scenario key in every run, as harness run --set (repeatable)")
    p.add_argument("--workers", type=int, default=os.cpu_count() or 1, help="local processes (default: one per core)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="run on this Dask distributed scheduler instead, e.g. tcp://10.0.0.1:8786")
    p.add_argument("--out", default="runs", help="output directory (default runs/; the search goes in OUT/falsify/<name>/)")
    p.add_argument("--name", help="the search's folder name (default: FILE's stem)")
    p.add_argument("--keep", metavar="DIR", help="also write the worst case to DIR/<name>.toml with an [expect] of the requirement, for pytest --harness-suite DIR")
    aircraft_path_arg(p)
    p.set_defaults(func=falsify_command)


def falsify_command(args) -> int:
    from harness.campaigns.executors import executor_for
    from harness.campaigns.resume import resumable
    from harness.output.interrupts import EXIT_FAILED, EXIT_OK
    from harness.config.search import extra_dirs
    from harness.output.progress import campaign_progress
    from harness.output.text import printable
    from harness.search.falsify import fly_worst, keep_worst, kept_text, load_falsification, run_falsification
    from harness.search.report import outcome_text, write_outputs

    f = load_falsification(
        args.file, args.over, args.objective, args.budget, args.method, args.seed, args.population,
        args.mode, args.set, extra_dirs(args.aircraft_path), args.out, args.name,
    )
    if args.keep is not None and Path(args.keep).exists() and not Path(args.keep).is_dir():
        raise ConfigError("harness falsify", [Problem("--keep", args.keep, "a folder (it is a file)")])
    executor = executor_for(args.workers, args.scheduler)
    for note in f.notes:
        print(printable(note), file=sys.stderr)

    def flown():
        outcome = run_falsification(f, executor, progress=campaign_progress(f"falsify {f.name}"))
        return outcome, (fly_worst(outcome) if outcome.best is not None else None)

    done, status = resumable("falsify", f.out_dir, "*.json", flown)
    if done is None:
        return status
    outcome, worst = done
    written = write_outputs(outcome, worst)
    over = ", ".join(f"{d.key}{' (integers)' if d.integer else ''}" for d in f.space.dims)
    print(printable(f"falsify {f.name}: {f.method} (seed {f.seed}) over {over}, objective {f.objective}, {f.base.mode}"))
    print(printable(outcome_text(outcome)))
    if outcome.unit.note():
        print(printable(outcome.unit.note()))
    if outcome.unobserved():
        print(f"{len(outcome.unobserved())} run(s) observed no pair within reach (objective +inf, ranked after every margin; not errors)")
    if outcome.diverged():
        print(f"{len(outcome.diverged())} run(s) diverged (their margin is the one reached before they ended): listed in report.md")
    if outcome.errors():
        print(f"{len(outcome.errors())} run(s) in error (no objective; ranked last): listed in report.md")
    print(f"runs: {outcome.flown} flown, {outcome.reused} read back from {printable(f.out_dir / 'runs')}")
    names = [p.name for p in written] + (["worst/ (scenario.toml, summary.json, timeseries.parquet, recording.rrd)"] if worst is not None else [])
    print(printable(f"wrote {f.out_dir}/: {', '.join(names)}"))
    if args.keep is not None and worst is not None:
        print(printable(kept_text(outcome, keep_worst(outcome, Path(args.keep)))))
    return EXIT_FAILED if outcome.violation else EXIT_OK
