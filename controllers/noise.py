"""Counter-based random numbers: a value is a pure function of its coordinates.

``uniform(seed, stream, step, i, j)`` hashes its integer coordinates with
SplitMix64 (Steele, Lea & Flood 2014), so the noise agent i sees on its
measurement of j at law step k does not depend on which other pairs were
candidates, in which order they were visited, or how many processes ran the
campaign: same seed, same numbers, bit for bit, and every agent draws from
its own stream.
"""

import math

import numpy as np

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)


def _mix(z):
    z = z + _GOLDEN
    z = (z ^ (z >> np.uint64(30))) * _M1
    z = (z ^ (z >> np.uint64(27))) * _M2
    return z ^ (z >> np.uint64(31))


def _hash(*coordinates):
    with np.errstate(over="ignore"):
        h = np.uint64(0)
        for c in coordinates:
            h = _mix(h ^ np.asarray(c).astype(np.uint64))
        return h


def _log_scalar(x):
    return math.log(x)


_LOG = []  # the ufunc, built on first use


def log(x):
    """The natural log as the C library computes it (numpy's SIMD np.log differs by an ulp on
    some inputs on CPUs with AVX-512; see :func:`controllers.angles.arctan2`)."""
    if not _LOG:
        import numba

        _LOG.append(numba.vectorize(["float64(float64)"], cache=True)(_log_scalar))
    return _LOG[0](x)


def uniform(*coordinates) -> np.ndarray:
    """Uniform in [0, 1), 53 bits, broadcast over the coordinate arrays."""
    return (_hash(*coordinates) >> np.uint64(11)).astype(np.float64) * 2.0**-53


def normal(*coordinates) -> np.ndarray:
    """Standard normal (Box-Muller on two hashed uniforms)."""
    u1 = 1.0 - uniform(0, *coordinates)  # (0, 1]: log is finite
    u2 = uniform(1, *coordinates)
    return np.sqrt(-2.0 * log(u1)) * np.cos(2.0 * np.pi * u2)
