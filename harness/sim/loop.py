"""The lockstep loop: one explicit order of operations per law step.

Per law step (every ``tick_rate / sensing.rate`` ticks; integer ``tick``,
time ``tick / tick_rate``, never accumulated):
  1. the world reports the state of all agents, and is checked for divergence;
  2. the monitors observe the interval since the last step, then every
     candidate pair's closest approach over it;
  3. waypoint acceptance: agents that reach their destination leave the
     airspace; when none is left, the run ends;
  4. sensing and the law give the (u, v) command (and a climb rate, if the
     law gives one); the world applies its envelope to it, once, and holds it;
  5. the time series takes its rows (a recorder reads them in blocks, and
     samples between law steps when it records faster); the world advances
     to the next law step (the 6-DOF world runs its autopilot at its own rate
     and every FDM each tick).
The state at the end of the duration is observed too, so samples cover it; a
failing step's state is a row of the time series (without a command).

The stages run compiled where they can (:mod:`harness.sim.kernels`; a law
with a kernel), a dense unicycle run flies this loop as one compiled call
(:mod:`harness.sim.compiled_loop`), a dense 6-DOF run as one compiled call per
law step between the fleet's (:mod:`harness.sim.compiled_sixdof`);
``HARNESS_KERNELS=numpy`` flies the numpy
specification. All three give the same numbers bit for bit.
"""

import math
import time
from dataclasses import dataclass

import numpy as np

from aircraft.jsbsim_fleet import SetupError
from harness.results.summary import Failure
from harness.sim.agents import AgentMonitor
from harness.sim.approach import ApproachLog
from harness.sim.guidance import Command, Guidance, LawFailure
from harness.sim.neighbours import NeighbourFinder
from harness.sim.separation import SeparationMonitor
from harness.sim.setup import WORLDS, RunSetup
from harness.sim.timeseries import NoSeries, SeriesCollector
from harness.sim.volumes import VolumeMonitor
from harness.sim.worlds import Observation, make_world


@dataclass(frozen=True, eq=False)
class Interval:
    """What happened between two law steps, as every monitor reads it."""

    ticks: int
    active: np.ndarray  # agents flying during it
    u_cmd_rad_s: np.ndarray  # the law's command, held
    v_cmd_mps: np.ndarray
    u_applied_rad_s: np.ndarray  # the command within the turn-rate envelope: what a perfect plant flies
    turn_rate_limit_rad_s: np.ndarray  # the envelope's limit when it was applied
    limited_ticks: np.ndarray  # ticks the envelope (or, in 6-DOF, the bank limit) cut the command
    step_m: np.ndarray  # horizontal distance flown
    obs: Observation  # the state at its end
    bank_over_limit_frames: np.ndarray | None = None  # 6-DOF: frames with |bank| above the bank limit
    bank_peak_rad: np.ndarray | None = None  # 6-DOF: largest |bank| over it


class Trace:
    """Time histories at law steps (for tests, plots and twin runs): arrays (steps, N)."""

    FIELDS = ("position_m", "theta_rad", "theta_t_rad", "speed_cmd_mps", "turn_rate_cmd_rad_s", "w_max", "active")

    def __init__(self):
        self.tick: list[int] = []
        self._rows = {name: [] for name in self.FIELDS}

    def add(self, tick: int, obs: Observation, command: Command, active):
        self.tick.append(tick)
        values = (obs.position_m, obs.theta_rad, command.theta_t_rad, command.v_mps, command.u_rad_s, command.w_max, active)
        for name, value in zip(self.FIELDS, values):
            self._rows[name].append(np.array(value))

    def __getattr__(self, name):
        if name in Trace.FIELDS:
            return np.array(self._rows[name])
        raise AttributeError(name)


class NoTrace:
    def add(self, *args):
        pass


class NullRecorder:
    """Records nothing: what a run without a recording is handed, so the loop has no branches."""

    def __init__(self, every_ticks: int):
        self.every_ticks = every_ticks

    def sample(self, tick, obs, active, command):
        pass

    def events(self, tick, separation):
        separation.events.clear()

    def arrived(self, tick, newly):
        pass

    def failed(self, tick, failure):
        pass

    def finish(self):
        pass


@dataclass(frozen=True, eq=False)
class WorldRun:
    """One world's flight: its monitors, as the summary reads them."""

    kind: str
    setup: RunSetup
    separation: SeparationMonitor
    agents: AgentMonitor
    world_metrics: object  # the world's own monitor (6-DOF: InnerLoopMonitor)
    failure: Failure | None
    ended_tick: int
    ended_by: str
    trace: Trace | None
    loop_wall_s: float = 0.0  # wall time of the loop alone (benchmarks; never in a summary)
    loop_cpu_s: float = 0.0  # CPU time of this process over the loop alone (benchmarks)
    volumes: VolumeMonitor | None = None  # the named volumes checked (None: none)


def reversal_threshold_rad_s(setup: RunSetup):
    """The swing a turn command must make, each way, for its turning point to count as a
    reversal: K x the blocked test's heading error (the navigation term's answer to a 5 deg
    error), so that route-keeping wiggles do not count."""
    return setup.law.navigation.K_per_s * math.radians(setup.flown.blocked.heading_error_min_deg)


def simulate(setup: RunSetup, kind: str, recorder=None, progress=None, trace: bool = False, series=None) -> WorldRun:
    """Fly the run's scenario in one world (``kind``: "unicycle" or "6dof").

    A ``recorder`` (:class:`harness.recording.world.WorldRecorder`) gets the
    time series' blocks (law-rate samples), a sample every ``recorder.every_ticks``
    ticks between law steps when it records faster than the law, and the run's
    events; a ``series`` sink (:mod:`harness.results.timeseries`) gets this
    world's rows of the time series, one per agent and law step."""
    if kind not in WORLDS:
        raise ValueError(f"world {kind!r}: expected one of {', '.join(WORLDS)}")
    from harness.sim import kernels

    path = kernels.path()
    compiled = path != "numpy"
    rates, a = setup.rates, setup.agents
    step_ticks = rates.law_every_ticks  # samples at the law rate; worlds step finer in between
    records = recorder is not None
    recorder = recorder or NullRecorder(step_ticks)
    history = Trace() if trace else NoTrace()
    consumers = (recorder.block,) if hasattr(recorder, "block") else ()
    # the named volumes (in the world heading the summary) read the rows every path builds
    volumes = VolumeMonitor(a.ids, setup.volumes, rates.tick_hz) if setup.volumes and kind == setup.worlds[0] else None
    if volumes is not None:
        consumers += (volumes.block,)
    # without a series the rows are the recorder's: only the fields it draws, in blocks it can hold
    needs, block_steps = getattr(recorder, "needs", None), getattr(recorder, "block_steps", None)
    wanted = series is not None or records or volumes is not None
    rows = SeriesCollector(setup, kind, series, consumers, needs, block_steps, recorder.every_ticks) if wanted else NoSeries()
    agents = AgentMonitor(a.n, rates.law_hz, setup.flown.blocked, reversal_threshold_rad_s(setup), compiled=compiled)
    try:
        world = make_world(setup, kind, compiled)
    except SetupError as exc:
        failure = Failure(exc.agent, 0.0, exc.cause)
        recorder.failed(0, failure)
        separation = SeparationMonitor(a.ids, a.radius_m, rates.tick_hz, half_height_m=a.half_height_m)
        return WorldRun(kind, setup, separation, agents, None, failure, 0, "failure", history if trace else None, volumes=volumes)
    approach = ApproachLog(a.n, world.limit_name, a.v_min_mps, compiled=compiled)
    separation = SeparationMonitor(a.ids, a.radius_m, rates.tick_hz, approach_m=setup.approach_m, approach_log=approach, half_height_m=a.half_height_m)
    world_metrics = world.monitor(setup)
    guidance = Guidance(setup, compiled=compiled)
    finder = NeighbourFinder(a.n)
    # Dense fleets observe every pair (true minimum separations even for far
    # pairs); large fleets only pairs that could sense each other.
    pair_range_m = math.inf if finder.dense else guidance.sense_range_m
    active = np.ones(a.n, dtype=bool)
    command = guidance.initial()
    failure, previous, ended_by = None, None, "duration"
    report_every_ticks = max(step_ticks, (rates.duration_ticks // 100) // step_ticks * step_ticks)
    started, started_cpu = time.perf_counter(), time.process_time()

    try:
        if path == "compiled" and kind == "6dof" and compiled_sixdof_eligible(kind, guidance, a.n, recorder, step_ticks):
            failure, ended_by, ended_tick = compiled_sixdof_run(setup, world, guidance, agents, approach, world_metrics, separation, rows, recorder,
                                                                progress, report_every_ticks, history if trace else None)
            loop_s = time.perf_counter() - started, time.process_time() - started_cpu
            return _finish(kind, setup, separation, agents, world_metrics, rows, recorder, failure, ended_tick, ended_by, history if trace else None, loop_s,
                           volumes)
        if path == "compiled" and compiled_eligible(kind, guidance, a.n, trace, recorder, step_ticks):
            failure, ended_by, ended_tick = compiled_run(setup, world, guidance, agents, approach, separation, rows, recorder, progress, report_every_ticks)
            loop_s = time.perf_counter() - started, time.process_time() - started_cpu
            return _finish(kind, setup, separation, agents, world_metrics, rows, recorder, failure, ended_tick, ended_by, None, loop_s, volumes)

        for tick in rates.law_ticks():
            obs = world.observe()
            diverged = world.failure(obs)
            if diverged is not None:
                failure = Failure(a.ids[diverged[0]], rates.time_s(tick), diverged[1])
                # the state that ended the run, in the series (no command); its margin over the
                # finite positions only: the separation monitor does not observe this step
                seen = active & np.isfinite(obs.position_m).all(axis=1)
                rows.add(tick, obs, active, finder.pairs(obs.position_m, seen, pair_range_m))
                recorder.failed(tick, failure)
                ended_by = "failure"
                break
            previous = previous or obs
            if tick > previous.tick:
                interval = Interval(
                    tick - previous.tick, active, command.u_rad_s, command.v_mps, world.u_applied, world.turn_rate_limit_rad_s,
                    world.limited_ticks, np.linalg.norm(obs.position_m - previous.position_m, axis=1), obs, **world.interval_extras(),
                )
                for monitor in (agents, approach, world_metrics):
                    monitor.observe_interval(interval)
            pairs = finder.pairs(obs.position_m, active, pair_range_m)
            separation.observe(tick, tick - previous.tick, pairs[0], pairs[1], previous.position_m, obs.position_m, previous.position_3d_m, obs.position_3d_m,
                               previous.altitude_m, obs.altitude_m)
            previous = obs
            flying, observed = active, pairs  # the step's rows read the fleet as the separation monitor saw it
            if tick == rates.duration_ticks:
                rows.add(tick, obs, flying, observed, limited=(world.limited_ticks > 0) & flying)
                break
            newly = guidance.arrivals(obs.position_m, active)
            if newly.any():
                agents.arrived(tick, newly)
                recorder.arrived(tick, newly)
                active = active & ~newly
                if not active.any():  # everyone has left the airspace: nothing left to observe
                    ended_by = "all arrived"
                    rows.add(tick, obs, flying, observed, limited=(world.limited_ticks > 0) & flying)
                    break
                pairs = finder.pairs(obs.position_m, active, pair_range_m)
            try:
                command = guidance.command(obs.position_m, obs.theta_rad, pairs, tick // step_ticks, active, obs.speed_mps, obs.altitude_m)
            except LawFailure as exc:
                failure = Failure(a.ids[exc.agent], rates.time_s(tick), exc.cause)
                rows.add(tick, obs, flying, observed)  # the step the law failed at, without its command
                recorder.failed(tick, failure)
                ended_by = "failure"
                break
            agents.observe_law(active, command)
            history.add(tick, obs, command, active)
            world.command(command.u_rad_s, command.v_mps, command.climb_mps)  # climb None: no vertical command
            limited = (world.limited_ticks > 0) & active
            rows.add(tick, obs, flying, observed, command, world.u_applied, limited)
            recorder.events(tick, separation)
            if recorder.every_ticks < step_ticks:
                held = (active, command)  # the recorder copies what it keeps
                world.advance(step_ticks, on_sample=lambda o: recorder.sample(o.tick, o, *held), sample_every_ticks=recorder.every_ticks)
            else:
                world.advance(step_ticks)
            if progress is not None and tick % report_every_ticks == 0:
                progress(tick / rates.duration_ticks)
    except BaseException:
        rows.finish()  # a run cut short: the steps flown so far still reach the recorder
        raise
    loop_s = time.perf_counter() - started, time.process_time() - started_cpu
    ended_tick = previous.tick if previous is not None else 0
    return _finish(kind, setup, separation, agents, world_metrics, rows, recorder, failure, ended_tick, ended_by, history if trace else None, loop_s,
                   volumes)


def _finish(kind, setup, separation, agents, world_metrics, rows, recorder, failure, ended_tick, ended_by, trace, loop_s, volumes=None) -> WorldRun:
    """Close the monitors, the series and the recorder; the world's run."""
    observed = separation.observed  # before finish(): whether any law step was observed
    separation.finish()
    agents.finish()
    rows.finish()
    if volumes is not None:
        volumes.finish(ended_tick if observed else None)
    world_metrics.finish()
    recorder.events(ended_tick, separation)
    recorder.finish()
    return WorldRun(kind, setup, separation, agents, world_metrics, failure, ended_tick, ended_by, trace, *loop_s, volumes=volumes)


def compiled_eligible(kind, guidance, n_agents, trace, recorder, step_ticks) -> bool:
    from harness.sim.compiled_loop import eligible

    return eligible(kind, guidance, n_agents, trace, recorder, step_ticks)


def compiled_run(*args):
    from harness.sim.compiled_loop import run

    return run(*args)


def compiled_sixdof_eligible(kind, guidance, n_agents, recorder, step_ticks) -> bool:
    from harness.sim.compiled_sixdof import eligible

    return eligible(kind, guidance, n_agents, recorder, step_ticks)


def compiled_sixdof_run(*args):
    from harness.sim.compiled_sixdof import run

    return run(*args)
