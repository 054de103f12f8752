"""Harmonic-balance kernels: the measures of a Fourier series (extrema of the waveform, state at
τ = 0) and the linear start guess."""

from __future__ import annotations

import numpy as np
from numba import njit

from resonator._hb.aft_kernels import _TWO_PI
from resonator._hb.friction_kernels import _series_derivs
from resonator.force_kernels import gain, internal_force_dv, internal_force_dz
from resonator.layout import P_MASS


# ----------------------------------------------------------------------------------------------
# waveform measures
# ----------------------------------------------------------------------------------------------
# Newton on z_τ = 0 stops after a step below this (rad): with quadratic convergence the
# extremum time is then exact to ~1e-12 rad and the value to rounding
_EXTREMUM_STEP_TOL = 1e-6


@njit(cache=True, _nrt=False)
def _extrema(x, H, ct, st, a, row):
    """:func:`waveform_extrema` with the grid values of z in a[row] (a buffer: the grid is summed
    harmonic by harmonic, which vectorises over the samples)."""
    N = ct.shape[1]
    x0 = x[0]
    for j in range(N):
        a[row, j] = x0
    for k in range(1, H + 1):
        xa = x[2 * k - 1]
        xb = x[2 * k]
        for j in range(N):
            a[row, j] += xa * ct[k, j] + xb * st[k, j]
    jmax = 0
    jmin = 0
    zmax = -np.inf
    zmin = np.inf
    for j in range(N):
        zz = a[row, j]
        if zz > zmax:
            zmax = zz
            jmax = j
        if zz < zmin:
            zmin = zz
            jmin = j
    h = _TWO_PI / N
    for pass_ in range(2):
        jc = jmax if pass_ == 0 else jmin
        best = zmax if pass_ == 0 else zmin
        t0 = jc * h
        zl = a[row, (jc - 1) % N]
        zr = a[row, (jc + 1) % N]
        den = zl - 2.0 * best + zr
        tau = t0 + 0.5 * h * (zl - zr) / den if den != 0.0 else t0
        if not (t0 - h < tau < t0 + h):
            tau = t0
        for it in range(8):
            zz, d1, d2, _ = _series_derivs(x, H, tau)
            if (pass_ == 0 and zz > best) or (pass_ == 1 and zz < best):
                best = zz
            if d2 == 0.0 or (pass_ == 0 and d2 > 0.0) or (pass_ == 1 and d2 < 0.0):
                break                           # not near the extremum: keep the best value
            tn = tau - d1 / d2
            if tn > t0 + h:
                tn = t0 + h
            elif tn < t0 - h:
                tn = t0 - h
            done = abs(tn - tau) < _EXTREMUM_STEP_TOL
            tau = tn
            if done:
                zz, d1, d2, _ = _series_derivs(x, H, tau)
                if (pass_ == 0 and zz > best) or (pass_ == 1 and zz < best):
                    best = zz
                break
        if pass_ == 0:
            zmax = best
        else:
            zmin = best
    return zmax, zmin


@njit(cache=True)
def waveform_extrema(x, H, ct, st):
    """(max z, min z) over one period of the series (grid search on the AFT samples, then
    Newton on z_τ = 0 from the vertex of the parabola through the three samples around the grid
    extremum, bounded to one grid cell)."""
    return _extrema(x, H, ct, st, np.empty((1, ct.shape[1])), np.int64(0))


@njit(cache=True, inline="always")
def _state_at_zero(x, omega, H):
    """(z, v) at τ = 0 (phase zero of the drive)."""
    z = x[0]
    v = 0.0
    for k in range(1, H + 1):
        z += x[2 * k - 1]
        v += k * x[2 * k]
    return z, omega * v


@njit(cache=True)
def linear_guess(omega, U, p, H):
    """Series of the linearised oscillator about z = 0 (start value for Newton)."""
    n = 2 * H + 1
    x = np.zeros(n)
    m = p[P_MASS]
    kk = internal_force_dz(0.0, 0.0, p)
    cc = internal_force_dv(0.0, 0.0, p)
    g0 = gain(0.0, p)
    re = kk - m * omega * omega
    im = cc * omega
    den = re * re + im * im
    # Z = g0 U / (re + i im); z = Re(Z e^{iωt}) = Re Z cos − Im Z sin
    x[1] = g0 * U * re / den
    x[2] = g0 * U * im / den
    return x
