"""Benchmarks (``harness bench``): measured, never asserted by tests.

Every figure is CPU time of this process (``time.process_time``) with wall
time beside it; every comparison is a ratio of CPU times taken in one
process, the runs compared alternating so that a shared machine's noise hits
both alike, each the best of ``repeats``. Scenario validation is excluded
everywhere; throughputs and the 6-DOF ratios time the loop alone (no model
load, trim or summary), while the recording's overhead compares whole runs
(``harness.flight.fly``, the same setup in both). Every target is printed
beside its figure with PASS or MISS.

- ``unicycle``: agent-law-steps per CPU second at fleet sizes up to
  thousands, with and without recording, the fitted scaling exponent, peak
  memory (each size in a fresh process) and the per-stage split of a law step.
- ``record``: the recording's added CPU time and its size per agent-minute.
- ``6dof``: bare JSBSim stepping against the full harness, the cost between
  them split into the autopilot systems, the state I/O and the rest.
- ``sweep``: the parallel speed-up of a 6-DOF campaign.
- ``compare``: the cost of one law step of each law against the paper's law, as the
  harness flies it (compiled where the law has a kernel) and as its numpy specification.
"""

import dataclasses
import json
import math
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from harness.config.encounters import random_airspace
from harness.config.scenario import scenario_from_table
from harness.sim.setup import prepare_run

ROOT = Path(__file__).resolve().parent.parent
AIRCRAFT = ("aerosonde", "c172p")  # the shipped profiles (aircraft/profiles/)

UNICYCLE_SIZES = (2, 10, 100, 1000, 5000)
# simulated seconds per size: long enough to time, short at thousands of agents
UNICYCLE_DURATION_S = {2: 200.0, 10: 100.0, 100: 20.0, 1000: 5.0, 5000: 2.0}
# agent-law-steps per CPU second; at 2 agents the target is 1e5 law steps (2e5 agent-law-steps)
UNICYCLE_TARGETS = {2: 2e5, 10: 2e5, 1000: 7e5, 5000: 5e5}
PEAK_MEMORY_TARGET_MIB = {5000: 300.0}
SCALING_MIN_N = 100  # the exponent is fitted over the sizes from here up
STAGE_STEPS = 300  # law steps the per-stage split times, at most (the numpy path is slow at thousands)

RECORD_OVERHEAD_TARGET = 0.10  # recorded / not - 1, CPU
RECORD_SIZE_TARGET_MIB = 1.0  # per agent-minute
RECORD_CASES = (("unicycle", 100, 60.0), ("unicycle", 1000, 20.0), ("6dof", 10, 120.0))

SIXDOF_TARGETS = {10: 1.7, 50: 1.4}  # harness / bare, CPU
SIXDOF_FLOOR = {10: 1.51, 50: 1.31}  # the world alone (autopilots and state I/O) through the Python bindings
SWEEP_SPEEDUP_TARGET = 1.8

COMPARE_SIZES = (10, 100)
COMPARE_TARGET = 2.0  # no reference law's law step costs more than this many times the paper's law's
# the fleet's square arena, m: denser than the paper's (bench_setup's 20 sqrt(N) + 20), so that every agent
# senses several others (about 5 at 10 agents, 9 at 100) and the avoidance terms are part of the cost
COMPARE_ARENA_M = lambda n: 12.0 * n**0.5 + 10.0  # noqa: E731
COMPARE_TIMED_CPU_S = 0.05  # CPU time each timing spans at least (its number of law steps is set from a first timing)


class Clock:
    """Wall and CPU time of a block: ``with Clock() as c: ...``, then ``c.wall_s``, ``c.cpu_s``."""

    def __enter__(self):
        self._wall, self._cpu = time.perf_counter(), time.process_time()
        return self

    def __exit__(self, *exc):
        self.wall_s = time.perf_counter() - self._wall
        self.cpu_s = time.process_time() - self._cpu

    @classmethod
    def of_loop(cls, run) -> "Clock":
        """The loop's own times of a flown world (:class:`harness.sim.loop.WorldRun`): no setup, no summary."""
        clock = cls()
        clock.wall_s, clock.cpu_s = run.loop_wall_s, run.loop_cpu_s
        return clock


def verdict(passed: bool) -> str:
    return "PASS" if passed else "MISS"


def best(clocks) -> Clock:
    return min(clocks, key=lambda c: c.cpu_s)


def bench_setup(n_aircraft: int, aircraft: str | None, duration_s: float, seed: int = 1, mode: str = "6dof"):
    """A random airspace of ``n_aircraft`` at the paper's density, flown in ``mode``
    (by ``aircraft`` in 6-DOF) for ``duration_s``, rounded to whole law steps."""
    raw = random_airspace(seed, n_aircraft, arena_m=20.0 * n_aircraft**0.5 + 20.0, tick_rate_hz=120, duration_s=1.0)
    if aircraft is not None:
        raw["agent_defaults"]["aircraft"] = aircraft
    setup = prepare_run(scenario_from_table(raw), mode)
    return with_law_steps(setup, max(1, round(duration_s * setup.rates.law_hz)))


def agent_law_steps(setup, summary) -> int:
    """Law commands computed for agents still flying: each agent's law steps before its arrival
    (or the end of the run)."""
    step = setup.rates.law_every_ticks
    end = round(summary.time.ended_s * setup.rates.tick_hz)
    total = 0
    for agent in summary.agents:
        arrived = agent.arrival_time_s
        limit = end if arrived is None else min(end, round(arrived * setup.rates.tick_hz))
        total += -(-limit // step)
    return total


def timed_fly(setup, record: bool, tmp: Path | None = None):
    """One run (:func:`harness.flight.fly`: loop, monitors, summary), recorded at the default
    rate or not: (its Clock, its summary, the recording's size in bytes)."""
    from harness.flight import fly

    if not record:
        with Clock() as clock:
            summary = fly(setup)
        return clock, summary, 0
    with tempfile.TemporaryDirectory(dir=tmp) as folder:
        with Clock() as clock:
            summary = fly(setup, record_dir=Path(folder))
        size = (Path(folder) / "recording.rrd").stat().st_size
    return clock, summary, size


def loop_clock(setup) -> Clock:
    """The loop alone of one plain run (:func:`harness.sim.loop.simulate`: no summary, no setup)."""
    from harness.sim.loop import simulate

    return Clock.of_loop(simulate(setup, "unicycle"))


def with_law_steps(setup, law_steps: int):
    """``setup`` shortened (or lengthened) to ``law_steps`` law steps."""
    ticks = law_steps * setup.rates.law_every_ticks
    flown = dataclasses.replace(setup.flown, simulation=dataclasses.replace(setup.flown.simulation, duration_s=ticks / setup.rates.tick_hz))
    return dataclasses.replace(setup, flown=flown, rates=dataclasses.replace(setup.rates, duration_ticks=ticks))


def compare_recording(setup, repeats: int, after_first_plain=None):
    """Plain and recorded runs of ``setup``, alternating in this process, after one short
    untimed run of each (first calls, lazy imports): the best Clock of each, the recording's
    size, the summary. ``after_first_plain()`` is called once the first plain run is over,
    before anything has been recorded (to read the plain run's peak memory)."""
    warm = with_law_steps(setup, 2)
    timed_fly(warm, record=False)
    plain, recorded, size, summary = [], [], 0, None
    for k in range(repeats):
        clock, summary, _ = timed_fly(setup, record=False)
        plain.append(clock)
        if k == 0:
            if after_first_plain is not None:
                after_first_plain()
            timed_fly(warm, record=True)
        clock, _, size = timed_fly(setup, record=True)
        recorded.append(clock)
    return best(plain), best(recorded), size, summary


# --- unicycle ---------------------------------------------------------------------------


def unicycle_child(n: int, duration_s: float, repeats: int, seed: int = 1) -> dict:
    """One fleet size, measured in this (fresh) process; what :func:`bench_unicycle` prints of it."""
    from harness.config.schema import ConfigError
    from harness.flight import fly  # noqa: F401 - imported before the memory at start is read

    start_rss_kib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss

    try:
        setup = bench_setup(n, None, duration_s, seed, mode="unicycle")
    except (ConfigError, ValueError) as exc:  # a fleet this size is refused
        message = exc.render() if isinstance(exc, ConfigError) else str(exc)
        return {"n": n, "refused": " ".join(message.split())}
    rss_mib = lambda: resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # noqa: E731 - Linux: KiB
    plain_peak = []
    plain, recorded, size, summary = compare_recording(setup, repeats, after_first_plain=lambda: plain_peak.append(rss_mib()))
    loop = best([loop_clock(setup) for _ in range(repeats)])
    result = {
        "loop_cpu_s": loop.cpu_s, "loop_wall_s": loop.wall_s,
        "n": n,
        "duration_s": setup.flown.simulation.duration_s,
        "law_steps": setup.rates.duration_ticks // setup.rates.law_every_ticks,
        "agent_law_steps": agent_law_steps(setup, summary),
        "plain_cpu_s": plain.cpu_s, "plain_wall_s": plain.wall_s,
        "recorded_cpu_s": recorded.cpu_s, "recorded_wall_s": recorded.wall_s,
        "recording_bytes": size,
        "start_rss_mib": start_rss_kib / 1024.0,
        "peak_rss_mib": plain_peak[0],
        "recorded_peak_rss_mib": rss_mib(),
        "stages": None,
    }
    from harness.sim.profile import stage_times

    steps = min(result["law_steps"], STAGE_STEPS)
    result["stage_steps"] = steps
    result["stages"] = {"numpy": stage_times(setup, steps, compiled=False), "compiled": stage_times(setup, steps, compiled=True)}
    return result


def _in_fresh_process(n: int, duration_s: float, repeats: int) -> dict:
    code = f"import json; from harness.bench import unicycle_child; print(json.dumps(unicycle_child({n}, {duration_s!r}, {repeats})))"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    if done.returncode != 0:
        lines = done.stderr.strip().splitlines()
        return {"n": n, "refused": f"the measuring process failed (status {done.returncode}): {lines[-1] if lines else 'no message'}"}
    return json.loads(done.stdout.strip().splitlines()[-1])


def scaling_exponent(results) -> tuple[float, list[int]] | None:
    """Least squares slope of log(CPU s per law step) against log N over the sizes >= SCALING_MIN_N."""
    used = [r for r in results if "refused" not in r and r["n"] >= SCALING_MIN_N]
    if len({r["n"] for r in used}) < 2:
        return None
    x = np.log([r["n"] for r in used])
    y = np.log([r["loop_cpu_s"] / r["law_steps"] for r in used])
    return float(np.polyfit(x, y, 1)[0]), [r["n"] for r in used]


def bench_unicycle(sizes=None, duration_s: float | None = None, repeats: int = 3, out=print):
    """Unicycle throughput per fleet size, each size in a fresh process (its peak memory its own)."""
    sizes = tuple(sizes or UNICYCLE_SIZES)
    out(f"unicycle benchmark: random airspace at the paper's density, best of {repeats}, each size in a fresh process; "
        "CPU time with wall in brackets: of the loop alone (the throughput's), and of the whole run (loop and summary) "
        "plain and recorded at the default rate, alternating (the recorded throughput is the whole recorded run's)")
    out("  agent-law-steps: law commands computed for agents still flying; peak MiB: the measuring process's own ru_maxrss "
        "after its plain runs, before any recording (interpreter and libraries included: 'at start' is after the imports, before the scenario)")
    results = [_in_fresh_process(n, duration_s or UNICYCLE_DURATION_S.get(n, 5.0), repeats) for n in sizes]
    headers = ("agents", "sim s", "law steps", "loop CPU s (wall)", "agent-law-steps/s", "run CPU s (wall)", "recorded CPU s (wall)",
               "recorded agent-law-steps/s", "rec/plain",
               "peak MiB", "at start", "recorded peak", "target")
    rows = []
    for r in results:
        if "refused" in r:
            rows.append((str(r["n"]), "-", "-", "refused", "-", "-", "-", "-", "-", "-", "-", "-", r["refused"][:100]))
            continue
        rate = r["agent_law_steps"] / r["loop_cpu_s"]
        targets = []
        if r["n"] in UNICYCLE_TARGETS:
            goal = UNICYCLE_TARGETS[r["n"]]
            targets.append(f">= {goal:.0e}/s {verdict(rate >= goal)}")
        if r["n"] in PEAK_MEMORY_TARGET_MIB:
            goal = PEAK_MEMORY_TARGET_MIB[r["n"]]
            targets.append(f"<= {goal:g} MiB {verdict(r['peak_rss_mib'] <= goal)}")
        rows.append((
            str(r["n"]), f"{r['duration_s']:g}", str(r["law_steps"]), f"{r['loop_cpu_s']:.4f} ({r['loop_wall_s']:.4f})", f"{rate:.3g}",
            f"{r['plain_cpu_s']:.3f} ({r['plain_wall_s']:.3f})",
            f"{r['recorded_cpu_s']:.3f} ({r['recorded_wall_s']:.3f})", f"{r['agent_law_steps'] / r['recorded_cpu_s']:.3g}",
            f"{r['recorded_cpu_s'] / r['plain_cpu_s']:.2f}",
            f"{r['peak_rss_mib']:.0f}", f"{r['start_rss_mib']:.0f}", f"{r['recorded_peak_rss_mib']:.0f}", "; ".join(targets) or "-",
        ))
    from harness.output.tables import text_table

    for line in text_table(headers, rows):
        out("  " + line)
    out("  (the 2-agent target is 1e5 law steps per second: 2e5 agent-law-steps)")
    from harness.sim.neighbours import DENSE_MAX_AGENTS
    from harness.sim.profile import STAGES

    fit = scaling_exponent(results)
    if fit is None:
        out(f"scaling exponent: not fitted (needs two sizes >= {SCALING_MIN_N})")
    else:
        out(f"scaling exponent: CPU s per law step ~ N^{fit[0]:.2f} (least squares over N = {', '.join(map(str, fit[1]))}; 1 is linear)")
    for r in results:
        if "refused" in r:
            continue
        spec, compiled = r["stages"]["numpy"], r["stages"]["compiled"]
        out(f"per-stage split ({r['n']} agents, first {r['stage_steps']} law steps): CPU us per law step, "
            "the numpy specification | the generic loop's compiled stages (HARNESS_KERNELS=numpy | step)")
        for stage in STAGES:
            if stage not in spec and stage not in compiled:
                continue
            cells = [f"{t[stage] * 1e6:10.2f}" if stage in t else f"{'-':>10}" for t in (spec, compiled)]
            out(f"  {stage:<20} {cells[0]} | {cells[1]}")
        out(f"  {'total':<20} {spec['total'] * 1e6:10.2f} | {compiled['total'] * 1e6:10.2f}")
        if r["n"] <= DENSE_MAX_AGENTS:
            out(f"  {'compiled loop':<20} {compiled['compiled loop'] * 1e6:10.2f}   (the whole law step as one compiled call: what this fleet flies by default)")
        else:
            out(f"  (no compiled loop beyond {DENSE_MAX_AGENTS} agents: this fleet flies the generic loop's compiled stages)")
    return results


# --- recording --------------------------------------------------------------------------


def bench_record(sizes=None, aircraft: str = "aerosonde", duration_s: float | None = None, repeats: int = 2, out=print):
    """Recording cost at the default rate: added CPU time (recorded / plain, alternating in this
    process) and file size per agent-minute, for unicycle fleets and 6-DOF aircraft."""
    from harness.flight import record_every_ticks

    cases = RECORD_CASES if sizes is None else tuple((mode, n, 30.0) for n in sizes for mode in ("unicycle", "6dof"))
    out(f"recording benchmark: best of {repeats}, recorded and plain runs alternating in this process; CPU time (wall in brackets); "
        f"targets: <= {RECORD_OVERHEAD_TARGET * 100:g} % CPU, <= {RECORD_SIZE_TARGET_MIB:g} MiB per agent-minute")
    results = []
    for mode, n, default_s in cases:
        setup = bench_setup(n, aircraft if mode == "6dof" else None, duration_s or default_s, mode=mode)
        every = record_every_ticks(setup, None)
        plain, recorded, size, _ = compare_recording(setup, repeats)
        minutes = n * setup.flown.simulation.duration_s / 60.0
        per_minute = size / minutes / 2**20
        overhead = recorded.cpu_s / plain.cpu_s - 1.0
        what = f"{n} x {aircraft}" if mode == "6dof" else f"{n} x unicycle"
        out(f"  {what}, {setup.flown.simulation.duration_s:g} s, recorded at {setup.rates.tick_hz / every:g} Hz (the default)")
        out(f"    plain     {plain.cpu_s:8.3f} s CPU ({plain.wall_s:.3f} s wall)")
        out(f"    recorded  {recorded.cpu_s:8.3f} s CPU ({recorded.wall_s:.3f} s wall)   {overhead * 100:+.1f} % CPU  "
            f"(target <= {RECORD_OVERHEAD_TARGET * 100:g} %: {verdict(overhead <= RECORD_OVERHEAD_TARGET)})")
        out(f"    size      {size / 2**20:8.2f} MiB = {per_minute:.3f} MiB per agent-minute  "
            f"(target <= {RECORD_SIZE_TARGET_MIB:g}: {verdict(per_minute <= RECORD_SIZE_TARGET_MIB)})")
        results.append((mode, n, plain.cpu_s, recorded.cpu_s, per_minute))
    return results


# --- 6-DOF ------------------------------------------------------------------------------


def bare_seconds(setup) -> Clock:
    """The same FDMs stepped on the harness's schedule (aircraft-major blocks of one
    law step), with nothing else: no autopilot, reads, writes, law or metrics."""
    from harness.sim.worlds import SixDofWorld

    world = SixDofWorld(setup, autopilot=False)
    block = setup.rates.law_every_ticks
    with Clock() as clock:
        for _ in range(setup.rates.duration_ticks // block):
            world.fleet.step(block)
    return clock


def world_seconds(setup, io: bool) -> Clock:
    """The harness's 6-DOF world alone under a constant command: the FDMs with their
    autopilot systems, and with ``io`` the law step's command and state read as well."""
    from harness.sim.worlds import SixDofWorld

    world = SixDofWorld(setup)
    block = setup.rates.law_every_ticks
    u, v = np.zeros(setup.agents.n), setup.agents.v_max_mps
    world.fleet.command(u, v)
    with Clock() as clock:
        for _ in range(setup.rates.duration_ticks // block):
            if io:
                world.fleet.fly(u, v, block)
            else:
                world.fleet.step(block)
    return clock


def harness_seconds(setup) -> Clock:
    """The harness's loop (law, monitors, the world under its commands), without the fleet's
    model load and trim, which the other columns exclude too."""
    from harness.sim.loop import simulate

    result = simulate(setup, "6dof")
    if result.failure is not None:
        raise RuntimeError(f"benchmark run failed: {result.failure}")
    return Clock.of_loop(result)


def bench_6dof(sizes=None, aircraft=None, duration_s: float = 30.0, repeats: int = 3, out=print):
    """Bare stepping against the full harness, with the cost between them split in
    three: the autopilot systems (inside JSBSim), the law step's command and state
    read, and the rest (law, sensing, metrics: Python). Shares are of bare CPU time."""
    sizes = sizes or (1, 10, 50)
    fleet = (aircraft,) if aircraft else AIRCRAFT
    out(f"6-DOF benchmark: {', '.join(fleet)}; {duration_s:g} s simulated per run, FDM 120 Hz, law 20 Hz, best of {repeats}, "
        "the four runs alternating; CPU time (wall in brackets)")
    out("  world: the FDMs with their autopilots and the state I/O, no law (the floor of a loop through JSBSim's Python bindings)")
    ratios = {}
    for kind in fleet:
        out(f"{kind}:")
        out(f"{'aircraft':>8}  {'bare s':>14}  {'harness s':>14}  {'ratio':>5}  {'world':>5}  {'bare us/ac-tick':>15}  "
            f"{'autopilot':>9}  {'state I/O':>9}  {'law+metrics':>11}  (shares of bare)  target")
        harness_seconds(bench_setup(2, kind, 0.5))  # untimed: first calls and lazy imports
        for n in sizes:
            setup = bench_setup(n, kind, duration_s)
            times = {"bare": [], "autopilot": [], "io": [], "harness": []}
            for _ in range(repeats):
                times["bare"].append(bare_seconds(setup))
                times["autopilot"].append(world_seconds(setup, io=False))
                times["io"].append(world_seconds(setup, io=True))
                times["harness"].append(harness_seconds(setup))
            fastest = {k: best(v) for k, v in times.items()}
            b, ap, io, h = (fastest[k].cpu_s for k in ("bare", "autopilot", "io", "harness"))
            ratios[(kind, n)] = h / b
            target = (f"<= {SIXDOF_TARGETS[n]} {verdict(h / b <= SIXDOF_TARGETS[n])} (floor {SIXDOF_FLOOR[n]}, world here {io / b:.2f})"
                      if n in SIXDOF_TARGETS else "-")
            out(
                f"{n:>8}  {b:>6.3f} ({fastest['bare'].wall_s:5.3f})  {h:>6.3f} ({fastest['harness'].wall_s:5.3f})  {h / b:>5.2f}  {io / b:>5.2f}  "
                f"{b / setup.rates.duration_ticks / n * 1e6:>15.2f}  {(ap - b) / b:>+9.2f}  {(io - ap) / b:>+9.2f}  {(h - io) / b:>+11.2f}"
                f"  {'':16}  {target}"
            )
    return ratios


# --- sweep ------------------------------------------------------------------------------


def _children_cpu_s() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def bench_sweep(runs: int = 24, workers: int = 2, base: Path = ROOT / "scenarios" / "paper_five_crossing.toml", out=print):
    """Parallel efficiency of a campaign of 6-DOF runs: the same runs on 1 and on ``workers``
    processes. The speed-up is of wall time (the point of workers); CPU time, of this process
    and of its finished worker processes, is printed beside it to show what the work cost."""
    from harness.campaigns.executors import LocalExecutor
    from harness.campaigns.runner import run_campaign
    from harness.campaigns.sweep import Campaign, digest
    from harness.config.files import read_table

    path = Path(base).resolve()
    campaign = Campaign(
        name="bench", description="", base=path, base_text=str(path), base_table=read_table(path, "scenario"), mode="6dof", seed=1,
        seeds=runs, fixed=(), keys=(), design="single", columns=(), n_points=1, base_digest=digest(path.read_bytes()),
    )
    out(f"sweep benchmark: {runs} x {path.stem} in 6-DOF, on 1 and on {workers} local processes; "
        "the speed-up is of wall time, CPU time (this process + its workers) beside it")
    times, results = {}, {}
    for n in (1, workers):
        children = _children_cpu_s()
        with tempfile.TemporaryDirectory() as tmp, Clock() as clock:
            rows, _ = run_campaign(campaign, Path(tmp), LocalExecutor(n), with_linear=False)  # the runs' speed-up alone
        cpu = clock.cpu_s + _children_cpu_s() - children
        times[n] = clock.wall_s
        results[n] = [(r["min_margin_m"], r["intrusions"]) for r in rows]
        out(f"  {n} worker(s): {times[n]:8.2f} s wall, {cpu:8.2f} s CPU")
    speedup = times[1] / times[workers]
    same = results[1] == results[workers]
    out(f"  speed-up {speedup:.2f} on {workers} workers (target >= {SWEEP_SPEEDUP_TARGET}: {verdict(speedup >= SWEEP_SPEEDUP_TARGET)}; "
        f"wall time, so other load on the machine lowers it); results identical: {same}")
    if not math.isfinite(speedup):
        raise RuntimeError("sweep benchmark: a campaign took no measurable time")
    return speedup


# --- compare ----------------------------------------------------------------------------


def law_step_fleet(n: int, law: str, seed: int = 1):
    """A random airspace of ``n`` unicycles in a :data:`COMPARE_ARENA_M` square, flown by ``law``, frozen
    at its start: (setup, positions, headings, candidate pairs, flying), as a law step of the loop sees them."""
    from harness.campaigns.compare import declared_keys
    from harness.config.scenario import SHARED_LAW_KEYS
    from harness.sim.neighbours import NeighbourFinder

    raw = random_airspace(seed, n, arena_m=COMPARE_ARENA_M(n), tick_rate_hz=120, duration_s=1.0)
    takes = set(SHARED_LAW_KEYS) | set(declared_keys(law))
    raw["law"] = {"kind": law} | {k: v for k, v in raw.get("law", {}).items() if k != "kind" and k in takes}
    setup = prepare_run(scenario_from_table(raw), "unicycle")
    a = setup.agents
    active = np.ones(a.n, dtype=bool)
    finder = NeighbourFinder(a.n)
    sense_range_m = setup.flown.sensing.Rs_m + 2.0 * float(a.radius_m.max())
    pairs = finder.pairs(a.start_m, active, math.inf if finder.dense else sense_range_m)
    return setup, a.start_m.copy(), a.theta0_rad.copy(), pairs, active


def _law_steps(guidance, state, steps: int, first: int) -> Clock:
    _, q, theta, pairs, active = state
    with Clock() as clock:
        for k in range(first, first + steps):
            guidance.command(q, theta, pairs, k, active)
    return clock


REFERENCE_LAWS = ("gyroscopic", "mvp", "orca")  # the literature's laws the 2x target is set for


def _law_alone(guidance, state, steps: int, first: int) -> Clock:
    """The law by itself on the step's perception (its kernel, or its numpy function), ``steps``
    times at successive law steps (a stateful law's state carried on, as when it flies)."""
    from controllers.lawkit import LawInputs

    _, q, theta, pairs, _ = state
    perceived = guidance.perceive(q, theta, pairs, 0)
    theta_t = guidance.target_heading(q)
    n = guidance.agents.n
    period = 1.0 / guidance.law_hz
    if guidance.kernel is not None:
        v_min, v_max, K = guidance.band
        Rs, alpha = guidance.sensor_arrays
        arrays = (np.ascontiguousarray(theta, dtype=float), theta_t, perceived.i.astype(np.int64), perceived.j.astype(np.int64),
                  np.ascontiguousarray(perceived.bearing_rad), np.ascontiguousarray(perceived.distance_m), len(perceived.i), v_min, v_max, K, Rs, alpha,
                  guidance.kernel.params)
        out = (np.empty(n), np.empty(n), np.empty(n))
        # a state of its own, from the start (the flown law steps' times, timed in between, are others)
        kernel, law_state = guidance.kernel.dispatcher, guidance._initial_kernel_state() if guidance.stateful else guidance.kernel_state
        own = (np.ascontiguousarray(perceived.own_heading_rad), np.ascontiguousarray(v_max[perceived.i]))  # measured now, at Vmax
        with Clock() as clock:
            for k in range(first, first + steps):
                kernel(*arrays[:6], *own, *arrays[6:], k * period, period, guidance.radius, v_max, law_state, *out)
        return clock
    setup = guidance.law_setup
    law_state = guidance.initial_state(n, guidance.law_params) if guidance.stateful else None
    with Clock() as clock:
        for k in range(first, first + steps):
            inputs = LawInputs(theta, theta_t, perceived, *guidance.v_band_mps, setup.navigation.K_per_s, setup.sensor, k * period, period,
                               radius_m=guidance.agents.radius_m, speed_mps=guidance.v_band_mps[1], altitude_m=np.zeros(n))
            if guidance.stateful:
                law_state = guidance.law(inputs, guidance.law_params, law_state)[-1]
            else:
                guidance.law(inputs, guidance.law_params)
    return clock


def bench_compare(sizes=None, laws=None, repeats: int = 3, out=print):
    """CPU time of one law step (:meth:`harness.sim.guidance.Guidance.command`: target heading,
    sensing, the law, the command's check) per law, on one frozen fleet state per size, as the
    harness flies it (compiled where the law has a kernel) and as its numpy specification;
    the laws timed alternating in this process, each the best of ``repeats``."""
    from harness.campaigns.compare import PAPER_LAW
    from harness.config.laws import installed_laws
    from harness.output.tables import text_table
    from harness.sim.guidance import Guidance

    laws = list(dict.fromkeys(laws or installed_laws()))
    if PAPER_LAW not in laws:
        laws.insert(0, PAPER_LAW)  # every ratio is to it
    sizes = tuple(sizes or COMPARE_SIZES)
    out(f"compare benchmark: one law step (Guidance.command: target heading, sensing, the law) on a random airspace "
        f"(12 sqrt(N) + 10 m square: denser than the paper's, so that agents sense several others) frozen at its start, best of {repeats}, the laws alternating in this process; CPU us per law step (wall in brackets); "
        f"ratio to {PAPER_LAW} on the same path; target: no reference law ({', '.join(REFERENCE_LAWS)}) above {COMPARE_TARGET:g} x {PAPER_LAW} "
        f"as flown; 'law alone': the law by itself on the step's perception (kernel or numpy function), without the step's sensing")
    results = {}
    for n in sizes:
        states = {law: law_step_fleet(n, law) for law in laws}
        _, _, _, pairs, _ = states[PAPER_LAW]
        guidance = {}
        for law in laws:
            for compiled in (True, False):
                g = Guidance(states[law][0], compiled=compiled)
                _law_steps(g, states[law], 3, 0)  # untimed: compiles or loads kernels, first calls
                guidance[(law, compiled)] = g
        sensed = guidance[(PAPER_LAW, False)].perceive(*states[PAPER_LAW][1:4], 0)
        steps = {}
        for key, g in guidance.items():  # each timing spans at least COMPARE_TIMED_CPU_S
            first = _law_steps(g, states[key[0]], 20, 3)
            steps[key] = int(min(100_000, max(20, COMPARE_TIMED_CPU_S / max(first.cpu_s / 20, 1e-9))))
        clocks = {key: [] for key in guidance}
        alone = {law: [] for law in laws}
        alone_steps = {law: 10 * steps[(law, True)] for law in laws}  # the law alone is a few us: ten times the calls
        for r in range(repeats):
            for key, g in guidance.items():
                clocks[key].append(_law_steps(g, states[key[0]], steps[key], 100 + r * steps[key]))
            for law in laws:
                alone[law].append(_law_alone(guidance[(law, True)], states[law], alone_steps[law], 10_000 + r * alone_steps[law]))
        per_step = {key: (best(c).cpu_s / steps[key], best(c).wall_s / steps[key]) for key, c in clocks.items()}
        alone_s = {law: best(c).cpu_s / alone_steps[law] for law, c in alone.items()}
        out(f"{n} agents in {COMPARE_ARENA_M(n):.0f} m: {len(sensed.i) / n:.1f} sensed per agent on average ({len(pairs[0])} candidate pairs, {len(sensed.i)} perceptions)")
        rows = []
        for law in laws:
            flown, spec = per_step[(law, True)], per_step[(law, False)]
            ratio, spec_ratio = flown[0] / per_step[(PAPER_LAW, True)][0], spec[0] / per_step[(PAPER_LAW, False)][0]
            kernel = guidance[(law, True)].kernel is not None
            alone_ratio = alone_s[law] / alone_s[PAPER_LAW]
            target = f"<= {COMPARE_TARGET:g} {verdict(ratio <= COMPARE_TARGET)}" if law in REFERENCE_LAWS else "-"
            rows.append((law, "kernel" if kernel else "numpy", f"{flown[0] * 1e6:.2f} ({flown[1] * 1e6:.2f})", f"{ratio:.2f}",
                         f"{alone_s[law] * 1e6:.2f}", f"{alone_ratio:.2f}", f"{spec[0] * 1e6:.2f} ({spec[1] * 1e6:.2f})", f"{spec_ratio:.2f}", target))
            results[(law, n)] = (ratio, spec_ratio)
        headers = ("law", "flies", "as flown us/step", "ratio", "law alone us", "ratio", "numpy spec us/step", "ratio", "target")
        for line in text_table(headers, rows):
            out("  " + line)
    out("  (as flown: compiled where the law declares a kernel, else its numpy function; numpy spec: HARNESS_KERNELS=numpy's path;"
        " a law that commands a climb has no kernel)")
    return results


# --- falsify ----------------------------------------------------------------------------

# The shipped cases searched: a file, its fixed overrides, the box. The crossing's margin is
# lowest in a thin corner of its box (shallow crossings, a large miss, a fast heading gain).
FALSIFY_CASES = {
    "crossing_15dps": (
        ROOT / "scenarios" / "encounters" / "crossing.toml", ("agent_defaults.turn_rate_limit_dps=15",),
        ("encounter.angle_deg=10.0:180.0", "encounter.miss_m=0.0:4.0", "law.K_per_s=0.2:1.5", "law.Ra_m=1.0:8.0"),
    ),
    "turn_limited_seed6": (
        ROOT / "tests" / "regressions" / "turn_limited_15dps_seed6.toml", (),
        ("agent_defaults.turn_rate_limit_dps=15.0:90.0", "agents[0].heading_deg=200.0:290.0", "agents[1].heading_deg=0.0:90.0",
         "agents[2].heading_deg=-45.0:45.0", "law.Ra_m=1.0:8.0"),
    ),
}
# "Within 5 %" of the best known: margin <= best + 0.05 (m_ref - best), 5 % of the way from the best known
# to m_ref, the median margin of all the random evaluations of the case (a typical point of the box).
# The margin's zero is the requirement's boundary, not a natural origin, so a target relative to |best|
# is ill-conditioned (0.005 m at best +0.097, 0.1 m at best -2.0); the objective's spread over the box
# is the scale. The median over every random evaluation (not over each seed's lowest) estimates a
# property of the box alone: neither method's performance nor the budget moves it.
FALSIFY_WITHIN = 0.05


def falsify_target(best: float, reference: float) -> float:
    """The margin "within 5 %" of ``best``: 5 % of the way from it to ``reference`` (the box's median margin)."""
    return best + FALSIFY_WITHIN * (reference - best)


def runs_to(values, target: float) -> float:
    """The 1-based evaluation at which ``values`` first reach ``target`` or below; inf if they never do."""
    for i, v in enumerate(values):
        if v <= target:
            return float(i + 1)
    return math.inf


def expected_runs(runs: list[float], budget: int) -> float:
    """The expected running time (BBOB's ERT): the runs spent over all seeds, a seed that never reached
    the target counting its whole budget, over the number of seeds that reached it; inf if none did."""
    reached = [r for r in runs if math.isfinite(r)]
    return (sum(reached) + budget * (len(runs) - len(reached))) / len(reached) if reached else math.inf


def _ert_cell(runs: list[float], budget: int) -> str:
    ert = expected_runs(runs, budget)
    reached = sum(math.isfinite(r) for r in runs)
    shown = f"> {budget * len(runs)}" if not math.isfinite(ert) else f"{ert:.0f}"
    return f"{shown} ({reached}/{len(runs)} seeds)"


def _ratio_text(what: str, runs: dict, budget: int) -> tuple[float, str]:
    """ERT of random over ERT of CMA-ES; a bound when random never reached the target."""
    cm, rm = (expected_runs(runs[m], budget) for m in ("cmaes", "random"))
    if not math.isfinite(cm):
        return math.nan, f"{what}: CMA-ES never reached it within {budget} runs: no ratio"
    if not math.isfinite(rm):
        bound = budget * len(runs["random"]) / cm  # random's ERT exceeds every run it spent
        return bound, f"{what}, ERT random / CMA-ES: > {bound:.1f} (random never reached it: a lower bound)"
    return rm / cm, f"{what}, ERT random / CMA-ES: {rm / cm:.1f}"


def bench_falsify(runs: int = 300, repeats: int = 5, workers: int = 1, cases=None, out=print):
    """CMA-ES against seeded random sampling at equal budget, ``repeats`` seeds each, on shipped cases:
    the lowest margin each finds, and the runs each needs to come within 5 % of the best known (the
    lowest margin any run of this benchmark found, on that case; 5 % of the way from it to the median
    margin of the random evaluations: :func:`falsify_target`) and to a violation, as expected
    running times (BBOB's ERT: the runs spent over all seeds, unsuccessful seeds counting their whole
    budget, over the seeds that succeeded); CPU time (this process and its finished workers) beside wall time."""
    from harness.campaigns.executors import LocalExecutor
    from harness.search.falsify import load_falsification, run_falsification

    cases = {k: v for k, v in FALSIFY_CASES.items() if cases is None or k in cases}
    out(f"falsify benchmark: CMA-ES against random sampling, budget {runs} runs, seeds 0-{repeats - 1}, unicycle, "
        f"{workers} worker(s); 'within 5 %': margin <= best + {FALSIFY_WITHIN:g} (m_ref - best), best = the lowest margin any run of "
        "the benchmark found on the case, m_ref = the median margin of all its random evaluations; "
        "ERT: runs spent over all seeds / seeds that reached it")
    ratios = {}
    for case, (path, sets, over) in cases.items():
        if not path.is_file():
            out(f"  {case}: {path} is not here (a source tree has it): skipped")
            continue
        found: dict[str, list] = {}
        with tempfile.TemporaryDirectory() as tmp:
            for method in ("cmaes", "random"):
                for seed in range(repeats):
                    f = load_falsification(path, over, "margin", runs, method, seed, None, "unicycle", sets, (), tmp, f"{method}_{seed}")
                    children = _children_cpu_s()
                    with Clock() as clock:
                        outcome = run_falsification(f, LocalExecutor(workers))
                    cpu = clock.cpu_s + _children_cpu_s() - children
                    values = [e.objective if not math.isnan(e.objective) else math.inf for e in outcome.result.evaluations]
                    found.setdefault(method, []).append((values, cpu, clock.wall_s))
                    unit = outcome.unit  # the runs' length unit: paper units for these unicycle cases
        best = min(min(v) for rows in found.values() for v, _, _ in rows)
        reference = float(np.median([x for v, _, _ in found["random"] for x in v if math.isfinite(x)]))
        target = falsify_target(best, reference)
        out(f"\n  {case} ({path.name}{', ' + ', '.join(sets) if sets else ''}; over {', '.join(over)}): "
            f"best known {unit.text(best, '+.4f')}; m_ref, the median of the random evaluations, {unit.text(reference, '+.4f')}; "
            f"target <= {unit.text(target, '+.4f')}, best + {unit.text(target - best, '.4f')}")
        if unit.note():
            out(f"    ({unit.note()})")
        headers = ["method", f"best margin: median (range), {unit.name}", "ERT to within 5 %", "ERT to a violation", "CPU s", "wall s"]
        table, to_target, to_violation = [], {}, {}
        for method, rows in found.items():
            bests = [min(v) for v, _, _ in rows]
            to_target[method] = [runs_to(v, target) for v, _, _ in rows]
            to_violation[method] = [runs_to(v, -math.ulp(0.0)) for v, _, _ in rows]  # the first margin below zero
            table.append([
                method, f"{np.median(bests):+.3f} ({min(bests):+.3f} to {max(bests):+.3f})", _ert_cell(to_target[method], runs),
                _ert_cell(to_violation[method], runs), f"{sum(c for _, c, _ in rows):.1f}", f"{sum(w for _, _, w in rows):.1f}",
            ])
        from harness.output.tables import text_table

        for line in text_table(headers, table):
            out("    " + line)
        medians = {m: float(np.median([min(v) for v, _, _ in rows])) for m, rows in found.items()}
        out(f"    median lowest margin: CMA-ES {unit.text(medians['cmaes'] - medians['random'])} against random sampling at {runs} runs")
        ratios[case], text = _ratio_text("runs to within 5 %", to_target, runs)
        out(f"    {text}")
        if all(math.isfinite(r) for r in to_violation["cmaes"]):
            needed = int(max(to_violation["cmaes"]))
            hits = sum(r <= needed for r in to_violation["random"])
            out(f"    {_ratio_text('runs to a violation', to_violation, runs)[1]}; CMA-ES found one within {needed} runs with every seed, "
                f"random sampling within {needed} runs with {hits} of {repeats}")
    return ratios
