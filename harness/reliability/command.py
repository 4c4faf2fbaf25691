"""``harness estimate FILE --event ...``: the probability of an event over a file's declared distribution."""

import os
import sys
import time
from pathlib import Path

from harness.config.schema import ConfigError, Problem

METHODS = ("monte_carlo", "importance", "subset")
DEFAULT_BATCH = 100  # runs per OpenTURNS block: one call to the executors, one progress line


def add_parser(sub, aircraft_path_arg, modes):
    p = sub.add_parser("estimate", help="estimate the probability of an event (intrusion, nmac, well_clear, a volume) over a file's declared distribution")
    p.add_argument("file", metavar="FILE", help="a sweep file with a [distribution] (or a [random] design of float ranges) and seeds = 1")
    p.add_argument("--event", default="intrusion", help="intrusion (the collision radius), nmac, well_clear or a volume's name (default intrusion)")
    p.add_argument("--method", choices=METHODS, default="monte_carlo", help="monte_carlo (default), importance (adaptive, NAIS) or subset (subset sampling)")
    p.add_argument("--budget", type=int, metavar="N", help="the most runs to fly (default: the file's samples)")
    p.add_argument("--target-cov", type=float, metavar="C", help="monte_carlo, importance: stop once the estimate's coefficient of variation is at most C")
    p.add_argument("--seed", type=int, metavar="S", help="the sampling's seed (default: the file's seed); the scenario seed stays the file's")
    p.add_argument("--batch", type=int, default=DEFAULT_BATCH, metavar="N",
                   help=f"runs per batch: flown together on the workers, one progress line (default {DEFAULT_BATCH})")
    p.add_argument("--stage-size", type=int, metavar="N", help="importance: runs per adaptive stage and subset: runs per level (default budget / 5)")
    p.add_argument("--risk-ratio", action="store_true", help="also fly the navigation_only reference on the same encounters and give the risk ratio")
    p.add_argument("--mode", choices=modes, default=None, help="the world (default: the file's mode)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a scenario key for every run, as harness run --set (repeatable)")
    p.add_argument("--workers", type=int, default=os.cpu_count() or 1, help="local processes (default: one per core)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="run on this Dask distributed scheduler instead, e.g. tcp://10.0.0.1:8786")
    p.add_argument("--out", default="runs", help="output directory (default runs/; the estimate goes in OUT/estimate/<name>/)")
    p.add_argument("--name", help="the estimate's folder name (default: the file's name)")
    aircraft_path_arg(p)
    p.set_defaults(func=cmd_estimate)


def _check_options(budget, target_cov, method, seed, batch, stage_size, workers, name) -> list[Problem]:
    problems = []
    if method not in METHODS:
        problems.append(Problem("--method", method, f"one of {', '.join(METHODS)}"))
    if budget is not None and budget < 1:
        problems.append(Problem("--budget", budget, "a number of runs >= 1"))
    if target_cov is not None and not 0 < target_cov < 1:
        problems.append(Problem("--target-cov", target_cov, "a coefficient of variation > 0 and < 1"))
    if target_cov is not None and method == "subset":
        problems.append(Problem("--target-cov", target_cov, "monte_carlo or importance only: subset sampling's cost is set by its levels (--stage-size)"))
    if seed is not None and not 0 <= seed < 2**32 - 1:
        problems.append(Problem("--seed", seed, "an integer >= 0 and < 2^32 - 1 (OpenTURNS' generator seed)"))
    if batch < 1:
        problems.append(Problem("--batch", batch, "a number of runs >= 1"))
    if stage_size is not None and stage_size < 1:
        problems.append(Problem("--stage-size", stage_size, "a number of runs >= 1"))
    if workers < 1:
        problems.append(Problem("--workers", workers, "a number of processes >= 1"))
    if name is not None and (not name or "/" in name or name.startswith(".")):
        problems.append(Problem("--name", name, "a folder name: letters, digits, _ . - (no path separators, not starting with a dot)"))
    return problems


def prepare_estimate(file, *, event="intrusion", method="monte_carlo", budget=None, target_cov=None, seed=None, batch=DEFAULT_BATCH,
                     stage_size=None, risk_ratio=False, mode=None, sets=(), aircraft_path=(), out="runs", name=None, workers=1):
    """(study, settings, output folder) of one estimate: every option and the file checked before anything flies."""
    from harness.config.search import extra_dirs
    from harness.reliability.estimate import Settings, default_stage_size
    from harness.reliability.study import load_study

    if problems := _check_options(budget, target_cov, method, seed, batch, stage_size, workers, name):
        raise ConfigError("harness estimate", problems)
    study = load_study(file, event, mode, tuple(sets), extra_dirs(aircraft_path))
    budget = budget or study.samples
    batch = min(batch, budget)
    stage = stage_size or default_stage_size(method, budget, batch)
    if method != "monte_carlo" and stage < batch:
        raise ConfigError("harness estimate", [Problem("--stage-size", stage, f"at least one batch ({batch} runs; see --batch)")])
    settings = Settings(method, budget, target_cov, study.seed if seed is None else seed, batch, stage, risk_ratio)
    return study, settings, Path(out) / "estimate" / (name or study.name)


def progress_lines(name: str, method: str):
    """``progress(law, runs, total, stage, diverged)``: one line per batch on stderr, as a campaign's progress reads."""
    start = time.monotonic()

    def show(law, n, total, stage, diverged=0):
        done = f"{n}/{total}" if total else str(n)
        print(f"estimate {name} [{law}, {method}] {stage}: {done} runs ({diverged} failed)  {time.monotonic() - start:6.1f} s",
              file=sys.stderr, flush=True)

    return show


def cmd_estimate(args) -> int:
    from harness.campaigns.executors import executor_for
    from harness.campaigns.resume import resumable
    from harness.output.interrupts import EXIT_FAILED, EXIT_OK
    from harness.output.text import printable
    from harness.reliability.estimate import run_estimate
    from harness.reliability.algorithm import AlgorithmFailed
    from harness.reliability.limit_state import BudgetExhausted, RunFailed
    from harness.reliability.report import outcome_lines, write_outputs

    study, settings, out_dir = prepare_estimate(
        args.file, event=args.event, method=args.method, budget=args.budget, target_cov=args.target_cov, seed=args.seed, batch=args.batch,
        stage_size=args.stage_size, risk_ratio=args.risk_ratio, mode=args.mode, sets=args.set, aircraft_path=args.aircraft_path,
        out=args.out, name=args.name, workers=args.workers,
    )
    name, method = out_dir.name, settings.method
    executor = executor_for(args.workers, args.scheduler)

    progress = progress_lines(name, method)

    def fly():
        try:
            with executor.session():  # one pool of workers (or one cluster connection) for every batch
                return run_estimate(study, settings, out_dir, executor, progress)
        except (BudgetExhausted, RunFailed, AlgorithmFailed) as exc:
            return exc

    flown, status = resumable("estimate", out_dir, "*.json", fly)
    if flown is None:
        return status
    if isinstance(flown, Exception):
        print("\n".join(printable(line) for line in f"harness estimate: no estimate: {flown}".splitlines()), file=sys.stderr)
        return EXIT_FAILED
    written = write_outputs(study, flown, out_dir)
    print("\n".join(printable(line) for line in outcome_lines(flown.estimate)))
    print(printable(f"wrote {out_dir}/: {', '.join(p.name for p in written)}"))
    return EXIT_OK
