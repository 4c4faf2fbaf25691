"""The deconfliction law (Eq. 7-10) and its navigation-only null reference.

    w_ij = beta((alpha_s - |theta_ij|) / (alpha_s - pi/2)) * beta((Rs - d_ij) / (Rs - Ra))
    u_i  = K (1 - max_j w_ij) wrap(theta_t - theta_i) + sum_j w_ij (-pi Vmax / d_ij)
    v_i  = Vmax - (Vmax - Vmin) max_j w_ij

The avoidance term is always a right turn (u < 0). Every function is pure and
vectorized over agents; per-agent parameters broadcast.
"""

from dataclasses import dataclass, field

import numpy as np

from controllers.angles import wrap_angle
from controllers.barrier import beta
from controllers.navigation import NavigationGains, navigation_command
from controllers.params import ParameterError, as_float_arrays, per_agent, require
from controllers.sensing import Perception, SensorParams


@dataclass(frozen=True, eq=False)
class AvoidanceParams:
    """Avoidance-specific parameters; scalars or one value per agent."""

    Ra_m: float = 4.0  # inside this surface distance the agent only avoids
    v_min_mps: float = 0.8
    v_max_mps: float = 1.0
    # The law divides by d_ij, which reaches 0 at contact; below this the
    # division uses this floor so the command stays finite (an intrusion has
    # already happened there, and the metrics report it).
    distance_floor_m: float = 1e-3

    def __post_init__(self):
        as_float_arrays(self)
        require(self, "Ra_m", self.Ra_m >= 0, "an avoidance range >= 0 m")
        require(self, "v_min_mps", self.v_min_mps > 0, "a minimum speed > 0 m/s (fixed-wing: no hovering)")
        require(self, "v_max_mps", self.v_max_mps >= self.v_min_mps, "a maximum speed >= v_min_mps")
        require(self, "distance_floor_m", self.distance_floor_m > 0, "a distance floor > 0 m")


@dataclass(frozen=True, eq=False)
class DeconflictionParams:
    """Everything the law needs: navigation gains, sensor footprint, avoidance."""

    navigation: NavigationGains = field(default_factory=NavigationGains)
    sensor: SensorParams = field(default_factory=SensorParams)
    avoidance: AvoidanceParams = field(default_factory=AvoidanceParams)

    def __post_init__(self):
        if not np.all(self.avoidance.Ra_m < self.sensor.Rs_m):
            raise ParameterError("Ra_m", self.avoidance.Ra_m.tolist(), f"Ra_m < Rs_m ({self.sensor.Rs_m.tolist()})")


def avoidance_weight(bearing_rad, distance_m, alpha_s_rad, Rs_m, Ra_m):
    """w = beta_a(theta_ij) * beta_d(d_ij) (Eq. 9-10).

    At ``alpha_s = pi/2`` the angular barrier degenerates to a step (1 inside
    the field of view, 0 outside), which is its limit.
    """
    alpha_s_rad = np.asarray(alpha_s_rad, dtype=float)
    span = alpha_s_rad - np.pi / 2
    margin = alpha_s_rad - np.abs(bearing_rad)
    beta_a = np.where(span > 0, beta(margin / np.where(span > 0, span, 1.0)), (margin >= 0).astype(float))
    beta_d = beta((Rs_m - distance_m) / (Rs_m - Ra_m))
    return beta_a * beta_d


def deconfliction_command(theta_rad, theta_t_rad, perception: Perception, params: DeconflictionParams):
    """Turn rate and speed commands of Eq. 7-8 for all agents.

    Returns ``(u_rad_s, v_mps, w_max)``; ``w_max`` is max_j w_ij per agent
    (0 where nothing is sensed), the weight of avoidance against navigation.
    """
    n = theta_rad.shape[0]
    nav, sensor, avoid = params.navigation, params.sensor, params.avoidance
    i = perception.i

    def per_pair(p):  # the parameter of the sensing agent
        return per_agent(p, n)[i]

    w = avoidance_weight(
        perception.bearing_rad, perception.distance_m, per_pair(sensor.alpha_s_rad), per_pair(sensor.Rs_m), per_pair(avoid.Ra_m)
    )
    w_max = np.zeros(n)
    np.maximum.at(w_max, i, w)
    distance = np.maximum(perception.distance_m, per_pair(avoid.distance_floor_m))
    avoid_turn = np.bincount(i, weights=w * (-np.pi * per_pair(avoid.v_max_mps) / distance), minlength=n)

    u = nav.K_per_s * (1.0 - w_max) * wrap_angle(theta_t_rad - theta_rad) + avoid_turn
    v = avoid.v_max_mps - (avoid.v_max_mps - avoid.v_min_mps) * w_max
    return u, per_agent(v, n), w_max


def navigation_only_command(theta_rad, theta_t_rad, perception: Perception, params: DeconflictionParams):
    """Null reference: Eq. 5-6 alone, ignoring everything sensed."""
    u, v = navigation_command(theta_rad, theta_t_rad, params.navigation.K_per_s, params.avoidance.v_max_mps)
    return u, v, np.zeros(theta_rad.shape[0])


LAWS = {
    "roelofsen2015": deconfliction_command,
    "navigation_only": navigation_only_command,
}
