"""Angle helpers shared by the laws."""

import numpy as np


def wrap_angle(angle_rad):
    """Wrap angles to [-pi, pi) (the paper's convention for every angle operation)."""
    return (np.asarray(angle_rad) + np.pi) % (2.0 * np.pi) - np.pi
