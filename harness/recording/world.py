"""One world's recorder: buffered samples, sent to the run's recording in columnar blocks."""

import math

import numpy as np
import rerun as rr

from harness.recording.geometry import planform, quaternion_xyzw, time_columns, wedge
from harness.recording.recording import Recording
from harness.sim.neighbours import DENSE_MAX_AGENTS

BLOCK = 1000  # samples per send_columns block
TRAIL_FRACTION = 0.2  # trails show this fraction of the run behind the cursor
# free, avoiding, intruded (RGBA)
STATE_COLOURS = np.array([[80, 170, 255, 90], [255, 170, 0, 120], [230, 30, 30, 170]], dtype=np.uint8)
PAIR_STATES = ("clear", "sensed", "avoid only", "intrusion")


class WorldRecorder:
    """Buffers one world's samples and sends them to a Recording in columnar blocks."""

    def __init__(self, recording: Recording, setup, ghost: bool = False):
        """``ghost``: the unicycle world of a twin run, drawn translucent at the aircraft's altitude."""
        self.rec = recording
        recording.worlds.append(self)
        self.stream = recording.stream
        self.ghost = ghost
        self.prefix = "world/ghosts" if ghost else "world"
        self.plots = "plots/ghosts" if ghost else "plots"
        agents = setup.agents
        self.ids = agents.ids
        self.n = agents.n
        self.radius_m = agents.radius_m
        self.altitude_m = setup.altitude_m
        self.limit_name = "turn-rate limit" if setup.mode == "unicycle" else "turn-rate or bank limit"
        flown = setup.flown
        ra = setup.avoid_only_range_m
        # a law without an avoidance-only range shows no pair in that state
        self.Rs_m, self.Ra_m = flown.sensing.Rs_m, -math.inf if ra is None else ra
        self.every_ticks = recording.record_every_ticks
        self.tick_rate_hz = setup.rates.tick_hz
        self.trail_s = TRAIL_FRACTION * flown.simulation.duration_s
        self._rows: list[tuple] = []
        # per-pair series and states for fleets the dense pair search covers; none beyond
        self._pairs_i, self._pairs_j = np.triu_indices(self.n if self.n <= DENSE_MAX_AGENTS else 0, k=1)
        self._pair_state = np.zeros(len(self._pairs_i), dtype=np.int8)
        self._path: list[list] = [[] for _ in range(self.n)]
        self._limited = np.zeros(self.n, dtype=bool)
        self._samples = 0  # samples already flushed
        self.last_tick = 0
        self._trail = [[] for _ in range(self.n)]
        self._trail_step = max(1, round(self.trail_s * self.tick_rate_hz / self.every_ticks / 50))
        self._static(flown, agents)

    def _static(self, scenario, agents):
        st = self.stream
        z = self.altitude_m
        alpha = math.radians(scenario.sensing.alpha_s_deg)
        for k, agent in enumerate(self.ids):
            r = float(agents.radius_m[k])
            tint = 60 if self.ghost else 255
            if not self.ghost:
                st.log(f"{self.prefix}/aircraft/{agent}/shape", rr.LineStrips3D(planform(2 * r), colors=[[240, 240, 240]], radii=[r * 0.03]), static=True)
                outline, vertices, triangles = wedge(self.Rs_m + r, alpha)
                st.log(f"{self.prefix}/sensors/{agent}/outline", rr.LineStrips3D([outline], colors=[[120, 200, 120, 160]], radii=[r * 0.02]), static=True)
                st.log(
                    f"{self.prefix}/sensors/{agent}/fan",
                    rr.Mesh3D(vertex_positions=vertices, triangle_indices=triangles, albedo_factor=[120, 200, 120, 12]),
                    static=True,
                )
            route = np.vstack((agents.start_m[k], agents.waypoints_m[k, : agents.n_waypoints[k]]))
            route3 = np.column_stack((route, np.full(len(route), z)))
            if not self.ghost:
                st.log(f"{self.prefix}/routes/{agent}", rr.LineStrips3D([route3], colors=[[200, 200, 200, 90]], radii=[r * 0.02]), static=True)
                st.log(f"{self.prefix}/routes/{agent}/waypoints", rr.Points3D(route3[1:], colors=[[255, 255, 255]], radii=[r * 0.15]), static=True)
            st.set_time("sim_time", duration=0.0)
            st.set_time("tick", sequence=0)
            st.log(
                f"{self.prefix}/zones/{agent}",
                rr.Cylinders3D(lengths=[0.2 * r], radii=[r], centers=[[*agents.start_m[k], z]], colors=[STATE_COLOURS[0]] if not self.ghost else [[180, 180, 255, tint]]),
                static=False,
            )
        if not self.ghost:
            st.log("plots/separation", rr.SeriesLines(widths=[1.5]), static=True)

    # -- per sample --------------------------------------------------------
    def sample(self, tick: int, obs, active, command):
        """One sample of the world (its state, and the law's command held then); everything
        derived is computed per block in :meth:`flush`."""
        u_cmd, v_cmd, w_max = command.u_rad_s, command.v_mps, command.w_max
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
        self.last_tick = tick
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
                indexes=time_columns(t, self.tick_rate_hz),
                columns=rr.StateChange.columns(state=[PAIR_STATES[c] for c in code[rows, p]]),
            )
        if len(code):
            self._pair_state = code[-1].astype(np.int8)

    def events(self, tick: int, separation, limited: np.ndarray):
        """Drain the separation monitor's intrusion events; log limit onsets (``limited``: the
        agents the limit cut over the interval that ended at ``tick``)."""
        if self.ghost:
            separation.events.clear()
            return
        for tick, kind, (a, b), distance in separation.events:
            if kind == "start":
                self.rec.event(tick, f"intrusion start {a}-{b}: {distance:.2f} m apart", rr.TextLogLevel.ERROR)
            else:
                self.rec.event(tick, f"intrusion end {a}-{b}: closest {distance:.2f} m", rr.TextLogLevel.WARN)
        separation.events.clear()
        for k in np.flatnonzero(limited & ~self._limited):
            self.rec.event(tick, f"{self.ids[k]}: {self.limit_name} reached", rr.TextLogLevel.WARN)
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
            return time_columns(tick[mask], self.tick_rate_hz)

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
                t_now = tick[row] / self.tick_rate_hz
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
                    indexes=time_columns(strip_ticks, self.tick_rate_hz),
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


