"""The turn-rate envelope: the one place the law's turn-rate command is clipped.

A vehicle may have a fixed turn-rate limit ``u_max`` (the unicycle's
``turn_rate_limit_dps``) and a bank limit ``phi_max``. In a level coordinated
turn at speed V the turn rate is ``g tan(phi) / V``, so the bank limit caps the
lateral acceleration at ``g tan(phi_max)`` and the turn rate at
``g tan(phi_max) / V``: the slower the aircraft, the faster it may turn.
"""

import numpy as np

G_MPS2 = 9.80665


def guarded_airspeed(airspeed_mps):
    """The airspeed turn rates and the inner loops divide by: at least 1 m/s (a stalled aircraft is caught elsewhere)."""
    return np.maximum(airspeed_mps, 1.0)


def lateral_accel_max_mps2(bank_max_rad):
    """``g tan(phi_max)``; ``inf`` where there is no bank limit (``bank_max_rad`` is NaN)."""
    bank = np.asarray(bank_max_rad, dtype=float)
    return np.where(np.isnan(bank), np.inf, G_MPS2 * np.tan(np.where(np.isnan(bank), 0.0, bank)))


def turn_rate_limit_rad_s(speed_mps, turn_rate_max_rad_s, lateral_accel_max_mps2):
    """``min(u_max, a_max / V)``, per agent: ``inf`` where nothing limits the turn
    (``speed_mps`` > 0: pass a measured airspeed through :func:`guarded_airspeed`)."""
    return np.minimum(turn_rate_max_rad_s, lateral_accel_max_mps2 / speed_mps)


def clip_turn_rate(u_rad_s, limit_rad_s):
    """The command within ``[-limit, limit]`` (np.clip's wrapper costs microseconds on small arrays)."""
    return np.minimum(np.maximum(u_rad_s, -limit_rad_s), limit_rad_s)
