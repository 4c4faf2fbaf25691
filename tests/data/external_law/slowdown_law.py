"""Two laws that only change speed: navigation's turn rate (Eq. 5), a slower speed."""

from dataclasses import dataclass

import numpy as np

from controllers.angles import wrap_angle
from controllers.lawkit import LawInputs, law, parameter


@dataclass(frozen=True)
class Slowdown:
    slow_by_mps: float = parameter(0.1, ge=0, le=10, unit="m/s", scale="speed", doc="how much below Vmax the agent flies (not below Vmin)")


def _turn(inputs: LawInputs):
    return inputs.K_per_s * wrap_angle(inputs.theta_t_rad - inputs.theta_rad)


@law(Slowdown)
def always_slow(inputs: LawInputs, params: Slowdown):
    """Navigation at Vmax - slow_by, whatever is sensed."""
    v = np.maximum(inputs.v_min_mps, inputs.v_max_mps - params.slow_by_mps)
    return _turn(inputs), v, np.zeros(inputs.n)


def no_estimate(n_agents: int, params) -> np.ndarray:
    """No distance measured yet: the previous law step's surface distance per (i, j), NaN where unseen."""
    return np.full((n_agents, n_agents), np.nan)


@law(initial_state=no_estimate)
def closing_slow(inputs: LawInputs, params, previous: np.ndarray):
    """Navigation at Vmin while a sensed intruder closes in (its range rate, from two successive measurements, below zero), else at Vmax."""
    p = inputs.perception
    measured = np.full_like(previous, np.nan)
    measured[p.i, p.j] = p.distance_m
    range_rate = (measured[p.i, p.j] - previous[p.i, p.j]) / inputs.period_s  # NaN where j was not seen last step
    closing = np.zeros(inputs.n)
    np.maximum.at(closing, p.i, (range_rate < 0).astype(float))
    v = np.where(closing > 0, inputs.v_min_mps, inputs.v_max_mps)
    return _turn(inputs), v, closing, measured
