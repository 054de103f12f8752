"""Kernels: k_em of a chunk of designs at rest, at the |k_em| peak and over the stroke (numba).

Float64 arrays in, one row per design (the design space of ``fwnav design`` evaluates its chunks here).

Each design is a winding (turn convention of :mod:`emfield.geometry`) around a magnet; k_em comes
from the closed form of :mod:`emfield.loop_kernels`. With ``find_peak`` the rest offset is where |k_em|
peaks on s >= 0 (k_em of a symmetric winding is odd, so both signs give the same peak): a scan of
``PEAK_SCAN`` offsets up to past the coil end, then golden-section search in the best bracket.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from emfield.loop_kernels import winding_kem_grid_into, winding_kem_into, winding_workspace

__all__ = ["designs_kem", "PEAK_SCAN", "PEAK_GOLDEN_STEPS"]

PEAK_SCAN = 17
# The bracket is 2/16 of the scan range; 0.618^16 of it is < 1 um for mm coils, where k_em is flat
# to ~1e-7 relative (quadratic near the peak).
PEAK_GOLDEN_STEPS = 16
_INV_PHI = 0.6180339887498949


@njit(cache=True)
def _kem_at(s, radius, height, pol, r1, pitch, n_axial, layers, a, dx, dy, w, one, out, d2buf, mbuf):
    """k_em at one offset s (m), through the workspace (one = a 1-element array)."""
    one[0] = s
    winding_kem_into(one, radius, height, pol, r1, pitch, n_axial, layers, a, dx, dy, w, out, d2buf, mbuf)
    return out[0]


@njit(cache=True)
def _peak(radius, height, pol, r1, pitch, n_axial, layers, a, dx, dy, w, scan, one, out, d2buf, mbuf):
    s_hi = 0.5 * n_axial * pitch + 0.5 * height + 2.0 * (r1 + pitch * layers)
    for i in range(PEAK_SCAN):
        scan[i] = s_hi * i / (PEAK_SCAN - 1)
    winding_kem_into(scan, radius, height, pol, r1, pitch, n_axial, layers, a, dx, dy, w, out, d2buf, mbuf)
    best_i = 0
    best = -1.0
    for i in range(PEAK_SCAN):
        v = abs(out[i])
        if v > best:
            best = v
            best_i = i
    step = s_hi / (PEAK_SCAN - 1)
    lo = max(0.0, (best_i - 1) * step)
    hi = min(s_hi, (best_i + 1) * step)
    s_best = best_i * step
    c = hi - _INV_PHI * (hi - lo)
    d = lo + _INV_PHI * (hi - lo)
    ws = (one, out, d2buf, mbuf)
    fc = abs(_kem_at(c, radius, height, pol, r1, pitch, n_axial, layers, a, dx, dy, w, *ws))
    fd = abs(_kem_at(d, radius, height, pol, r1, pitch, n_axial, layers, a, dx, dy, w, *ws))
    for _ in range(PEAK_GOLDEN_STEPS):
        if fc > fd:
            hi = d
            d = c
            fd = fc
            c = hi - _INV_PHI * (hi - lo)
            fc = abs(_kem_at(c, radius, height, pol, r1, pitch, n_axial, layers, a, dx, dy, w, *ws))
        else:
            lo = c
            c = d
            fc = fd
            d = lo + _INV_PHI * (hi - lo)
            fd = abs(_kem_at(d, radius, height, pol, r1, pitch, n_axial, layers, a, dx, dy, w, *ws))
    if fc > best:
        best = fc
        s_best = c
    if fd > best:
        s_best = d
    return s_best


@njit(cache=True)
def designs_kem(valid, magnet_radius, magnet_height, polarization, first_radius, pitch, n_axial, layers,
                wire_radius, rest_offset, find_peak, amplitude, stroke_u, dx, dy, w):
    """(rest offset used m, k_em at rest N/A, min over the stroke of k_em(rest + A u)/k_em(rest)).

    Parameters
    ----------
    valid, find_peak : bool arrays
        Designs to evaluate (others give NaN) and whether their rest offset is the |k_em| peak.
    magnet_radius, magnet_height, polarization : float64 arrays
        Magnet radius (m), height (m), polarization (T).
    first_radius, pitch, wire_radius : float64 arrays
        Innermost turn-centre radius, turn pitch and bare wire radius, m.
    n_axial, layers : int64 arrays
        Turns per layer and layers.
    rest_offset : float64 array
        Given rest offsets (used where not find_peak), m.
    amplitude : float
        Stroke amplitude A, m.
    stroke_u : float64 array
        Stroke positions as fractions of A (e.g. 21 values in [-1, 1]).
    dx, dy, w : float64 arrays
        Wire cross-section rule.
    """
    n = valid.shape[0]
    rest = np.full(n, np.nan)
    kem = np.full(n, np.nan)
    ratio = np.full(n, np.nan)
    n_stroke = stroke_u.shape[0]
    n_pos = max(PEAK_SCAN, n_stroke)
    d2buf, mbuf = winding_workspace(n_pos, max(1, np.max(n_axial)) if n > 0 else 1)
    out = np.empty(n_pos)
    scan = np.empty(PEAK_SCAN)
    one = np.empty(1)
    offsets = np.empty(n_stroke)
    # a uniform stroke grid lets repeated face distances be shared (emfield.loop_kernels.winding_kem_grid_into)
    du = (stroke_u[n_stroke - 1] - stroke_u[0]) / (n_stroke - 1) if n_stroke > 1 else 0.0
    uniform = du > 0.0
    for j in range(n_stroke):
        if abs(stroke_u[j] - (stroke_u[0] + j * du)) > 4.0 * 2.220446049250313e-16 * (1.0 + abs(stroke_u[j])):
            uniform = False
    s_step = amplitude * du if uniform else 0.0
    for k in range(n):
        if not valid[k]:
            continue
        args = (magnet_radius[k], magnet_height[k], polarization[k], first_radius[k], pitch[k],
                n_axial[k], layers[k], wire_radius[k])
        s0 = rest_offset[k]
        if find_peak[k]:
            s0 = _peak(args[0], args[1], args[2], args[3], args[4], args[5], args[6], args[7], dx, dy, w,
                       scan, one, out, d2buf, mbuf)
        k0 = _kem_at(s0, args[0], args[1], args[2], args[3], args[4], args[5], args[6], args[7], dx, dy, w,
                     one, out, d2buf, mbuf)
        rest[k] = s0
        kem[k] = k0
        if k0 == 0.0:
            ratio[k] = 0.0  # no coupling at rest: nothing to keep over the stroke
            continue
        for j in range(n_stroke):
            offsets[j] = s0 + amplitude * stroke_u[j]
        winding_kem_grid_into(offsets, s_step, args[0], args[1], args[2], args[3], args[4], args[5], args[6],
                              args[7], dx, dy, w, out, d2buf, mbuf)
        worst = math.inf
        for j in range(n_stroke):
            worst = min(worst, out[j] / k0)
        ratio[k] = worst
    return rest, kem, ratio
