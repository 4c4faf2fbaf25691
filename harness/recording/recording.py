"""One run's ``.rrd``: its stream, its default layout, and a close that leaves it complete.

Layout of the recording (local ENU, ``RIGHT_HAND_Z_UP`` on ``/world``):

    /world/aircraft/<id>          pose (translation + attitude quaternion, xyzw);
                                  child ``shape``: a planform drawn at the collision radius
    /world/zones/<id>             collision-radius cylinder, coloured free / avoiding / intruded
    /world/sensors/<id>           sensor wedge (range Rs + r, field of view +-alpha_s), yaw only
    /world/trails/<id>            the last ``TRAIL_FRACTION`` of the run behind each aircraft
    /world/paths/<id>             the whole flown path (written at the end)
    /world/routes/<id>            planned route and waypoints
    /world/ghosts/...             twin runs: the unicycle world, drawn translucent
    /plots/separation/<a>-<b>     horizontal distance per pair, with ``required`` = r_a + r_b
    /plots/{bank,speed,turn_rate,altitude,avoidance_weight}/<id>[/cmd]
    /events                       text log: intrusion start/end, arrival, limit onsets, failure
    /pairs/<a>-<b>                state timeline: clear / sensed / avoid only / intrusion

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

APP_ID = "deconfliction-harness"
NAME = "recording.rrd"


def blueprint(mode: str):
    """The default layout: 3-D view, events and pair states, time-series grid."""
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
                rrb.Spatial3DView(origin="/world", name="airspace (ENU)"),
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
        # send_properties=False: no wall-clock start time in the file (the name is sent below)
        self.stream = rr.RecordingStream(APP_ID, recording_id=f"{s.name}-{self.mode}-seed{s.seed}", send_properties=False)
        self.stream.set_log_time_enabled(False)  # sim_time and tick only: no wall-clock timeline
        self.stream.save(str(self.partial_path), default_blueprint=blueprint(self.mode))
        self.stream.send_recording_name(f"{s.name} ({self.mode})")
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
