"""Kernels: O(1) cubic Hermite interpolation of k_em(s) on a uniform grid.

Pure numba functions over plain float64 arrays and floats, no objects, no I/O, so that the
resonator's integrators can call them inside their own ``@njit`` hot loops.

The table stores the node values ``kem[j] = k_em(z0 + j*dz)`` and the node slopes
``dkem[j] = dk_em/ds`` (computed accurately by :mod:`emfield.coupling`, not by differencing the
table). Cubic Hermite on (value, slope) makes the interpolant C^1 and fourth-order accurate:
the error is ``max|k_em''''|·dz^4/384``.

Outside ``[z0, z0 + (n-1)*dz]`` the end value is held and the slope is 0 (the resonator API
checks that the motion stayed inside the table and raises otherwise).
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["kem_interp", "kem_interp_slope", "kem_interp_array", "kem_interp_slope_array"]


@njit(cache=True, inline="always")  # called per sample in the HB and RK4 loops
def _locate(s, z0, dz, n):
    """Cell index i in [0, n-2] and local coordinate t in [0, 1] (clamped outside the grid, which
    holds the end value), and whether s is inside [z0, z0 + (n-1)·dz]. Branch-free (min/max), so
    sample loops over it vectorise."""
    x = (s - z0) / dz
    inside = (x >= 0.0) & (x <= n - 1.0)
    x = min(max(x, 0.0), n - 1.0)
    i = min(int(x), n - 2)              # x >= 0: truncation is floor
    t = x - i
    return i, t, inside


@njit(cache=True, inline="always")  # called per sample in the HB and RK4 loops
def kem_interp(s, z0, dz, kem, dkem):
    """k_em at table coordinate s (m), N/A; end value held outside the grid."""
    n = kem.shape[0]
    if n == 1:
        return kem[0]
    i, t, _ = _locate(s, z0, dz, n)
    t2 = t * t
    t3 = t2 * t
    h00 = 2.0 * t3 - 3.0 * t2 + 1.0
    h10 = t3 - 2.0 * t2 + t
    h01 = -2.0 * t3 + 3.0 * t2
    h11 = t3 - t2
    return h00 * kem[i] + h10 * dz * dkem[i] + h01 * kem[i + 1] + h11 * dz * dkem[i + 1]


@njit(cache=True, inline="always")  # called per sample in the HB and RK4 loops
def kem_interp_slope(s, z0, dz, kem, dkem):
    """dk_em/ds at table coordinate s (m), N/(A·m); 0 outside the grid."""
    n = kem.shape[0]
    if n == 1:
        return 0.0
    i, t, inside = _locate(s, z0, dz, n)
    t2 = t * t
    d00 = 6.0 * t2 - 6.0 * t
    d10 = 3.0 * t2 - 4.0 * t + 1.0
    d01 = -6.0 * t2 + 6.0 * t
    d11 = 3.0 * t2 - 2.0 * t
    slope = (d00 * kem[i] + d01 * kem[i + 1]) / dz + d10 * dkem[i] + d11 * dkem[i + 1]
    return slope if inside else 0.0


# The value and slope kernels (and their array loops) are deliberate twins: numba compiles each call
# site to its own scalar loop, with no function argument to dispatch on in the hot path.
@njit(cache=True)
def kem_interp_array(s, z0, dz, kem, dkem):
    """:func:`kem_interp` over a 1-D float64 array of s (m); returns N/A."""
    out = np.empty(s.shape[0])
    for j in range(s.shape[0]):
        out[j] = kem_interp(s[j], z0, dz, kem, dkem)
    return out


@njit(cache=True)
def kem_interp_slope_array(s, z0, dz, kem, dkem):
    """:func:`kem_interp_slope` over a 1-D float64 array of s (m); returns N/(A·m)."""
    out = np.empty(s.shape[0])
    for j in range(s.shape[0]):
        out[j] = kem_interp_slope(s[j], z0, dz, kem, dkem)
    return out
