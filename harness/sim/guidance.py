"""The agents' side of a law step: waypoint acceptance, sensing, and the law's command.

Sensing applies the footprint (range and field of view, on the true
geometry), then the sensor's noise and dropout, then its latency; the law
(resolved from ``law.kind``, :mod:`harness.config.laws`) turns what is
perceived and the route's target heading into ``(u, v)``. This is the one
place a law is called; a stateful law's state lives here between law steps.
"""

import collections
from dataclasses import dataclass

import numpy as np

from controllers.angles import wrap_angle
from controllers.lawkit import LawInputs
from controllers.navigation import target_heading
from controllers.sensing import Perception, degrade, sense
from controllers.waypoints import advance_waypoints, current_leg
from harness.sim.setup import RunSetup


@dataclass(frozen=True, eq=False)
class Command:
    """The law's output at one law step, per agent."""

    u_rad_s: np.ndarray  # turn rate, paper frame (CCW positive)
    v_mps: np.ndarray
    w_max: np.ndarray  # max_j w_ij: the weight of avoidance against navigation
    theta_t_rad: np.ndarray  # the route's target heading
    heading_error_rad: np.ndarray  # wrap(theta_t - theta)
    fov_edge: np.ndarray  # the agent perceives a target in its field of view's tapered rim (pi/2 < |bearing| <= alpha_s)


NOTHING = Perception(*(np.zeros(0, dtype=np.int64),) * 2, *(np.zeros(0),) * 2)


class LawFailure(Exception):
    """The law gave an agent a command that cannot be flown (NaN or inf): the run ends with a failure."""

    def __init__(self, agent: int, cause: str):
        self.agent, self.cause = agent, cause
        super().__init__(cause)


class Guidance:
    def __init__(self, setup: RunSetup):
        a = self.agents = setup.agents
        self.params = setup.law
        law = setup.law.resolved
        self.law, self.law_params, self.stateful = law.function, setup.law.params, law.declaration.stateful
        self.law_name = law.kind
        self.law_state = law.declaration.initial_state(a.n, self.law_params) if self.stateful else None
        self.law_hz = setup.rates.law_hz
        self.errors = setup.sensor_errors
        self.latency_steps = setup.latency_steps
        self.measured = collections.deque(maxlen=self.latency_steps + 1)
        self.leg = np.zeros(a.n, dtype=np.int64)
        self.leg_ends = current_leg(self.leg, a.waypoints_m, a.n_waypoints, a.start_m)  # (q_o, q_d), recomputed on leg change
        # only pairs this close can be sensed: Rs on the surface distance
        self.sense_range_m = setup.flown.sensing.Rs_m + 2.0 * float(a.radius_m.max())

    def initial(self) -> Command:
        """What the agents fly before the first law step: straight at Vmax."""
        n = self.agents.n
        return Command(np.zeros(n), self.agents.v_max_mps.copy(), np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n, dtype=bool))

    def arrivals(self, q, active) -> np.ndarray:
        """Apply the acceptance rule; return the agents that reached their destination now."""
        a = self.agents
        new_leg = advance_waypoints(q, self.leg, a.waypoints_m, a.n_waypoints, a.start_m, a.accept_radius_m, self.leg_ends)
        if not np.array_equal(new_leg, self.leg):
            self.leg = new_leg
            self.leg_ends = current_leg(self.leg, a.waypoints_m, a.n_waypoints, a.start_m)
        return active & (self.leg >= a.n_waypoints)

    def command(self, q, theta, pairs, step: int, active=None) -> Command:
        """The law at law step ``step``, given the candidate pairs ``(i, j, distance)`` among active agents.

        Raises :class:`LawFailure` when the law commands an ``active`` agent (default: all) a
        NaN or infinite turn rate or speed."""
        i, j, dist = pairs
        near = dist <= self.sense_range_m  # cheap prefilter: only these can be sensed
        si, sj = i[near], j[near]
        perception = sense(q, theta, self.agents.radius_m, np.concatenate((si, sj)), np.concatenate((sj, si)), self.params.sensor)
        self.measured.append(degrade(perception, self.errors, step))
        perceived = self.measured[0] if len(self.measured) > self.latency_steps else NOTHING
        q_o, q_d = self.leg_ends
        theta_t = target_heading(q, q_o, q_d, self.params.navigation.Kp, self.params.navigation.Rp_m)
        inputs = LawInputs(
            theta_rad=theta, theta_t_rad=theta_t, perception=perceived, v_min_mps=self.agents.v_min_mps,
            v_max_mps=self.agents.v_max_mps, K_per_s=self.params.navigation.K_per_s, sensor=self.params.sensor,
            time_s=step / self.law_hz, period_s=1.0 / self.law_hz,
        )
        if self.stateful:
            u, v, w_max, self.law_state = self.law(inputs, self.law_params, self.law_state)
        else:
            u, v, w_max = self.law(inputs, self.law_params)
        u, v, w_max = self._checked(u, v, w_max, active)
        # beyond pi/2 the field of view tapers (beta_a < 1): a target there weighs in by its bearing
        edge = np.zeros(self.agents.n, dtype=bool)
        edge[perceived.i[np.abs(perceived.bearing_rad) > np.pi / 2]] = True
        return Command(u, v, w_max, theta_t, wrap_angle(theta_t - theta), edge)

    def _checked(self, u, v, w_max, active):
        """The law's output as float arrays of one value per agent; a non-finite command for an active agent is a failure."""
        n = self.agents.n
        out = []
        for name, value in (("turn rate", u), ("speed", v), ("w_max", w_max)):
            value = np.asarray(value, dtype=float)
            if value.shape != (n,):
                raise ValueError(f"law {self.law_name}: returned a {name} of shape {value.shape}; expected one value per agent, ({n},)")
            out.append(value)
        bad = ~(np.isfinite(out[0]) & np.isfinite(out[1]))
        if active is not None:
            bad &= active
        if bad.any():
            k = int(np.argmax(bad))
            raise LawFailure(k, f"law {self.law_name} commanded a non-finite turn rate or speed (u = {out[0][k]}, v = {out[1][k]})")
        return tuple(out)
