"""Benchmarks (``harness bench``): measured, never asserted by tests.

Bare JSBSim stepping and the full harness are timed side by side in one
process, on the same aircraft, trimmed the same way, for the same ticks:
bare steps the models as JSBSim ships them (no autopilot system) with their
trim inputs held; the harness flies the law, the autopilots and the metrics.
Setup (model load, trim) is excluded from all. Each figure is the best of
``repeats`` runs, alternating them so that machine noise hits all alike; CPU
time (this process) is reported beside wall time, and the comparisons are
ratios of CPU times, which a shared machine disturbs least.
"""

import dataclasses
import tempfile
import time
from pathlib import Path

import numpy as np

from harness.config.encounters import random_airspace
from harness.config.scenario import scenario_from_table
from harness.sim.loop import simulate
from harness.sim.setup import prepare_run
from harness.sim.worlds import SixDofWorld

ROOT = Path(__file__).resolve().parent.parent


class Clock:
    """Wall and CPU time of a block: ``with Clock() as c: ...``, then ``c.wall_s``, ``c.cpu_s``."""

    def __enter__(self):
        self._wall, self._cpu = time.perf_counter(), time.process_time()
        return self

    def __exit__(self, *exc):
        self.wall_s = time.perf_counter() - self._wall
        self.cpu_s = time.process_time() - self._cpu


def bench_setup(n_aircraft: int, aircraft: str, duration_s: float, seed: int = 1):
    """A random airspace of ``n_aircraft`` at the paper's density, flown by aircraft for ``duration_s``."""
    raw = random_airspace(seed, n_aircraft, arena_m=20.0 * n_aircraft**0.5 + 20.0, tick_rate_hz=120, duration_s=1.0)
    raw["agent_defaults"]["aircraft"] = aircraft
    setup = prepare_run(scenario_from_table(raw), "6dof")
    periods = max(1, round(duration_s * setup.rates.law_hz))
    ticks = periods * setup.rates.law_every_ticks
    flown = dataclasses.replace(setup.flown, simulation=dataclasses.replace(setup.flown.simulation, duration_s=ticks / setup.rates.tick_hz))
    return dataclasses.replace(setup, flown=flown, rates=dataclasses.replace(setup.rates, duration_ticks=ticks))


def bare_seconds(setup) -> Clock:
    """The same FDMs stepped on the harness's schedule (aircraft-major blocks of one
    law step), with nothing else: no autopilot, reads, writes, law or metrics."""
    world = SixDofWorld(setup, autopilot=False)
    block = setup.rates.law_every_ticks
    with Clock() as clock:
        for _ in range(setup.rates.duration_ticks // block):
            world.fleet.step(block)
    return clock


def world_seconds(setup, io: bool) -> Clock:
    """The harness's 6-DOF world alone under a constant command: the FDMs with their
    autopilot systems, and with ``io`` the law step's command and state read as well."""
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
    with Clock() as clock:
        result = simulate(setup, "6dof")
    if result.failure is not None:
        raise RuntimeError(f"benchmark run failed: {result.failure}")
    return clock


def bench_6dof(sizes=None, aircraft: str = "aerosonde", duration_s: float = 30.0, repeats: int = 3, out=print):
    """Bare stepping against the full harness, with the cost between them split in
    three: the autopilot systems (inside JSBSim), the law step's command and state
    read, and the rest (law, sensing, metrics: Python). Shares are of bare CPU time."""
    sizes = sizes or (1, 10, 50)
    out(f"6-DOF benchmark: {aircraft}, {duration_s:g} s simulated per run, FDM 120 Hz, law 20 Hz, best of {repeats}; CPU time (wall in brackets)")
    out(f"{'aircraft':>8}  {'bare s':>14}  {'harness s':>14}  {'ratio':>5}  {'bare us/ac-tick':>15}  "
        f"{'autopilot':>9}  {'state I/O':>9}  {'law+metrics':>11}  (shares of bare)")
    for n in sizes:
        setup = bench_setup(n, aircraft, duration_s)
        times = {"bare": [], "autopilot": [], "io": [], "harness": []}
        for _ in range(repeats):
            times["bare"].append(bare_seconds(setup))
            times["autopilot"].append(world_seconds(setup, io=False))
            times["io"].append(world_seconds(setup, io=True))
            times["harness"].append(harness_seconds(setup))
        best = {k: min(v, key=lambda c: c.cpu_s) for k, v in times.items()}
        b, ap, io, h = (best[k].cpu_s for k in ("bare", "autopilot", "io", "harness"))
        out(
            f"{n:>8}  {b:>6.3f} ({best['bare'].wall_s:5.3f})  {h:>6.3f} ({best['harness'].wall_s:5.3f})  {h / b:>5.2f}  "
            f"{b / setup.rates.duration_ticks / n * 1e6:>15.2f}  {(ap - b) / b:>+9.2f}  {(io - ap) / b:>+9.2f}  {(h - io) / b:>+11.2f}"
        )


def bench_record(sizes=None, aircraft: str = "aerosonde", duration_s: float = 300.0, repeats: int = 2, out=print):
    """Recording cost at the default rate: added CPU time and file size per aircraft-minute."""
    from harness.recording.recording import Recording
    from harness.recording.world import WorldRecorder

    results = []
    for n in sizes or (10,):
        setup = bench_setup(n, aircraft, duration_s)
        plain, recorded, size = [], [], 0
        for _ in range(repeats):
            plain.append(harness_seconds(setup))
            with tempfile.TemporaryDirectory() as tmp, Clock() as clock:
                recording = Recording(Path(tmp), setup, setup.rates.law_every_ticks)
                simulate(setup, "6dof", recorder=WorldRecorder(recording, setup))
                recording.close()
                size = (Path(tmp) / "recording.rrd").stat().st_size
            recorded.append(clock)
        p, r = min(plain, key=lambda c: c.cpu_s), min(recorded, key=lambda c: c.cpu_s)
        per_minute = size / (n * setup.flown.simulation.duration_s / 60.0) / 2**20
        out(f"recording benchmark: {n} x {aircraft}, {setup.flown.simulation.duration_s:g} s, recorded at the law rate ({setup.rates.law_hz} Hz), best of {repeats}")
        out(f"  run without recording {p.cpu_s:8.2f} s CPU ({p.wall_s:.2f} s wall)")
        out(f"  run with recording    {r.cpu_s:8.2f} s CPU ({r.wall_s:.2f} s wall)   (+{(r.cpu_s / p.cpu_s - 1) * 100:.1f} % CPU; target <= 10 %)")
        out(f"  recording size        {size / 2**20:8.2f} MiB = {per_minute:.3f} MiB per aircraft-minute (target <= 1)")
        results.append((p.cpu_s, r.cpu_s, per_minute))
    return results


def bench_sweep(runs: int = 24, workers: int = 2, base: Path = ROOT / "scenarios" / "paper_five_crossing.toml", out=print):
    """Parallel efficiency of a campaign of 6-DOF runs: the same runs on 1 and on ``workers`` processes (wall time:
    the point is the parallel speed-up)."""
    from harness.campaigns.executors import LocalExecutor
    from harness.campaigns.runner import run_campaign
    from harness.campaigns.sweep import Campaign, digest
    from harness.config.files import read_table

    path = Path(base).resolve()
    campaign = Campaign(
        name="bench", description="", base=path, base_text=str(path), base_table=read_table(path, "scenario"), mode="6dof", seed=1,
        seeds=runs, fixed=(), keys=(), design="single", columns=(), n_points=1, base_digest=digest(path.read_bytes()),
    )
    out(f"sweep benchmark: {runs} x {path.stem} in 6-DOF, on 1 and on {workers} local processes")
    times, results = {}, {}
    for n in (1, workers):
        with tempfile.TemporaryDirectory() as tmp, Clock() as clock:
            rows, _ = run_campaign(campaign, Path(tmp), LocalExecutor(n), with_linear=False)  # the runs' speed-up alone
        times[n] = clock.wall_s
        results[n] = [(r["min_margin_m"], r["intrusions"]) for r in rows]
        out(f"  {n} worker(s): {times[n]:8.2f} s wall")
    speedup = times[1] / times[workers]
    out(f"  speed-up {speedup:.2f} on {workers} workers (target >= 1.8); results identical: {results[1] == results[workers]}")
    return speedup
