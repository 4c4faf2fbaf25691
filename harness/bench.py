"""Benchmarks (``harness bench 6dof``): wall time, measured, never asserted by tests.

Bare JSBSim stepping and the full harness are timed side by side in one
process, on the same aircraft, trimmed the same way, for the same ticks:
bare steps the models as JSBSim ships them (no autopilot system) with their
trim inputs held; the harness flies the law, the autopilots and the metrics.
Setup (model load, trim) is excluded from all. Each figure is the best of
``repeats`` runs, alternating them so that machine noise hits all alike.
"""

import time

import numpy as np

from harness.encounters import random_airspace
from harness.scaling import physical_scenario
from harness.scenario import fleet_of, scenario_from_table
from harness.simulation import simulate
from harness.worlds import SixDofWorld


def bench_scenario(n_aircraft: int, aircraft: str, duration_s: float, seed: int = 1):
    """A random airspace of ``n_aircraft`` at the paper's density, flown for ``duration_s``."""
    raw = random_airspace(seed, n_aircraft, arena_m=20.0 * n_aircraft**0.5 + 20.0, tick_rate_hz=120, duration_s=1.0)
    raw["agent_defaults"]["aircraft"] = aircraft
    paper = scenario_from_table(raw)
    physical = physical_scenario(paper, [])
    ticks = round(duration_s * physical.simulation.tick_rate_hz)
    sim = type(physical.simulation)(duration_s=ticks / physical.simulation.tick_rate_hz, tick_rate_hz=physical.simulation.tick_rate_hz)
    return type(physical)(**{**physical.__dict__, "simulation": sim})


def _seeds(scenario):
    return range(1, len(scenario.agents) + 1)


def bare_seconds(scenario) -> float:
    """The same FDMs stepped on the harness's schedule (aircraft-major blocks of one
    law step), with nothing else: no autopilot, reads, writes, law or metrics."""
    world = SixDofWorld(scenario, fleet_of(scenario), _seeds(scenario), autopilot=False)
    block = scenario.law_every_ticks
    started = time.perf_counter()
    for _ in range(scenario.n_ticks // block):
        world.fleet.step(block)
    return time.perf_counter() - started


def world_seconds(scenario, io: bool) -> float:
    """The harness's 6-DOF world alone under a constant command: the FDMs with their
    autopilot systems, and with ``io`` the law step's command and state read as well."""
    fleet = fleet_of(scenario)
    world = SixDofWorld(scenario, fleet, _seeds(scenario))
    block = scenario.law_every_ticks
    u, v = np.zeros(len(fleet.ids)), fleet.v_max_mps
    world.fleet.command(u, v)
    started = time.perf_counter()
    for _ in range(scenario.n_ticks // block):
        if io:
            world.fleet.fly(u, v, block)
        else:
            world.fleet.step(block)
    return time.perf_counter() - started


def harness_seconds(scenario) -> float:
    result = simulate(scenario, "6dof")
    if result.failure is not None:
        raise RuntimeError(f"benchmark run failed: {result.failure}")
    return result.loop_wall_s


def bench_6dof(sizes=(1, 10, 50), aircraft: str = "c172p", duration_s: float = 30.0, repeats: int = 3, out=print):
    """Bare stepping against the full harness, with the cost between them split in
    three: the autopilot systems (inside JSBSim), the law step's command and state
    read, and the rest (law, sensing, metrics: Python)."""
    out(f"6-DOF benchmark: {aircraft}, {duration_s:g} s simulated per run, FDM 120 Hz, law 20 Hz, best of {repeats}")
    out(f"{'aircraft':>8}  {'bare s':>7}  {'harness s':>9}  {'ratio':>5}  {'bare us/ac-tick':>15}  "
        f"{'autopilot':>9}  {'state I/O':>9}  {'law+metrics':>11}  (shares of bare)")
    for n in sizes:
        scenario = bench_scenario(n, aircraft, duration_s)
        times = {"bare": [], "autopilot": [], "io": [], "harness": []}
        for _ in range(repeats):
            times["bare"].append(bare_seconds(scenario))
            times["autopilot"].append(world_seconds(scenario, io=False))
            times["io"].append(world_seconds(scenario, io=True))
            times["harness"].append(harness_seconds(scenario))
        b, ap, io, h = (min(times[k]) for k in ("bare", "autopilot", "io", "harness"))
        out(
            f"{n:>8}  {b:>7.3f}  {h:>9.3f}  {h / b:>5.2f}  {b / scenario.n_ticks / n * 1e6:>15.2f}  "
            f"{(ap - b) / b:>+9.2f}  {(io - ap) / b:>+9.2f}  {(h - io) / b:>+11.2f}"
        )


def bench_record(n_aircraft: int = 10, aircraft: str = "aerosonde", duration_s: float = 300.0, repeats: int = 2, out=print):
    """Recording cost at the default rate: added wall time and file size per aircraft-minute."""
    import tempfile
    from pathlib import Path

    from harness.recording import Recording
    from harness.run import record_every_ticks, world_recorder

    scenario = bench_scenario(n_aircraft, aircraft, duration_s)
    plain, recorded, size = [], [], 0
    for _ in range(repeats):
        started = time.perf_counter()
        simulate(scenario, "6dof")
        plain.append(time.perf_counter() - started)
        with tempfile.TemporaryDirectory() as tmp:
            started = time.perf_counter()
            recording = Recording(Path(tmp), scenario, "6dof", record_every_ticks(scenario, None))
            simulate(scenario, "6dof", recorder=world_recorder(recording, scenario))
            recording.close()
            recorded.append(time.perf_counter() - started)
            size = (Path(tmp) / "recording.rrd").stat().st_size
    p, r = min(plain), min(recorded)
    per_minute = size / (n_aircraft * scenario.simulation.duration_s / 60.0) / 2**20
    out(f"recording benchmark: {n_aircraft} x {aircraft}, {scenario.simulation.duration_s:g} s, recorded at the law rate ({scenario.sensing.rate_hz} Hz), best of {repeats}")
    out(f"  run without recording {p:8.2f} s")
    out(f"  run with recording    {r:8.2f} s   (+{(r / p - 1) * 100:.1f} %; target <= 10 %)")
    out(f"  recording size        {size / 2**20:8.2f} MiB = {per_minute:.3f} MiB per aircraft-minute (target <= 1)")
    return p, r, per_minute


def bench_sweep(runs: int = 8, workers: int = 2, base: str = "scenarios/paper_five_crossing.toml", out=print):
    """Parallel efficiency of a campaign of 6-DOF runs: the same runs on 1 and on ``workers`` processes."""
    import tempfile
    from pathlib import Path

    from harness.sweep import Campaign, LocalExecutor, digest, run_campaign

    path = Path(base).resolve()
    campaign = Campaign(
        name="bench", description="", base=path, mode="6dof", seed=1, seeds=runs, fixed=(), keys=(),
        design="single", points=((),), base_digest=digest(path.read_bytes()),
    )
    out(f"sweep benchmark: {runs} x {path.stem} in 6-DOF, on 1 and on {workers} local processes")
    times = {}
    results = {}
    for n in (1, workers):
        with tempfile.TemporaryDirectory() as tmp:
            started = time.perf_counter()
            rows, _ = run_campaign(campaign, Path(tmp), LocalExecutor(n))
            times[n] = time.perf_counter() - started
            results[n] = [(r["min_margin_m"], r["intrusions"]) for r in rows]
        out(f"  {n} worker(s): {times[n]:8.2f} s")
    speedup = times[1] / times[workers]
    out(f"  speed-up {speedup:.2f} on {workers} workers (target >= 1.8); results identical: {results[1] == results[workers]}")
    return speedup
