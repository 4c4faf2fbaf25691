"""The deconfliction law (Eq. 7-10) and its navigation-only null reference.

    w_ij = beta((alpha_s - |theta_ij|) / (alpha_s - pi/2)) * beta((Rs - d_ij) / (Rs - Ra))
    u_i  = K (1 - max_j w_ij) wrap(theta_t - theta_i) + sum_j w_ij (-pi Vmax / d_ij)
    v_i  = Vmax - (Vmax - Vmin) max_j w_ij

The avoidance term is always a right turn (u < 0). Every function is pure and
vectorized over agents; per-agent parameters broadcast. ``roelofsen2015`` and
``navigation_only`` are the laws as the harness flies them (declared with
:mod:`controllers.lawkit`, registered as entry points like any other law);
``avoidance_command`` is Eq. 7-8 with every parameter as an argument.
"""

from dataclasses import dataclass

import numpy as np

from controllers.angles import wrap_angle
from controllers.barrier import beta
from controllers.lawkit import LawInputs, law, parameter
from controllers.navigation import navigation_command
from controllers.params import per_agent
from controllers.sensing import Perception, SensorParams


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


def avoidance_command(theta_rad, theta_t_rad, perception: Perception, K_per_s, alpha_s_rad, Rs_m, Ra_m, v_min_mps, v_max_mps, distance_floor_m):
    """Turn rate and speed commands of Eq. 7-8 for all agents; parameters scalars or (N,).

    Returns ``(u_rad_s, v_mps, w_max)``; ``w_max`` is max_j w_ij per agent
    (0 where nothing is sensed), the weight of avoidance against navigation.
    """
    n = theta_rad.shape[0]
    i = perception.i

    def per_pair(p):  # the parameter of the sensing agent
        return per_agent(np.asarray(p, dtype=float), n)[i]

    w = avoidance_weight(perception.bearing_rad, perception.distance_m, per_pair(alpha_s_rad), per_pair(Rs_m), per_pair(Ra_m))
    w_max = np.zeros(n)
    np.maximum.at(w_max, i, w)
    distance = np.maximum(perception.distance_m, per_pair(distance_floor_m))
    avoid_turn = np.bincount(i, weights=w * (-np.pi * per_pair(v_max_mps) / distance), minlength=n)

    u = K_per_s * (1.0 - w_max) * wrap_angle(theta_t_rad - theta_rad) + avoid_turn
    v = v_max_mps - (v_max_mps - v_min_mps) * w_max
    return u, per_agent(np.asarray(v, dtype=float), n), w_max


# -- the laws as the harness flies them ----------------------------------------------

# The law divides by d_ij, which reaches 0 at contact; below this the division uses this
# floor so the command stays finite (an intrusion has already happened there, and the
# metrics report it).
DISTANCE_FLOOR_M = 1e-3


@dataclass(frozen=True)
class Roelofsen2015:
    """The avoidance parameter of Eq. 7-10 (the navigation gains and the speed band are every law's)."""

    Ra_m: float = parameter(4.0, ge=0, le=1e6, unit="m", scale="length", doc="avoidance-only range Ra (Eq. 10); must be < `sensing.Rs_m`")

    def checks(self, sensor: SensorParams):
        """Constraints against the sensor footprint: (name, value, expected) for each that fails."""
        if not np.all(self.Ra_m < sensor.Rs_m):
            rs = ", ".join(f"{x:g}" for x in np.atleast_1d(sensor.Rs_m))
            yield "Ra_m", self.Ra_m, f"a number < sensing.Rs_m ({rs}) (m)"


@law(Roelofsen2015, kernel="controllers.kernels:roelofsen2015")
def roelofsen2015(inputs: LawInputs, params: Roelofsen2015):
    """Roelofsen, Martinoli and Gillet (ACC 2015), Eq. 7-10: turn right and slow down for what is sensed.

    u = K (1 - max_j w_ij) wrap(theta_t - theta) + sum_j w_ij (-pi Vmax / d_ij),
    v = Vmax - (Vmax - Vmin) max_j w_ij, with w_ij the product of the angular and
    distance barriers of the sensor footprint and Ra."""
    s = inputs.sensor
    return avoidance_command(
        inputs.theta_rad, inputs.theta_t_rad, inputs.perception, inputs.K_per_s, s.alpha_s_rad, s.Rs_m,
        params.Ra_m, inputs.v_min_mps, inputs.v_max_mps, DISTANCE_FLOOR_M,
    )


@law(Roelofsen2015, kernel="controllers.kernels:navigation_only")
def navigation_only(inputs: LawInputs, params: Roelofsen2015):
    """Eq. 5-6 alone, ignoring everything sensed: the no-avoidance reference of roelofsen2015.

    It takes roelofsen2015's parameters (its command does not use Ra), so that any
    roelofsen2015 scenario flies its null reference by changing only `law.kind`, and
    its intrusions are diagnosed over the same approach (from Ra)."""
    u, v = navigation_command(inputs.theta_rad, inputs.theta_t_rad, inputs.K_per_s, inputs.v_max_mps)
    return u, v, np.zeros(inputs.n)
