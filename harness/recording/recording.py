"""One run's ``.rrd``: its stream, its default layout, and a close that leaves it complete.

Layout of the recording (local ENU, ``RIGHT_HAND_Z_UP`` on ``/world``; z is the altitude),
for a fleet of up to ``DENSE_MAX_AGENTS`` (64) agents:

    /world/aircraft/<id>          pose (translation + attitude quaternion, xyzw);
                                  child ``shape``: a planform drawn at the collision radius
    /world/zones/<id>             collision-radius cylinder, coloured free / avoiding / intruded
    /world/sensors/<id>           sensor wedge (range Rs + r, field of view +-alpha_s), yaw only
    /world/trails/<id>            a segment per trail point; the layout shows the last
                                  ``TRAIL_FRACTION`` of the run (a visible time range)
    /world/paths/<id>             the whole flown path (written at the end)
    /world/routes/<id>            planned route and waypoints
    /world/ghosts/...             twin runs: the unicycle world, drawn translucent
    /plots/separation/<a>-<b>     horizontal distance per pair, with ``required`` = r_a + r_b
    /plots/{bank,speed,turn_rate,altitude,avoidance_weight}/<id>[/cmd]
    /events                       text log: intrusion start/end, arrival, limit onsets, failure
    /pairs/<a>-<b>                state timeline: clear / sensed / avoid only / intrusion

and for a larger fleet, a constant number of entities whatever its size (per agent and
law step: ``timeseries.parquet``):

    /world/fleet                  every agent flying, a point of the collision radius,
                                  coloured free / avoiding / intruded
    /world/trails                 the agents' trail points (visible time range as above)
    /world/paths, /world/routes   every flown path (at the end); every route and its waypoints
    /plots/fleet/{min_margin,flying,avoiding,intruded}
                                  smallest margin in the fleet; how many agents are in each state
    /events                       as above

The recording's ``recording`` property holds the rate recorded, the layout and the trail.
Agent ids hold no "-" (the schema refuses it), so every pair's name is unambiguous.
Time is the ``sim_time`` timeline (seconds, from integer ticks) plus a ``tick``
sequence; there is no wall-clock time. The file is written under a temporary
name (``recording.rrd.<writer>.partial``) and given its final name only once the
stream is closed with its footer, so a name that looks complete always holds a
complete file.
"""

import os
from pathlib import Path

import rerun as rr
import rerun.blueprint as rrb

from harness.config.schema import to_table
from harness.output.files import PARTIAL, signals_held, unique_name
from harness.recording.geometry import sim_time
from harness.sim.neighbours import DENSE_MAX_AGENTS

APP_ID = "deconfliction-harness"
NAME = "recording.rrd"
TRAIL_FRACTION = 0.2  # trails show this fraction of the run behind the cursor


def is_fleet(n_agents: int) -> bool:
    """Whether a fleet is drawn with fleet-level entities (beyond the dense pair search's size)."""
    return n_agents > DENSE_MAX_AGENTS


def trail_entities(ids, twin: bool) -> list[str]:
    """Every entity holding trail points: the viewer shows each over a trailing time range."""
    prefixes = ["/world", "/world/ghosts"] if twin else ["/world"]
    if is_fleet(len(ids)):
        return [f"{p}/trails" for p in prefixes]
    return [f"{p}/trails/{agent}" for p in prefixes for agent in ids]


def blueprint(mode: str, trails=(), trail_s: float = 0.0, fleet: bool = False):
    """The default layout: 3-D view (``trails`` shown over the last ``trail_s``), events and
    pair states, time-series grid (fleet-wide figures for a large fleet)."""
    recent = rrb.VisibleTimeRanges(
        timeline="sim_time", start=rrb.TimeRangeBoundary.cursor_relative(seconds=-trail_s), end=rrb.TimeRangeBoundary.cursor_relative()
    )
    space = rrb.Spatial3DView(origin="/world", name="airspace (ENU)", overrides={path: recent for path in trails})
    if fleet:
        plots = [
            rrb.TimeSeriesView(origin="/plots/fleet/min_margin", name="smallest margin in the fleet (m; below 0: intrusion)"),
            rrb.TimeSeriesView(contents=["/plots/fleet/flying", "/plots/fleet/avoiding", "/plots/fleet/intruded"], name="agents flying, avoiding, intruded"),
        ]
        return rrb.Blueprint(
            rrb.Horizontal(
                rrb.Vertical(space, rrb.TextLogView(origin="/events", name="events"), row_shares=[3, 1]),
                rrb.Grid(*plots),
                column_shares=[3, 2],
            ),
            rrb.TimePanel(timeline="sim_time"),
        )
    plots = [
        rrb.TimeSeriesView(origin="/plots/separation", name="separation (m) and required"),
        rrb.TimeSeriesView(origin="/plots/turn_rate", name="turn rate: achieved and commanded (rad/s)"),
        rrb.TimeSeriesView(origin="/plots/speed", name="speed: achieved and commanded (m/s)"),
        rrb.TimeSeriesView(origin="/plots/avoidance_weight", name="avoidance weight max_j w_ij"),
    ]
    if mode != "unicycle":
        plots += [
            rrb.TimeSeriesView(origin="/plots/bank", name="bank (rad)"),
            rrb.TimeSeriesView(origin="/plots/altitude", name="altitude (m)"),
        ]
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                space,
                rrb.Horizontal(
                    rrb.TextLogView(origin="/events", name="events"),
                    rrb.StateTimelineView(origin="/pairs", name="pair states"),
                ),
                row_shares=[3, 1],
            ),
            rrb.Grid(*plots),
            column_shares=[3, 2],
        ),
        rrb.TimePanel(timeline="sim_time"),
    )


class Recording:
    """One ``.rrd`` for one run (both worlds of a twin run)."""

    def __init__(self, directory: Path, setup, record_every_ticks: int):
        directory = Path(directory)
        self.final_path = directory / NAME
        directory.mkdir(parents=True, exist_ok=True)
        self.partial_path = directory / (unique_name(NAME) + PARTIAL)
        self.setup = setup
        self.mode = setup.mode
        self.record_every_ticks = record_every_ticks
        self.tick_rate_hz = setup.rates.tick_hz
        self.closed_as: Path | None = None
        s = setup.flown
        fleet, twin = is_fleet(setup.agents.n), len(setup.worlds) > 1
        self.trail_s = TRAIL_FRACTION * s.simulation.duration_s
        # send_properties=False: no wall-clock start time in the file (the name is sent below)
        self.stream = rr.RecordingStream(APP_ID, recording_id=f"{s.name}-{self.mode}-seed{s.seed}", send_properties=False)
        self.stream.set_log_time_enabled(False)  # sim_time and tick only: no wall-clock timeline
        self.stream.save(str(self.partial_path), default_blueprint=blueprint(self.mode, trail_entities(setup.agents.ids, twin), self.trail_s, fleet))
        self.stream.send_recording_name(f"{s.name} ({self.mode})")
        # what was recorded, from the start (an interrupted recording says so too)
        self.stream.send_property("recording", rr.AnyValues(
            rate_hz=self.tick_rate_hz / record_every_ticks, every_ticks=record_every_ticks, layout="fleet" if fleet else "per agent", trail_s=self.trail_s,
        ))
        self.stream.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        self.event(0, f"run started: {s.name}, mode {self.mode}, seed {s.seed}")
        self.worlds: list = []  # WorldRecorders writing to this recording

    def event(self, tick: int, text: str, level=rr.TextLogLevel.INFO):
        self.stream.set_time("sim_time", duration=sim_time(tick, self.tick_rate_hz))
        self.stream.set_time("tick", sequence=tick)
        self.stream.log("events", rr.TextLog(text, level=level))

    def properties(self, summary):
        """The run's identity, the law's parameters and the headline, as recording properties."""
        s = self.setup.flown
        self.stream.send_property(
            "scenario",
            rr.AnyValues(name=s.name, mode=self.mode, seed=s.seed, law=s.law.kind, duration_s=s.simulation.duration_s),
        )
        self.stream.send_property(
            "law",
            rr.AnyValues(**{  # the law's own parameters (roelofsen2015: Ra_m) beside the shared ones
                "K_per_s": s.law.K_per_s, "Kp": s.law.Kp, "Rp_m": s.law.Rp_m, **to_table(s.law.params), "Rs_m": s.sensing.Rs_m,
                "alpha_s_deg": s.sensing.alpha_s_deg, "sensing_rate_hz": s.sensing.rate_hz,
            }),
        )
        headline = {
            "min_separation_m": summary.min_separation_m, "min_margin_m": summary.min_margin_m,
            "intrusions": summary.intrusions, "all_arrived": summary.all_arrived, "status": summary.status,
        }
        self.stream.send_property("headline", rr.AnyValues(**{k: v for k, v in headline.items() if v is not None}))

    def close(self, ended_by: str | None = None) -> Path:
        """Flush, write the footer, and only then give the file its final name.

        A run cut short (``ended_by`` = "interrupted" or "error") keeps its
        complete-but-short recording as ``recording.<ended_by>.rrd``. SIGINT and
        SIGTERM wait until the file is closed and named (a second Ctrl-C cannot
        cut the footer off). Returns the file's final path."""
        with signals_held():
            for world in self.worlds:
                world.flush()  # what was flown so far (nothing after a world's finish)
            if ended_by is not None:
                self.event(self._last_tick(), f"run {ended_by}", rr.TextLogLevel.CRITICAL)
            self.stream.flush()
            self.stream.disconnect()
            target = self.final_path if ended_by is None else self.final_path.with_name(f"recording.{ended_by}.rrd")
            try:
                os.replace(self.partial_path, target)
            except OSError:
                self.partial_path.unlink(missing_ok=True)  # no name for it: leave nothing half-named behind
                raise
            self.closed_as = target
        return target

    def _last_tick(self) -> int:
        return max((w.last_tick for w in self.worlds), default=0)
