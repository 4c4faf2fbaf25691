"""Angle helpers shared by the laws."""

import math

import numpy as np


def wrap_angle(angle_rad):
    """Wrap angles to [-pi, pi) (the paper's convention for every angle operation)."""
    return (np.asarray(angle_rad) + np.pi) % (2.0 * np.pi) - np.pi


def _atan2_scalar(y, x):
    return math.atan2(y, x)


_ATAN2 = []  # the ufunc, built on first use


def arctan2(y, x):
    """``atan2`` as the C library computes it, element-wise (a ufunc, broadcast like np.arctan2).

    numpy's own np.arctan2 is a SIMD approximation on CPUs with AVX-512 that differs from
    the C library's by an ulp on a few per cent of inputs; the compiled kernels call the C
    library, so the laws do too: the same figures on every CPU and in every path. Built
    with numba on first use, so that importing the laws does not import numba."""
    if not _ATAN2:
        import numba

        _ATAN2.append(numba.vectorize(["float64(float64, float64)"], cache=True)(_atan2_scalar))
    return _ATAN2[0](y, x)
