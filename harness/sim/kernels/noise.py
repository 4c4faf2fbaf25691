"""controllers.noise compiled: SplitMix64 in integer arithmetic, one number at a time."""

import math

import numba
import numpy as np

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_S30, _S27, _S31, _S11 = np.uint64(30), np.uint64(27), np.uint64(31), np.uint64(11)
_TWO_M53 = 2.0**-53


@numba.njit(cache=True)
def _mix(z):
    z = z + _GOLDEN
    z = (z ^ (z >> _S30)) * _M1
    z = (z ^ (z >> _S27)) * _M2
    return z ^ (z >> _S31)


@numba.njit(cache=True)
def _hash5(c0, c1, c2, c3, c4):
    """controllers.noise._hash of five coordinates, folded in order from 0."""
    h = _mix(np.uint64(0) ^ np.uint64(c0))
    h = _mix(h ^ np.uint64(c1))
    h = _mix(h ^ np.uint64(c2))
    h = _mix(h ^ np.uint64(c3))
    return _mix(h ^ np.uint64(c4))


@numba.njit(cache=True)
def _unit(h):
    """The hash's top 53 bits as a uniform in [0, 1)."""
    return np.float64(h >> _S11) * _TWO_M53


@numba.njit(cache=True)
def uniform5(c0, c1, c2, c3, c4):
    """controllers.noise.uniform(c0, c1, c2, c3, c4)."""
    return _unit(_hash5(c0, c1, c2, c3, c4))


@numba.njit(cache=True)
def uniform6(c0, c1, c2, c3, c4, c5):
    """controllers.noise.uniform(c0, ..., c5): the five-coordinate hash folded once more."""
    return _unit(_mix(_hash5(c0, c1, c2, c3, c4) ^ np.uint64(c5)))


@numba.njit(cache=True)
def normal5(c0, c1, c2, c3, c4):
    """controllers.noise.normal(c0, c1, c2, c3, c4): Box-Muller on two hashed uniforms."""
    u1 = 1.0 - uniform6(0, c0, c1, c2, c3, c4)
    u2 = uniform6(1, c0, c1, c2, c3, c4)
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * np.pi * u2)
