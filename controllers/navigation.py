"""Navigation function with waypoint legs (Eq. 2, 5, 6).

On the leg from ``q_o`` to ``q_d``:

    V(q) = ||q - q_d||^2 + Kp * beta(||q - q_d|| / Rp) * e^2
    e    = |(q_o - q_d) x (q - q_d)| / ||q_o - q_d||      (cross-track distance)

The desired direction is -grad V, the target heading its angle, and free
flight turns toward it with gain K at full speed.
"""

from dataclasses import dataclass

import numpy as np

from controllers.angles import arctan2, wrap_angle
from controllers.barrier import beta, beta_derivative
from controllers.params import as_float_arrays, require


@dataclass(frozen=True, eq=False)
class NavigationGains:
    """Gains of the navigation function; scalars or one value per agent."""

    K_per_s: float = 0.6  # heading gain K: u = K * heading error
    Kp: float = 20.0  # cross-track weight Kp (dimensionless: V is in m^2)
    Rp_m: float = 1.0  # radius Rp inside which the cross-track term fades out

    def __post_init__(self):
        as_float_arrays(self)
        require(self, "K_per_s", self.K_per_s > 0, "a heading gain > 0 1/s")
        require(self, "Kp", self.Kp >= 0, "a cross-track weight >= 0")
        require(self, "Rp_m", self.Rp_m > 0, "a fade-out radius > 0 m")


def navigation_gradient(q, q_o, q_d, Kp, Rp_m):
    """grad V at positions ``q`` (N, 2) for legs ``q_o -> q_d`` (N, 2 each).

    Uses e^2 = c^2 / L^2 with c the 2-D cross product, so the gradient is
    smooth across the leg line. A degenerate leg (q_o == q_d) has no
    cross-track term.
    """
    q, q_o, q_d = (np.asarray(a, dtype=float) for a in (q, q_o, q_d))
    rel = q - q_d
    leg = q_o - q_d
    dist = np.hypot(rel[:, 0], rel[:, 1])
    leg_len_sq = leg[:, 0] ** 2 + leg[:, 1] ** 2
    has_leg = leg_len_sq > 0.0
    safe_len_sq = np.where(has_leg, leg_len_sq, 1.0)

    cross = leg[:, 0] * rel[:, 1] - leg[:, 1] * rel[:, 0]
    e_sq = np.where(has_leg, cross**2 / safe_len_sq, 0.0)
    grad_e_sq = np.where(has_leg, 2.0 * cross / safe_len_sq, 0.0)[:, None] * np.stack(
        (-leg[:, 1], leg[:, 0]), axis=1
    )

    s = dist / Rp_m
    safe_dist = np.where(dist > 0.0, dist, 1.0)
    grad_beta = (beta_derivative(s) / Rp_m / safe_dist)[:, None] * rel
    Kp = np.asarray(Kp, dtype=float)
    Kp = Kp[:, None] if Kp.ndim else Kp
    return 2.0 * rel + Kp * (grad_beta * e_sq[:, None] + beta(s)[:, None] * grad_e_sq)


def navigation_potential(q, q_o, q_d, Kp, Rp_m):
    """V(q) of Eq. 2 (for tests and plots; the law only needs its gradient)."""
    q, q_o, q_d = (np.asarray(a, dtype=float) for a in (q, q_o, q_d))
    rel = q - q_d
    leg = q_o - q_d
    dist = np.hypot(rel[:, 0], rel[:, 1])
    leg_len = np.hypot(leg[:, 0], leg[:, 1])
    cross = leg[:, 0] * rel[:, 1] - leg[:, 1] * rel[:, 0]
    e = np.where(leg_len > 0, np.abs(cross) / np.where(leg_len > 0, leg_len, 1.0), 0.0)
    return dist**2 + Kp * beta(dist / Rp_m) * e**2


def target_heading(q, q_o, q_d, Kp, Rp_m):
    """theta_t = atan2 of -grad V (Eq. 5's target heading), radians CCW from east."""
    grad = navigation_gradient(q, q_o, q_d, Kp, Rp_m)
    return arctan2(-grad[:, 1], -grad[:, 0])


def navigation_command(theta_rad, theta_t_rad, K_per_s, v_max_mps):
    """Free flight (Eq. 5-6): u = K wrap(theta_t - theta), v = Vmax."""
    u = K_per_s * wrap_angle(theta_t_rad - theta_rad)
    v = np.asarray(v_max_mps, dtype=float)
    return u, (v if v.shape == u.shape else np.full(u.shape, v))
