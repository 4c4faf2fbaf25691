"""Worlds: a fleet of plants behind one interface, so every mode shares one loop.

A world is observed at law steps, takes the law's (u, v) command, holds it,
and advances to the next law step. The unicycle world steps exact arcs each
tick; in the 6-DOF world every FDM steps at the tick rate and runs its
autopilot inside (``controllers/autopilot_system.xml``) at
``sixdof.autopilot_rate_hz``, so Python touches an aircraft once per law step.
"""

import math
from dataclasses import dataclass

import numpy as np

from aircraft.geodesy import LocalFrame
from aircraft.jsbsim_fleet import JSBSimFleet
from aircraft.unicycle import UnicycleLimits, UnicyclePlant
from controllers.autopilot import G_MPS2, AutopilotGains
from harness.profiles import load_profile
from harness.scaling import cruise_altitude_m
from harness.scenario import Fleet, Scenario


@dataclass(frozen=True, eq=False)
class Observation:
    tick: int
    position_m: np.ndarray  # horizontal ENU (N, 2): what the 2-D law sees
    theta_rad: np.ndarray
    speed_mps: np.ndarray
    turn_rate_rad_s: np.ndarray  # achieved
    altitude_m: np.ndarray | None = None  # 6-DOF only from here on
    position_3d_m: np.ndarray | None = None
    bank_rad: np.ndarray | None = None
    load_factor: np.ndarray | None = None
    yaw_rad: np.ndarray | None = None  # attitude, for drawing
    pitch_rad: np.ndarray | None = None


class UnicycleWorld:
    def __init__(self, scenario: Scenario, fleet: Fleet):
        limits = UnicycleLimits(v_min_mps=fleet.v_min_mps, v_max_mps=fleet.v_max_mps, turn_rate_max_rad_s=fleet.turn_rate_max_rad_s)
        self.plant = UnicyclePlant(fleet.start_m, fleet.theta0_rad, limits, scenario.dt_s)
        n = len(fleet.ids)
        self.u_cmd, self.v_cmd = np.zeros(n), fleet.v_max_mps.copy()
        self.limited_ticks = np.zeros(n, dtype=np.int64)

    def observe(self) -> Observation:
        s = self.plant.state
        return Observation(s.tick, s.position_m, s.theta_rad, s.speed_mps, s.turn_rate_rad_s)

    def command(self, u_rad_s, v_mps):
        self.u_cmd, self.v_cmd = u_rad_s, v_mps

    def advance(self, n_ticks: int, on_sample=None, sample_every: int = 0):
        """Step ``n_ticks``; ``on_sample(observation)`` every ``sample_every`` ticks in between."""
        count = np.zeros_like(self.limited_ticks)
        for step in range(1, n_ticks + 1):
            _, _, limited = self.plant.step(self.u_cmd, self.v_cmd)
            count += limited
            if on_sample is not None and step < n_ticks and self.plant.state.tick % sample_every == 0:
                on_sample(self.observe())
        self.limited_ticks = count

    def failure(self, obs: Observation):
        """(agent index, cause) of the first diverged agent, or None."""
        bad = ~np.isfinite(obs.position_m).all(axis=1) | ~np.isfinite(obs.theta_rad)
        return (int(np.argmax(bad)), "non-finite state (NaN or inf)") if bad.any() else None


class SixDofWorld:
    """JSBSim aircraft under their autopilots, in one ENU frame.

    ``autopilot=False`` builds the same trimmed fleet without the autopilot
    system, for the benchmark's bare stepping; it cannot be commanded."""

    def __init__(self, scenario: Scenario, fleet: Fleet, seeds, autopilot: bool = True):
        self.ap_every = scenario.simulation.tick_rate_hz // scenario.sixdof.autopilot_rate_hz
        self.profiles = [load_profile(a.aircraft) for a in scenario.agents]
        n = len(fleet.ids)
        self.altitude_ref_m = np.full(n, cruise_altitude_m(scenario))
        frame = LocalFrame(scenario.sixdof.origin_lat_deg, scenario.sixdof.origin_lon_deg, 0.0)
        self.fleet = JSBSimFleet(
            fleet.ids,
            [p.jsbsim_model() for p in self.profiles],
            frame,
            fleet.start_m,
            self.altitude_ref_m,
            math.pi / 2 - fleet.theta0_rad,
            fleet.v_max_mps,
            scenario.dt_s,
            seeds,
            autopilot=autopilot,
        )
        air = scenario.environment
        if not air.calm:
            self.fleet.set_air(air.wind_east_mps, air.wind_north_mps, air.turbulence_severity)
        gains = [p.autopilot_gains() for p in self.profiles]
        self.gains = AutopilotGains(**{f: np.array([getattr(g, f) for g in gains]) for f in AutopilotGains.__dataclass_fields__})
        # divergence limits, one array per kind: min AGL, max |bank|, max |pitch|, max and min load factor
        self.limits_by_kind = tuple(
            np.array(
                [
                    (p.limits.min_agl_m, math.radians(p.limits.max_bank_deg), math.radians(p.limits.max_pitch_deg), p.limits.max_load_factor, p.limits.min_load_factor)
                    for p in self.profiles
                ]
            ).T.copy()
        )
        if autopilot:
            self.fleet.engage_autopilot(self.gains, self.altitude_ref_m, self.ap_every)
        self.turn_rate_max_rad_s = fleet.turn_rate_max_rad_s
        self._clipped = np.zeros(n, dtype=bool)
        self.u_cmd, self.v_cmd = np.zeros(n), fleet.v_max_mps.copy()
        self.limited_ticks = np.zeros(n, dtype=np.int64)
        self.tick = 0
        self.state = self.fleet.read()

    def observe(self) -> Observation:
        s = self.state
        return Observation(
            self.tick, s.position_enu_m[:, :2], s.theta_rad, s.airspeed_mps, s.turn_rate_rad_s, s.altitude_m,
            s.position_enu_m, s.bank_rad, s.load_factor, s.yaw_rad, s.pitch_rad,
        )

    def command(self, u_rad_s, v_mps):
        # the agent's own turn-rate limit, as the unicycle applies it; the bank limit acts in the autopilot
        self.u_cmd = np.minimum(np.maximum(u_rad_s, -self.turn_rate_max_rad_s), self.turn_rate_max_rad_s)
        self._clipped = self.u_cmd != u_rad_s
        self.v_cmd = v_mps

    def turn_rate_limit(self, obs: Observation):
        """What the bank limit allows at the current airspeed: g tan(phi_max) / V."""
        return G_MPS2 * np.tan(self.gains.bank_max_rad) / np.maximum(obs.speed_mps, 1.0)

    def advance(self, n_ticks: int, on_sample=None, sample_every: int = 0):
        """FDMs (and the autopilots inside them) for ``n_ticks``;
        ``on_sample(observation)`` every ``sample_every`` ticks strictly inside."""
        limited_before = self.state.bank_limited_steps
        end = self.tick + n_ticks
        if on_sample is None:
            self.state = self.fleet.fly(self.u_cmd, self.v_cmd, n_ticks)
            self.tick = end
        else:
            self.fleet.command(self.u_cmd, self.v_cmd)
            while self.tick < end:
                k = min(sample_every - self.tick % sample_every, end - self.tick)
                self.fleet.step(k)
                self.tick += k
                if self.tick < end:
                    self.state = self.fleet.read()
                    on_sample(self.observe())
            self.state = self.fleet.read()
        # a command clipped to the agent's turn-rate limit counts as limited throughout
        steps = np.where(self._clipped, n_ticks // self.ap_every, self.state.bank_limited_steps - limited_before)
        self.limited_ticks = steps * self.ap_every

    def failure(self, obs: Observation):
        s = self.state
        min_agl, max_bank, max_pitch, max_n, min_n = self.limits_by_kind
        finite = np.isfinite(self.fleet.raw).all(axis=1)
        bad = (
            ~finite,
            s.agl_m < min_agl,
            np.abs(s.bank_rad) > max_bank,
            np.abs(s.pitch_rad) > max_pitch,
            (s.load_factor > max_n) | (s.load_factor < min_n),
        )
        if not np.any(bad):  # the common case: one test, no messages built
            return None
        causes = (
            lambda k: "non-finite state (NaN or inf) from JSBSim",
            lambda k: f"ground impact: {s.agl_m[k]:.1f} m above ground (limit {min_agl[k]:g} m)",
            lambda k: f"attitude limit: bank {math.degrees(s.bank_rad[k]):.1f} deg (limit {math.degrees(max_bank[k]):g})",
            lambda k: f"attitude limit: pitch {math.degrees(s.pitch_rad[k]):.1f} deg (limit {math.degrees(max_pitch[k]):g})",
            lambda k: f"structural limit: load factor {s.load_factor[k]:.2f} g (limits {min_n[k]:g} to {max_n[k]:g})",
        )
        for flags, cause in zip(bad, causes):
            if flags.any():
                k = int(np.argmax(flags))
                return k, cause(k)
        return None
