"""Kernels: the forces of the resonator over one packed parameter array (:mod:`resonator.layout`).

The one definition of the physics that the time-domain integrators, the sweep loops, the harmonic
balance (:mod:`resonator._hb`) and the diagnosis kernels share: the internal force and its tangents,
the drive gain g(z) (constant or the k_em table), the stored energy, the accelerations of the
2-state current-driven resonator and its one RK4 step. ``@njit(cache=True)``, no objects, no I/O.

Model (resonator coordinate z = magnet displacement from rest, m; table coordinate s = P_ZREST + z)::

    m z'' = g(z) u(t) - internal_force(z, z', p)
    internal_force = k z + k_nl z^3 + k2 z^2 + R z' + c2 z'|z'| + Fc tanh(z'/v_s)
    g(z) = P_KEM0                         (P_COUPLING == 0, constant coupling)
         = kem_interp(P_ZREST + z, table) (P_COUPLING == 1, k_em(s) of the emfield table)

``u`` is the coil current (A) for the actuator; with constant coupling and ``P_KEM0 = 1`` it is a
force (N), with ``P_KEM0 = m`` a base acceleration (m/s^2).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from emfield.interp_kernels import kem_interp, kem_interp_slope
from resonator.layout import (ACCEL_CONST, ACCEL_CONST_FC, ACCEL_TABLE, ACCEL_TABLE_FC, P_C2, P_COUPLING, P_DAMP, P_FC, P_K,
                              P_K2, P_KEM0, P_KNL, P_MASS, P_TAB, P_TAB_DZ, P_TAB_N, P_TAB_Z0, P_VSMOOTH, P_ZREST)

__all__ = [
    "smooth_force", "friction_force", "internal_force", "internal_force_dz", "internal_force_dv",
    "gain", "gain_slope", "potential_energy", "table_range", "gain_samples", "gain_array",
    "accel_kind_of", "rk4_step",
]


# --- shared force kernels -----------------------------------------------------------------------
@njit(cache=True, inline="always")
def smooth_force(z, v, p):
    """Spring (k, k2, k_nl) + viscous (R) + quadratic damping (c2) force, N: internal_force without Fc."""
    return z * (p[P_K] + z * (p[P_K2] + z * p[P_KNL])) + v * (p[P_DAMP] + p[P_C2] * abs(v))


@njit(cache=True, inline="always")
def friction_force(v, p):
    """Smoothed Coulomb friction Fc·tanh(v/v_s), N."""
    return p[P_FC] * np.tanh(v / p[P_VSMOOTH])


@njit(cache=True, inline="always")
def internal_force(z, v, p):
    """Restoring + dissipative force of the resonator, N: m z'' = g(z)·u(t) − internal_force."""
    f = smooth_force(z, v, p)
    if p[P_FC] != 0.0:
        f += friction_force(v, p)
    return f


@njit(cache=True, inline="always")
def internal_force_dz(z, v, p):
    """∂(internal_force)/∂z, N/m (tangent stiffness)."""
    return p[P_K] + z * (2.0 * p[P_K2] + 3.0 * p[P_KNL] * z)


@njit(cache=True, inline="always")
def internal_force_dv(z, v, p):
    """∂(internal_force)/∂v, N·s/m (tangent damping)."""
    d = p[P_DAMP] + 2.0 * p[P_C2] * abs(v)
    fc = p[P_FC]
    if fc != 0.0:
        vs = p[P_VSMOOTH]
        t = np.tanh(v / vs)
        d += fc * (1.0 - t * t) / vs
    return d


@njit(cache=True, inline="always")
def gain(z, p):
    """Drive gain g(z): k_em(P_ZREST + z) in table mode (N/A), else the constant P_KEM0."""
    if p[P_COUPLING] == 0.0:
        return p[P_KEM0]
    n = int(p[P_TAB_N])
    return kem_interp(p[P_ZREST] + z, p[P_TAB_Z0], p[P_TAB_DZ],
                      p[P_TAB:P_TAB + n], p[P_TAB + n:P_TAB + 2 * n])


@njit(cache=True, inline="always")
def gain_slope(z, p):
    """dg/dz: dk_em/ds at P_ZREST + z in table mode (N/(A·m)), else 0."""
    if p[P_COUPLING] == 0.0:
        return 0.0
    n = int(p[P_TAB_N])
    return kem_interp_slope(p[P_ZREST] + z, p[P_TAB_Z0], p[P_TAB_DZ],
                            p[P_TAB:P_TAB + n], p[P_TAB + n:P_TAB + 2 * n])


@njit(cache=True, inline="always")
def potential_energy(z, p):
    """Energy stored in the C elements (k, k2, k_nl), J: k z²/2 + k2 z³/3 + k_nl z⁴/4."""
    z2 = z * z
    return z2 * (0.5 * p[P_K] + z * (p[P_K2] / 3.0 + 0.25 * p[P_KNL] * z))


@njit(cache=True)
def table_range(p):
    """(z_min, z_max) of resonator displacement covered by the table, m; (-inf, inf) without table."""
    if p[P_COUPLING] == 0.0:
        return -np.inf, np.inf
    n = int(p[P_TAB_N])
    z0 = p[P_TAB_Z0] - p[P_ZREST]
    return z0, z0 + (n - 1) * p[P_TAB_DZ]


@njit(cache=True, _nrt=False)
def gain_samples(a, iz, ig, igs, p):
    """Rows of the 2-D array a: a[ig, j] = :func:`gain` (a[iz, j]) and, if igs >= 0,
    a[igs, j] = :func:`gain_slope` (a[iz, j]).

    The coupling branch and the table slicing are hoisted out of the sample loop (per-sample
    :func:`gain` calls cost ~15 ns each even with constant coupling; this costs the interpolation).
    Rows of one array rather than 1-D arguments: a view per argument costs reference counting
    at every call of the harmonic-balance kernels."""
    N = a.shape[1]
    if p[P_COUPLING] == 0.0:
        for j in range(N):
            a[ig, j] = p[P_KEM0]
        if igs >= 0:
            for j in range(N):
                a[igs, j] = 0.0
        return
    n = int(p[P_TAB_N])
    kem = p[P_TAB:P_TAB + n]
    dkem = p[P_TAB + n:P_TAB + 2 * n]
    z0 = p[P_TAB_Z0]
    dz = p[P_TAB_DZ]
    zr = p[P_ZREST]
    if igs >= 0:
        for j in range(N):          # one loop: the cell lookup is shared by value and slope
            s = zr + a[iz, j]
            a[ig, j] = kem_interp(s, z0, dz, kem, dkem)
            a[igs, j] = kem_interp_slope(s, z0, dz, kem, dkem)
    else:
        for j in range(N):
            a[ig, j] = kem_interp(zr + a[iz, j], z0, dz, kem, dkem)


@njit(cache=True)
def gain_array(z, p):
    """:func:`gain` over a 1-D float64 array of displacements z (m)."""
    a = np.empty((2, z.shape[0]))
    for j in range(z.shape[0]):
        a[0, j] = z[j]
    gain_samples(a, np.int64(0), np.int64(1), np.int64(-1), p)
    return a[1].copy()


@njit(cache=True, inline="always")
def _accel_const(z, v, u, p):
    return (p[P_KEM0] * u - smooth_force(z, v, p)) / p[P_MASS]


@njit(cache=True, inline="always")
def _accel_const_fc(z, v, u, p):
    return (p[P_KEM0] * u - smooth_force(z, v, p) - friction_force(v, p)) / p[P_MASS]


@njit(cache=True, inline="always")
def _accel_table(z, v, u, p):
    n = int(p[P_TAB_N])
    g = kem_interp(p[P_ZREST] + z, p[P_TAB_Z0], p[P_TAB_DZ], p[P_TAB:P_TAB + n], p[P_TAB + n:P_TAB + 2 * n])
    return (g * u - smooth_force(z, v, p)) / p[P_MASS]


@njit(cache=True, inline="always")
def _accel_table_fc(z, v, u, p):
    n = int(p[P_TAB_N])
    g = kem_interp(p[P_ZREST] + z, p[P_TAB_Z0], p[P_TAB_DZ], p[P_TAB:P_TAB + n], p[P_TAB + n:P_TAB + 2 * n])
    return (g * u - smooth_force(z, v, p) - friction_force(v, p)) / p[P_MASS]


@njit(cache=True)
def _accel_kind(z, v, u, p, kind):
    """Acceleration z'' (m/s²) of the current-driven resonator for ``kind`` (:func:`accel_kind_of`)."""
    if kind == ACCEL_CONST:
        return _accel_const(z, v, u, p)
    elif kind == ACCEL_CONST_FC:
        return _accel_const_fc(z, v, u, p)
    elif kind == ACCEL_TABLE:
        return _accel_table(z, v, u, p)
    return _accel_table_fc(z, v, u, p)


@njit(cache=True)
def accel_kind_of(p):
    """The ``kind`` of :func:`_accel_kind` matching the coupling and friction of ``p``."""
    if p[P_COUPLING] != 0.0:
        return ACCEL_TABLE_FC if p[P_FC] != 0.0 else ACCEL_TABLE
    return ACCEL_CONST_FC if p[P_FC] != 0.0 else ACCEL_CONST


@njit(cache=True, inline="always")
def rk4_step(z, v, h, u0, um, u1, p, kind):
    """One classical RK4 step of the 2-state current-driven resonator (the one RK4 of the
    time-domain engine, the harmonic balance's time-domain fallback and the diagnosis ring-down):
    drive u0, um, u1 at the start, middle and end of the step; ``kind`` as
    :func:`_accel_kind`. Returns (z, v)."""
    a1 = _accel_kind(z, v, u0, p, kind)
    z2 = z + 0.5 * h * v
    v2 = v + 0.5 * h * a1
    a2 = _accel_kind(z2, v2, um, p, kind)
    z3 = z + 0.5 * h * v2
    v3 = v + 0.5 * h * a2
    a3 = _accel_kind(z3, v3, um, p, kind)
    z4 = z + h * v3
    v4 = v + h * a3
    a4 = _accel_kind(z4, v4, u1, p, kind)
    return z + h / 6.0 * (v + 2.0 * v2 + 2.0 * v3 + v4), v + h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
