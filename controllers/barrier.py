"""The barrier function beta of Eq. 3-4 and its derivative."""

import numpy as np


def beta(a):
    """beta(a) = 0 for a < 0, 3a^2 - 2a^3 on [0, 1), 1 for a >= 1 (Eq. 3-4).

    C1-smooth: value and first derivative are continuous at 0 and 1.
    """
    a = np.clip(np.asarray(a, dtype=float), 0.0, 1.0)
    return a * a * (3.0 - 2.0 * a)


def beta_derivative(a):
    """d beta / d a = 6a(1 - a) on [0, 1), zero elsewhere."""
    a = np.asarray(a, dtype=float)
    inside = (a >= 0.0) & (a < 1.0)
    return np.where(inside, 6.0 * a * (1.0 - a), 0.0)
