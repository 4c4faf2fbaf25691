"""Rerun recordings: every run as an ``.rrd`` an engineer can read at a glance.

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
    /events                       text log: intrusion start/end, arrival, bank limit, failure
    /pairs/<a>-<b>                state timeline: clear / sensed / avoid only / intrusion

Time is the ``sim_time`` timeline (seconds, from integer ticks) plus a ``tick``
sequence; there is no wall-clock time. Samples are buffered and sent with
``send_columns`` in blocks. The file is written as ``recording.rrd.partial``
and renamed to ``recording.rrd`` only once the stream is closed (footer
written), so a name that looks complete always holds a complete file.
"""

import math
import os
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from harness.neighbours import DENSE_MAX_AGENTS

APP_ID = "deconfliction-harness"
BLOCK = 1000  # samples per send_columns block
TRAIL_FRACTION = 0.2  # trails show this fraction of the run behind the cursor

# free, avoiding, intruded (RGBA)
STATE_COLOURS = np.array([[80, 170, 255, 90], [255, 170, 0, 120], [230, 30, 30, 170]], dtype=np.uint8)
PAIR_STATES = ("clear", "sensed", "avoid only", "intrusion")


def sim_time(tick, dt_s: float):
    """Integer ticks to the nearest nanosecond (1/120 s is not a whole number of them)."""
    return np.rint(np.asarray(tick, dtype=np.float64) * (dt_s * 1e9)).astype("timedelta64[ns]")


def time_columns(ticks, dt_s: float):
    """The two timelines of every sent column: sim_time and tick."""
    return [rr.TimeColumn("sim_time", duration=sim_time(ticks, dt_s)), rr.TimeColumn("tick", sequence=ticks)]


def quaternion_xyzw(yaw_rad, pitch_rad, roll_rad):
    """Body (x forward, y left, z up) to ENU: R = Rz(yaw) Ry(-pitch) Rx(roll).

    ``yaw`` is counter-clockwise from east (the paper's theta for the heading),
    ``pitch`` nose up and ``roll`` right wing down positive, as JSBSim reports them.
    """
    hy, hp, hr = 0.5 * np.asarray(yaw_rad), -0.5 * np.asarray(pitch_rad), 0.5 * np.asarray(roll_rad)
    cy, sy, cp, sp, cr, sr = np.cos(hy), np.sin(hy), np.cos(hp), np.sin(hp), np.cos(hr), np.sin(hr)
    w = cy * cp * cr + sy * sp * sr
    x = cy * cp * sr - sy * sp * cr
    y = cy * sp * cr + sy * cp * sr
    z = sy * cp * cr - cy * sp * sr
    return np.stack((x, y, z, w), axis=-1)


def _planform(size_m: float):
    """A simple aircraft outline in body axes, ``size_m`` from nose to tail."""
    s = size_m
    return [
        [[0.5 * s, 0, 0], [-0.5 * s, 0, 0]],  # fuselage
        [[0.05 * s, 0.6 * s, 0], [0.15 * s, 0, 0], [0.05 * s, -0.6 * s, 0]],  # wing
        [[-0.45 * s, 0.22 * s, 0], [-0.4 * s, 0, 0], [-0.45 * s, -0.22 * s, 0]],  # tailplane
        [[-0.4 * s, 0, 0], [-0.5 * s, 0, 0.2 * s]],  # fin
    ]


def _wedge(range_m: float, half_fov_rad: float, steps: int = 48):
    angles = np.linspace(-half_fov_rad, half_fov_rad, steps)
    arc = np.stack((range_m * np.cos(angles), range_m * np.sin(angles), np.zeros(steps)), axis=1)
    outline = np.vstack(([0.0, 0.0, 0.0], arc, [0.0, 0.0, 0.0]))
    vertices = np.vstack(([0.0, 0.0, 0.0], arc))
    triangles = np.array([[0, k, k + 1] for k in range(1, steps)], dtype=np.uint32)
    return outline, vertices, triangles


class Recording:
    """One ``.rrd`` for one run (both worlds of a twin run)."""

    def __init__(self, directory: Path, scenario, mode: str, record_every_ticks: int):
        self.final_path = Path(directory) / "recording.rrd"
        self.partial_path = self.final_path.with_name("recording.rrd.partial")
        self.final_path.parent.mkdir(parents=True, exist_ok=True)
        self.scenario = scenario
        self.mode = mode
        self.record_every = record_every_ticks
        self.dt_s = scenario.dt_s
        # send_properties=False: no wall-clock start time in the file (the name is sent below)
        self.stream = rr.RecordingStream(APP_ID, recording_id=f"{scenario.name}-{mode}-seed{scenario.seed}", send_properties=False)
        self.stream.set_log_time_enabled(False)  # sim_time and tick only: no wall-clock timeline
        self.stream.save(str(self.partial_path), default_blueprint=self._blueprint(mode))
        self.stream.send_recording_name(f"{scenario.name} ({mode})")
        self.stream.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        self.event(0, f"run started: {scenario.name}, mode {mode}, seed {scenario.seed}")
        self.worlds: list = []  # WorldRecorders writing to this recording

    # -- blueprint ---------------------------------------------------------
    @staticmethod
    def _blueprint(mode):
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

    # -- events ------------------------------------------------------------
    def event(self, tick: int, text: str, level=rr.TextLogLevel.INFO):
        self.stream.set_time("sim_time", duration=sim_time(tick, self.dt_s))
        self.stream.set_time("tick", sequence=tick)
        self.stream.log("events", rr.TextLog(text, level=level))

    # -- end ----------------------------------------------------------------
    def properties(self, summary: dict):
        s = self.scenario
        self.stream.send_property(
            "scenario",
            rr.AnyValues(name=s.name, mode=self.mode, seed=s.seed, law=s.law.kind, duration_s=s.simulation.duration_s),
        )
        self.stream.send_property(
            "law",
            rr.AnyValues(
                K_per_s=s.law.K_per_s, Kp=s.law.Kp, Rp_m=s.law.Rp_m, Ra_m=s.law.Ra_m, Rs_m=s.sensing.Rs_m,
                alpha_s_deg=s.sensing.alpha_s_deg, sensing_rate_hz=s.sensing.rate_hz,
            ),
        )
        headline = {k: summary[k] for k in ("min_separation_m", "min_margin_m", "intrusions", "all_arrived", "status")}
        self.stream.send_property("headline", rr.AnyValues(**{k: v for k, v in headline.items() if v is not None}))

    def close(self, ended_by: str | None = None):
        """Flush, write the footer, and only then give the file its final name.

        A run cut short (``ended_by`` = "interrupted" or "error") keeps its
        complete-but-short recording as ``recording.<ended_by>.rrd``, so the
        previous run's ``recording.rrd`` and ``summary.json`` stay a matching pair.
        """
        for world in self.worlds:
            world.flush()  # what was flown so far (nothing after a world's finish)
        if ended_by is not None:
            self.event(self._last_tick(), f"run {ended_by}", rr.TextLogLevel.CRITICAL)
        self.stream.flush()
        self.stream.disconnect()
        os.replace(self.partial_path, self.final_path if ended_by is None else self.final_path.with_name(f"recording.{ended_by}.rrd"))

    def _last_tick(self) -> int:
        return max((w._last_tick for w in self.worlds), default=0)


class WorldRecorder:
    """Buffers one world's samples and sends them to a Recording in columnar blocks."""

    def __init__(self, recording: Recording, scenario, fleet, ghost: bool = False, altitude_m: float = 0.0):
        self.rec = recording
        recording.worlds.append(self)
        self.stream = recording.stream
        self.ghost = ghost
        self.prefix = "world/ghosts" if ghost else "world"
        self.plots = "plots/ghosts" if ghost else "plots"
        self.ids = fleet.ids
        self.n = len(fleet.ids)
        self.radius_m = fleet.radius_m
        self.altitude_m = altitude_m
        self.Rs_m, self.Ra_m = scenario.sensing.Rs_m, scenario.law.Ra_m
        self.every = recording.record_every
        self.dt_s = scenario.dt_s
        self.trail_s = TRAIL_FRACTION * scenario.simulation.duration_s
        self._rows: list[tuple] = []
        # per-pair series and states for fleets the dense pair search covers; none beyond
        self._pairs_i, self._pairs_j = np.triu_indices(self.n if self.n <= DENSE_MAX_AGENTS else 0, k=1)
        self._pair_state = np.zeros(len(self._pairs_i), dtype=np.int8)
        self._path: list[list] = [[] for _ in range(self.n)]
        self._limited = np.zeros(self.n, dtype=bool)
        self._samples = 0  # samples already flushed
        self._last_tick = 0
        self._trail = [[] for _ in range(self.n)]
        self._trail_step = max(1, round(self.trail_s / (self.every * self.dt_s) / 50))
        self._static(scenario, fleet)

    def _static(self, scenario, fleet):
        st = self.stream
        z = self.altitude_m
        alpha = math.radians(scenario.sensing.alpha_s_deg)
        for k, agent in enumerate(self.ids):
            r = float(fleet.radius_m[k])
            tint = 60 if self.ghost else 255
            if not self.ghost:
                st.log(f"{self.prefix}/aircraft/{agent}/shape", rr.LineStrips3D(_planform(2 * r), colors=[[240, 240, 240]], radii=[r * 0.03]), static=True)
                outline, vertices, triangles = _wedge(self.Rs_m + r, alpha)
                st.log(f"{self.prefix}/sensors/{agent}/outline", rr.LineStrips3D([outline], colors=[[120, 200, 120, 160]], radii=[r * 0.02]), static=True)
                st.log(
                    f"{self.prefix}/sensors/{agent}/fan",
                    rr.Mesh3D(vertex_positions=vertices, triangle_indices=triangles, albedo_factor=[120, 200, 120, 12]),
                    static=True,
                )
            route = np.vstack((fleet.start_m[k], fleet.waypoints_m[k, : fleet.n_waypoints[k]]))
            route3 = np.column_stack((route, np.full(len(route), z)))
            if not self.ghost:
                st.log(f"{self.prefix}/routes/{agent}", rr.LineStrips3D([route3], colors=[[200, 200, 200, 90]], radii=[r * 0.02]), static=True)
                st.log(f"{self.prefix}/routes/{agent}/waypoints", rr.Points3D(route3[1:], colors=[[255, 255, 255]], radii=[r * 0.15]), static=True)
            st.set_time("sim_time", duration=0.0)
            st.set_time("tick", sequence=0)
            st.log(
                f"{self.prefix}/zones/{agent}",
                rr.Cylinders3D(lengths=[0.2 * r], radii=[r], centers=[[*fleet.start_m[k], z]], colors=[STATE_COLOURS[0]] if not self.ghost else [[180, 180, 255, tint]]),
                static=False,
            )
        if not self.ghost:
            st.log("plots/separation", rr.SeriesLines(widths=[1.5]), static=True)

    # -- per sample --------------------------------------------------------
    def sample(self, tick: int, obs, active, u_cmd, v_cmd, w_max):
        """One sample of the world; everything derived is computed per block in :meth:`flush`."""
        n = self.n
        pos = obs.position_3d_m if obs.position_3d_m is not None else np.column_stack((obs.position_m, np.full(n, self.altitude_m)))
        self._rows.append(
            (
                tick,
                pos.copy(),
                (obs.yaw_rad if obs.yaw_rad is not None else obs.theta_rad).copy(),
                np.zeros(n) if obs.pitch_rad is None else obs.pitch_rad.copy(),
                np.zeros(n) if obs.bank_rad is None else obs.bank_rad.copy(),
                active.copy(),
                np.asarray(obs.speed_mps, float).copy(),
                np.asarray(v_cmd, float).copy(),
                np.asarray(obs.turn_rate_rad_s, float).copy(),
                np.asarray(u_cmd, float).copy(),
                None if obs.altitude_m is None else obs.altitude_m.copy(),
                np.asarray(w_max, float).copy(),
            )
        )
        self._last_tick = tick
        if len(self._rows) >= BLOCK:
            self.flush()

    def _pair_states(self, tick, margin):
        """Log each pair's state where it changes; ``margin`` is (T, P)."""
        code = np.where(np.isnan(margin), 0, np.where(margin < 0, 3, np.where(margin <= self.Ra_m, 2, np.where(margin < self.Rs_m, 1, 0))))
        previous = np.vstack((self._pair_state[None, :], code[:-1]))
        for p in np.flatnonzero((code != previous).any(axis=0)):
            rows = np.flatnonzero(code[:, p] != previous[:, p])
            name = f"{self.ids[self._pairs_i[p]]}-{self.ids[self._pairs_j[p]]}"
            t = tick[rows]
            self.stream.send_columns(
                f"pairs/{name}",
                indexes=time_columns(t, self.dt_s),
                columns=rr.StateChange.columns(state=[PAIR_STATES[c] for c in code[rows, p]]),
            )
        if len(code):
            self._pair_state = code[-1].astype(np.int8)

    def events(self, separation, limited: np.ndarray):
        """Drain the separation monitor's intrusion events; log limit onsets."""
        if self.ghost:
            separation.events.clear()
            return
        for tick, kind, (a, b), distance in separation.events:
            if kind == "start":
                self.rec.event(tick, f"intrusion start {a}-{b}: {distance:.2f} m apart", rr.TextLogLevel.ERROR)
            else:
                self.rec.event(tick, f"intrusion end {a}-{b}: closest {distance:.2f} m", rr.TextLogLevel.WARN)
        separation.events.clear()
        tick = self._last_tick
        for k in np.flatnonzero(limited & ~self._limited):
            self.rec.event(tick, f"{self.ids[k]}: turn-rate/bank limit reached", rr.TextLogLevel.WARN)
        self._limited = limited.copy()

    def arrived(self, tick: int, newly):
        if not self.ghost:
            for k in np.flatnonzero(newly):
                self.rec.event(tick, f"{self.ids[k]} arrived", rr.TextLogLevel.INFO)

    def failed(self, tick: int, failure):
        if not self.ghost:
            self.rec.event(tick, f"RUN FAILED: {failure.agent} at t = {failure.time_s:.3f} s: {failure.cause}", rr.TextLogLevel.CRITICAL)

    # -- columnar blocks ---------------------------------------------------
    def flush(self):
        if not self._rows:
            return
        rows, self._rows = self._rows, []
        st = self.stream
        tick = np.array([r[0] for r in rows])
        pos = np.array([r[1] for r in rows])  # (T, N, 3)
        quat = quaternion_xyzw(*(np.array([r[c] for r in rows]) for c in (2, 3, 4)))
        yaw_only = quaternion_xyzw(np.array([r[2] for r in rows]), 0.0, 0.0)
        active = np.array([r[5] for r in rows])
        series = {
            "speed": np.array([r[6] for r in rows]),
            "speed/cmd": np.array([r[7] for r in rows]),
            "turn_rate": np.array([r[8] for r in rows]),
            "turn_rate/cmd": np.array([r[9] for r in rows]),
            "avoidance_weight": np.array([r[11] for r in rows]),
        }
        if rows[0][10] is not None:
            series["bank"] = np.array([r[4] for r in rows])
            series["altitude"] = np.array([r[10] for r in rows])
        delta = pos[:, self._pairs_j, :2] - pos[:, self._pairs_i, :2]
        dist = np.hypot(delta[..., 0], delta[..., 1])  # (T, P)
        dist[~(active[:, self._pairs_i] & active[:, self._pairs_j])] = np.nan
        required = self.radius_m[self._pairs_i] + self.radius_m[self._pairs_j]
        margin = dist - required
        intruded = np.zeros(active.shape, dtype=bool)
        hit_t, hit_p = np.nonzero(margin < 0)
        intruded[hit_t, self._pairs_i[hit_p]] = True
        intruded[hit_t, self._pairs_j[hit_p]] = True
        state = np.where(intruded, 2, np.where(series["avoidance_weight"] > 0, 1, 0))
        if not self.ghost:
            self._pair_states(tick, margin)
        samples_before = self._samples
        self._samples += len(rows)
        on_trail = (np.arange(len(rows)) + samples_before) % self._trail_step == 0
        for k in range(self.n):
            self._path[k].extend(pos[active[:, k] & on_trail, k])

        def times(mask):
            return time_columns(tick[mask], self.dt_s)

        for k, agent in enumerate(self.ids):
            m = active[:, k]
            if not m.any():
                continue
            idx = times(m)
            if not self.ghost:
                st.send_columns(f"{self.prefix}/aircraft/{agent}", indexes=idx, columns=rr.Transform3D.columns(translation=pos[m, k], quaternion=quat[m, k]))
                st.send_columns(f"{self.prefix}/sensors/{agent}", indexes=idx, columns=rr.Transform3D.columns(translation=pos[m, k], quaternion=yaw_only[m, k]))
                st.send_columns(f"{self.prefix}/zones/{agent}", indexes=idx, columns=rr.Cylinders3D.columns(centers=pos[m, k], colors=STATE_COLOURS[state[m, k]]))
            else:
                st.send_columns(f"{self.prefix}/zones/{agent}", indexes=idx, columns=rr.Cylinders3D.columns(centers=pos[m, k]))
            for name, values in series.items():
                path = f"{self.plots}/{name.split('/')[0]}/{agent}" + ("/cmd" if name.endswith("/cmd") else "")
                st.send_columns(path, indexes=idx, columns=rr.Scalars.columns(scalars=values[m, k]))
            # trails: the recent path as a polyline of about 50 points, refreshed at each point
            strips, strip_ticks = [], []
            trail = self._trail[k]
            for row in np.flatnonzero(m & on_trail):
                t_now = tick[row] * self.dt_s
                trail.append((t_now, pos[row, k]))
                while trail and trail[0][0] < t_now - self.trail_s:
                    trail.pop(0)
                if len(trail) > 1:
                    strips.append(np.array([p for _, p in trail]))
                    strip_ticks.append(tick[row])
            if strips:
                strip_ticks = np.array(strip_ticks)
                st.send_columns(
                    f"{self.prefix}/trails/{agent}",
                    indexes=time_columns(strip_ticks, self.dt_s),
                    columns=rr.LineStrips3D.columns(strips=strips).partition([1] * len(strips)),
                )
        if not self.ghost:
            for p in range(dist.shape[1]):
                m = ~np.isnan(dist[:, p]) & (dist[:, p] < self.Rs_m + required[p])
                if not m.any():
                    continue
                name = f"{self.ids[self._pairs_i[p]]}-{self.ids[self._pairs_j[p]]}"
                st.send_columns(f"plots/separation/{name}", indexes=times(m), columns=rr.Scalars.columns(scalars=dist[m, p]))
            st.send_columns(
                "plots/separation/required",
                indexes=times(np.ones(len(tick), dtype=bool)),
                columns=rr.Scalars.columns(scalars=np.full(len(tick), float(required.min()) if len(required) else 0.0)),
            )

    def finish(self):
        """Flush the last block and draw each complete flown path."""
        self.flush()
        for k, agent in enumerate(self.ids):
            if len(self._path[k]) > 1:
                path = np.array(self._path[k])
                colour = [180, 180, 255, 110] if self.ghost else [255, 255, 255, 110]
                self.stream.log(f"{self.prefix}/paths/{agent}", rr.LineStrips3D([path], colors=[colour], radii=[float(self.radius_m[k]) * 0.02]), static=True)


def snapshot_blueprint(path: Path, look_at=None, extent_m: float | None = None):
    """Write a blueprint (.rbl): the 3-D view alone, panels collapsed, the camera
    looking at ``look_at`` from the south-south-west and above, ``extent_m`` away."""
    eye = None
    if look_at is not None and extent_m:
        target = np.asarray(look_at, dtype=float)
        eye = rrb.EyeControls3D(
            position=(target + extent_m * np.array([-0.35, -1.1, 0.9])).tolist(), look_target=target.tolist(), eye_up=[0.0, 0.0, 1.0]
        )
    rrb.Blueprint(
        rrb.Spatial3DView(origin="/world", name="airspace (ENU)", eye_controls=eye),
        rrb.TimePanel(state="collapsed"),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TopPanel(state="collapsed"),
    ).save(APP_ID, str(path))


def static_scene(source: Path, target: Path, time_s: float | None):
    """A small recording of the 3-D scene at ``time_s`` (default: the end), all static.

    The headless viewer takes its screenshot before a large recording has
    streamed in, so the snapshot gets the scene alone: every static entity of
    ``/world`` plus the latest value at or before ``time_s`` of every temporal
    one, re-logged as static. Whole-flight paths are left out when a time is given.
    Returns the aircraft's centre and a viewing distance for the camera.
    """
    from rerun.chunk import RrdReader

    limit_ns = None if time_s is None else round(time_s * 1e9)
    static, latest = [], {}
    for chunk in RrdReader(str(source)).stream().to_chunks():
        path = chunk.entity_path
        if not path.startswith("/world"):
            continue
        if chunk.is_static:
            if not (limit_ns is not None and path.startswith("/world/paths")):
                static.append(chunk)
            continue
        batch = chunk.to_record_batch()
        if "sim_time" not in batch.schema.names:
            continue
        times = np.array(batch.column("sim_time").cast("int64").to_pylist(), dtype=np.int64)
        for name in batch.schema.names:
            if ":" not in name:
                continue
            values = batch.column(name)
            for row in range(len(times) - 1, -1, -1):
                if (limit_ns is None or times[row] <= limit_ns) and values[row].is_valid:
                    previous = latest.get((path, name))
                    if previous is None or previous[0] <= times[row]:
                        latest[(path, name)] = (times[row], values[row].as_py())
                    break
    by_entity: dict[str, dict] = {}
    for (path, name), (_, value) in latest.items():
        by_entity.setdefault(path, {})[name.split(":", 1)[1]] = value
    rec = rr.RecordingStream(APP_ID, recording_id="snapshot")
    rec.set_log_time_enabled(False)
    rec.save(str(target))
    rec.send_chunks(static)
    for path, fields in by_entity.items():
        if "translation" in fields:
            rec.log(path, rr.Transform3D(translation=fields["translation"][0], quaternion=rr.Quaternion(xyzw=fields["quaternion"][0])), static=True)
        elif "centers" in fields:
            rec.log(path, rr.Cylinders3D(**{k: v for k, v in fields.items() if k in ("centers", "colors", "lengths", "radii")}), static=True)
        elif "strips" in fields:
            rec.log(path, rr.LineStrips3D(fields["strips"]), static=True)
    rec.flush()
    rec.disconnect()
    centres = np.array([f["translation"][0] for p, f in by_entity.items() if p.startswith("/world/aircraft/") and "translation" in f])
    if len(centres) == 0:
        return None, None
    look_at = centres.mean(axis=0)
    return look_at, max(float(np.linalg.norm(centres - look_at, axis=1).max()) * 2.5, 1.0)
