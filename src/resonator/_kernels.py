"""Kernels: numba functions of the resonator over one packed float64 parameter array.

No objects, no I/O: plain float64 arrays and floats only, ``@njit(cache=True)`` everywhere, so that the
time-domain integrators here, the harmonic balance (``_hb_kernels``) and the diagnosis share one
definition of the physics.

Model (resonator coordinate z = magnet displacement from rest, m; table coordinate s = P_ZREST + z)::

    m z'' = g(z) u(t) - internal_force(z, z', p)
    internal_force = k z + k_nl z^3 + k2 z^2 + R z' + c2 z'|z'| + Fc tanh(z'/v_s)
    g(z) = P_KEM0                         (P_COUPLING == 0, constant coupling)
         = kem_interp(P_ZREST + z, table) (P_COUPLING == 1, k_em(s) of the emfield table)

``u`` is the coil current (A) for the actuator; with constant coupling and ``P_KEM0 = 1`` it is a
force (N), with ``P_KEM0 = m`` a base acceleration (m/s^2).

Parameter array ``p`` (the layout of docs/architecture.md; this module owns the constants):

====  ============  ==============================================================================
idx   name          meaning
====  ============  ==============================================================================
0     P_MASS        m, kg
1     P_DAMP        R_eq, N·s/m
2     P_K           k, N/m
3     P_KNL         k_nl (cubic stiffness), N/m^3
4     P_K2          k2 (quadratic stiffness), N/m^2
5     P_C2          c2 (quadratic damping, force c2·v·|v|), N·s^2/m^2
6     P_FC          Coulomb friction force Fc, N
7     P_VSMOOTH     friction smoothing speed v_s, m/s (force Fc·tanh(v/v_s))
8     P_COUPLING    0 = constant gain P_KEM0, 1 = table k_em(P_ZREST + z)
9     P_KEM0        constant gain (k_em at rest for current drive, N/A; 1 for force; m for base accel.)
10    P_ZREST       rest offset s_rest, m (table coordinate at z = 0)
11    P_RB          coil resistance R_b, ohm
12    P_L           coil inductance L, H
13    P_TAB_N       number of table points n (0 when no table)
14    P_TAB_Z0      table start z0, m
15    P_TAB_DZ      table step dz, m
16..  P_TAB         kem[0..n-1] (N/A) then dkem[0..n-1] (N/(A·m))
====  ============  ==============================================================================

Coulomb friction is smoothed as ``Fc·tanh(v/v_s)``: exact ``Fc·sign(v)`` for ``|v| >> v_s``; below
``v_s`` it acts as a viscous damper ``Fc/v_s`` (no stick phase). The ledger counts its power
``Fc·tanh(v/v_s)·v >= 0`` as dissipation, so the smoothing never creates energy.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit, prange

from emfield.interp import kem_interp, kem_interp_slope

__all__ = [
    "P_MASS", "P_DAMP", "P_K", "P_KNL", "P_K2", "P_C2", "P_FC", "P_VSMOOTH", "P_COUPLING",
    "P_KEM0", "P_ZREST", "P_RB", "P_L", "P_TAB_N", "P_TAB_Z0", "P_TAB_DZ", "P_TAB", "P_FIXED_SIZE",
    "COUPLING_CONSTANT", "COUPLING_TABLE",
    "internal_force", "internal_force_dz", "internal_force_dv", "gain", "gain_slope",
    "potential_energy", "table_range",
]

# --- parameter indices (docs/architecture.md) -------------------------------------------------
P_MASS = 0
P_DAMP = 1
P_K = 2
P_KNL = 3
P_K2 = 4
P_C2 = 5
P_FC = 6
P_VSMOOTH = 7
P_COUPLING = 8
P_KEM0 = 9
P_ZREST = 10
P_RB = 11
P_L = 12
P_TAB_N = 13
P_TAB_Z0 = 14
P_TAB_DZ = 15
P_TAB = 16  # first table value; kem occupies [P_TAB, P_TAB+n), dkem [P_TAB+n, P_TAB+2n)
P_FIXED_SIZE = 16  # length of p without table data

COUPLING_CONSTANT = 0.0
COUPLING_TABLE = 1.0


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


# --- drives -----------------------------------------------------------------------------------
# Packed drive array ``d`` (built by resonator.drive):
#   multisine:  [D_MULTISINE, n, offset, A_0, omega_0, phi_0, ..., A_{n-1}, omega_{n-1}, phi_{n-1}]
#               u(t) = offset + sum_c A_c sin(omega_c t + phi_c)   (A peak, omega rad/s, phi rad)
#   sampled:    [D_SAMPLED, n, t0, dt, u_0, ..., u_{n-1}]  linear between samples, end values held
D_MULTISINE = 0.0
D_SAMPLED = 1.0


@njit(cache=True)
def drive_value(t, d):
    """Drive u(t) (A for current drive, V for voltage drive)."""
    if d[0] == D_MULTISINE:
        n = int(d[1])
        u = d[2]
        for c in range(n):
            u += d[3 + 3 * c] * np.sin(d[4 + 3 * c] * t + d[5 + 3 * c])
        return u
    n = int(d[1])
    x = (t - d[2]) / d[3]
    if x <= 0.0:
        return d[4]
    if x >= n - 1:
        return d[3 + n]
    i = int(x)
    f = x - i
    return d[4 + i] * (1.0 - f) + d[5 + i] * f


@njit(cache=True)
def drive_slope(t, d):
    """du/dt (A/s or V/s); 0 outside a sampled waveform."""
    if d[0] == D_MULTISINE:
        n = int(d[1])
        s = 0.0
        for c in range(n):
            w = d[4 + 3 * c]
            s += d[3 + 3 * c] * w * np.cos(w * t + d[5 + 3 * c])
        return s
    n = int(d[1])
    x = (t - d[2]) / d[3]
    if x < 0.0 or x >= n - 1:
        return 0.0
    i = int(x)
    return (d[5 + i] - d[4 + i]) / d[3]


# --- time-domain right-hand side ----------------------------------------------------------------
# Drive modes: current source (Sf, the paper's), voltage source (Se) with the current as a state
# (L > 0) or algebraic (L = 0).
MODE_CURRENT = 0
MODE_VOLTAGE = 1
MODE_VOLTAGE_ALGEBRAIC = 2

# State vector y: z, v, i, then running integrals (J) of the element powers for the Bond Graph ledger.
Y_Z = 0
Y_V = 1
Y_I = 2          # coil current in voltage mode (state); unused (0) in current/algebraic mode
Q_SOURCE = 3     # ∫ U i dt, the source (Sf or Se)
Q_JOULE = 4      # ∫ R_b i² dt
Q_DAMP = 5       # ∫ R_eq v² dt
Q_C2 = 6         # ∫ c2 |v|³ dt
Q_FC = 7         # ∫ Fc tanh(v/v_s) v dt
Q_MGY = 8        # ∫ k_em v i dt  (gyrator: electrical in = mechanical out)
N_STATE = 9
N_PHYS = 3       # components under error control

# Integrator status codes (resonator.simulate turns them into messages).
ST_OK = 0
ST_LEFT_TABLE = 1
ST_ESCAPED = 2
ST_NONFINITE = 3
ST_STEP_UNDERFLOW = 4
ST_MAX_STEPS = 5
ST_NOT_CONVERGED = 6


@njit(cache=True)
def coil_current(t, y, p, d, mode):
    """Coil current i (A) at (t, y) in the given drive mode."""
    if mode == MODE_CURRENT:
        return drive_value(t, d)
    if mode == MODE_VOLTAGE:
        return y[Y_I]
    return (drive_value(t, d) - gain(y[Y_Z], p) * y[Y_V]) / p[P_RB]


@njit(cache=True)
def coil_voltage(t, y, p, d, mode):
    """Coil terminal voltage U (V): the drive in voltage mode, R_b i + L di/dt + k_em v in current mode."""
    if mode == MODE_CURRENT:
        return p[P_RB] * drive_value(t, d) + p[P_L] * drive_slope(t, d) + gain(y[Y_Z], p) * y[Y_V]
    return drive_value(t, d)


@njit(cache=True)
def rhs(t, y, p, d, mode, dy):
    """dy/dt of the full state (motion, coil current, power integrals) into ``dy``."""
    z = y[Y_Z]
    v = y[Y_V]
    g = gain(z, p)
    rb = p[P_RB]
    if mode == MODE_CURRENT:
        i = drive_value(t, d)
        u = rb * i + p[P_L] * drive_slope(t, d) + g * v
        dy[Y_I] = 0.0
    elif mode == MODE_VOLTAGE:
        i = y[Y_I]
        u = drive_value(t, d)
        dy[Y_I] = (u - rb * i - g * v) / p[P_L]
    else:
        u = drive_value(t, d)
        i = (u - g * v) / rb
        dy[Y_I] = 0.0
    dy[Y_Z] = v
    dy[Y_V] = (g * i - internal_force(z, v, p)) / p[P_MASS]
    dy[Q_SOURCE] = u * i
    dy[Q_JOULE] = rb * i * i
    dy[Q_DAMP] = p[P_DAMP] * v * v
    dy[Q_C2] = p[P_C2] * v * v * abs(v)
    fc = p[P_FC]
    dy[Q_FC] = fc * np.tanh(v / p[P_VSMOOTH]) * v if fc != 0.0 else 0.0
    dy[Q_MGY] = g * v * i


@njit(cache=True)
def _check_state(y, zlo, zhi, zlim):
    """Status after a step: left the table, escaped past zlim, or non-finite."""
    z = y[Y_Z]
    for j in range(N_STATE):
        if not np.isfinite(y[j]):
            return ST_NONFINITE
    if z < zlo or z > zhi:
        return ST_LEFT_TABLE
    if abs(z) > zlim:
        return ST_ESCAPED
    return ST_OK


@njit(cache=True)
def integrate_rk4(y0, t0, h, n_steps, every, p, d, mode, zlo, zhi, zlim, out):
    """Classical RK4 with fixed step h; stores y every ``every`` steps into out[k] (out[0] = y0).

    Returns (status, steps_done). ``out`` has shape (n_steps // every + 1, N_STATE).
    """
    y = y0.copy()
    k1 = np.empty(N_STATE)
    k2 = np.empty(N_STATE)
    k3 = np.empty(N_STATE)
    k4 = np.empty(N_STATE)
    tmp = np.empty(N_STATE)
    out[0, :] = y
    row = 1
    for s in range(n_steps):
        t = t0 + s * h
        rhs(t, y, p, d, mode, k1)
        for j in range(N_STATE):
            tmp[j] = y[j] + 0.5 * h * k1[j]
        rhs(t + 0.5 * h, tmp, p, d, mode, k2)
        for j in range(N_STATE):
            tmp[j] = y[j] + 0.5 * h * k2[j]
        rhs(t + 0.5 * h, tmp, p, d, mode, k3)
        for j in range(N_STATE):
            tmp[j] = y[j] + h * k3[j]
        rhs(t + h, tmp, p, d, mode, k4)
        for j in range(N_STATE):
            y[j] += h / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
        st = _check_state(y, zlo, zhi, zlim)
        if st != ST_OK:
            return st, s + 1
        if (s + 1) % every == 0:
            out[row, :] = y
            row += 1
    return ST_OK, n_steps


# Dormand–Prince 5(4) tableau (Hairer, Nørsett & Wanner, dopri5), FSAL, with its 4th-order dense output.
_A21 = 1.0 / 5.0
_A31, _A32 = 3.0 / 40.0, 9.0 / 40.0
_A41, _A42, _A43 = 44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0
_A51, _A52, _A53, _A54 = 19372.0 / 6561.0, -25360.0 / 2187.0, 64448.0 / 6561.0, -212.0 / 729.0
_A61, _A62, _A63, _A64, _A65 = (9017.0 / 3168.0, -355.0 / 33.0, 46732.0 / 5247.0, 49.0 / 176.0,
                                -5103.0 / 18656.0)
_A71, _A73, _A74, _A75, _A76 = 35.0 / 384.0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0, 11.0 / 84.0
_C2, _C3, _C4, _C5 = 0.2, 0.3, 0.8, 8.0 / 9.0
_E1, _E3, _E4, _E5, _E6, _E7 = (71.0 / 57600.0, -71.0 / 16695.0, 71.0 / 1920.0, -17253.0 / 339200.0,
                                22.0 / 525.0, -1.0 / 40.0)
_D1, _D3, _D4, _D5, _D6, _D7 = (-12715105075.0 / 11282082432.0, 87487479700.0 / 32700410799.0,
                                -10690763975.0 / 1880347072.0, 701980252875.0 / 199316789632.0,
                                -1453857185.0 / 822651844.0, 69997945.0 / 29380423.0)
_SAFETY = 0.9
_FAC_MIN = 0.2
_FAC_MAX = 10.0


@njit(cache=True)
def integrate_dopri5(y0, t0, t_out, h0, rtol, atol, max_steps, p, d, mode, zlo, zhi, zlim, out):
    """Adaptive Dormand–Prince 5(4) from t0 to t_out[-1]; dense output at the sorted times t_out.

    Error control on z, v, i: err = rms_j(e_j / (atol_j + rtol·max(|y_j|, |y_new,j|))) <= 1.
    Returns (status, accepted_steps, rejected_steps, t_reached); ``out`` has shape (len(t_out), N_STATE).
    """
    n_out = t_out.shape[0]
    y = y0.copy()
    ynew = np.empty(N_STATE)
    k1 = np.empty(N_STATE)
    k2 = np.empty(N_STATE)
    k3 = np.empty(N_STATE)
    k4 = np.empty(N_STATE)
    k5 = np.empty(N_STATE)
    k6 = np.empty(N_STATE)
    k7 = np.empty(N_STATE)
    tmp = np.empty(N_STATE)
    t = t0
    t_end = t_out[n_out - 1]
    h = min(h0, t_end - t0) if t_end > t0 else h0
    rhs(t, y, p, d, mode, k1)
    iout = 0
    while iout < n_out and t_out[iout] <= t:
        out[iout, :] = y
        iout += 1
    accepted = 0
    rejected = 0
    while t < t_end:
        if accepted + rejected >= max_steps:
            return ST_MAX_STEPS, accepted, rejected, t
        if h < 1e-14 * max(abs(t), 1e-300) or h <= 0.0:
            return ST_STEP_UNDERFLOW, accepted, rejected, t
        last = t + h >= t_end
        if last:
            h = t_end - t
        for j in range(N_STATE):
            tmp[j] = y[j] + h * _A21 * k1[j]
        rhs(t + _C2 * h, tmp, p, d, mode, k2)
        for j in range(N_STATE):
            tmp[j] = y[j] + h * (_A31 * k1[j] + _A32 * k2[j])
        rhs(t + _C3 * h, tmp, p, d, mode, k3)
        for j in range(N_STATE):
            tmp[j] = y[j] + h * (_A41 * k1[j] + _A42 * k2[j] + _A43 * k3[j])
        rhs(t + _C4 * h, tmp, p, d, mode, k4)
        for j in range(N_STATE):
            tmp[j] = y[j] + h * (_A51 * k1[j] + _A52 * k2[j] + _A53 * k3[j] + _A54 * k4[j])
        rhs(t + _C5 * h, tmp, p, d, mode, k5)
        for j in range(N_STATE):
            tmp[j] = y[j] + h * (_A61 * k1[j] + _A62 * k2[j] + _A63 * k3[j] + _A64 * k4[j] + _A65 * k5[j])
        rhs(t + h, tmp, p, d, mode, k6)
        for j in range(N_STATE):
            ynew[j] = y[j] + h * (_A71 * k1[j] + _A73 * k3[j] + _A74 * k4[j] + _A75 * k5[j] + _A76 * k6[j])
        rhs(t + h, ynew, p, d, mode, k7)
        err = 0.0
        for j in range(N_PHYS):
            e = h * (_E1 * k1[j] + _E3 * k3[j] + _E4 * k4[j] + _E5 * k5[j] + _E6 * k6[j] + _E7 * k7[j])
            sc = atol[j] + rtol * max(abs(y[j]), abs(ynew[j]))
            err += (e / sc) ** 2
        err = np.sqrt(err / N_PHYS)
        if not np.isfinite(err):
            h *= _FAC_MIN
            rejected += 1
            continue
        if err <= 1.0:
            # dense output on [t, t+h] for every requested time inside
            while iout < n_out and (t_out[iout] <= t + h or last):
                theta = (t_out[iout] - t) / h
                th1 = 1.0 - theta
                for j in range(N_STATE):
                    ydiff = ynew[j] - y[j]
                    bspl = h * k1[j] - ydiff
                    c4 = ydiff - h * k7[j] - bspl
                    c5 = h * (_D1 * k1[j] + _D3 * k3[j] + _D4 * k4[j] + _D5 * k5[j] + _D6 * k6[j]
                              + _D7 * k7[j])
                    out[iout, j] = y[j] + theta * (ydiff + th1 * (bspl + theta * (c4 + th1 * c5)))
                iout += 1
            t = t_end if last else t + h
            for j in range(N_STATE):
                y[j] = ynew[j]
                k1[j] = k7[j]
            accepted += 1
            st = _check_state(y, zlo, zhi, zlim)
            if st != ST_OK:
                return st, accepted, rejected, t
            fac = _FAC_MAX if err == 0.0 else min(_FAC_MAX, max(_FAC_MIN, _SAFETY * err ** -0.2))
            h *= fac
        else:
            rejected += 1
            h *= max(_FAC_MIN, _SAFETY * err ** -0.2)
    return ST_OK, accepted, rejected, t


@njit(cache=True)
def coil_outputs(t, ys, p, d, mode, current, voltage):
    """Coil current (A) and terminal voltage (V) at each row of the state history ``ys``."""
    for k in range(t.shape[0]):
        current[k] = coil_current(t[k], ys[k], p, d, mode)
        voltage[k] = coil_voltage(t[k], ys[k], p, d, mode)


# --- steady-state sweep engine (sinusoidal current drive, state carried from point to point) -----
# Per-point scalar outputs, columns of the ``scalars`` array of the sweep kernels.
S_AMPLITUDE = 0   # half peak-to-peak of z (trigonometric interpolant of the converged cycle), m
S_OFFSET = 1      # mean of z over the cycle, m
S_P_SOURCE = 2    # <U i> = <R_b i²> + <k_em ż i> (the L term averages to 0 over a period), W
S_P_JOULE = 3     # <R_b i²>, W
S_P_MGY = 4       # <k_em ż i>, W
S_P_DAMP = 5      # <R_eq ż²>, W
S_P_C2 = 6        # <c2 |ż|³>, W
S_P_FC = 7        # <Fc tanh(ż/v_s) ż>, W
S_CYCLES = 8      # cycles integrated at this point (transient + the recorded one)
S_ERROR = 9       # estimated distance of the recorded cycle's start from the periodic orbit (relative)
S_STATUS = 10     # ST_OK, ST_NOT_CONVERGED or a divergence code
S_STEPS = 11      # RK4 steps per drive period used at this point (sized from the fastest time scale)
N_SCALARS = 12
_PEAK_HARMONICS = 24     # harmonics used to locate the extrema of the trigonometric interpolant
_PEAK_NEWTON_ITERS = 8


# Four accelerations, selected by an integer ``kind`` fixed for a whole run (a branch the CPU predicts;
# a branch on the float Fc inside the step let LLVM evaluate tanh speculatively at every call, ~2-3x
# slower). A run-time kind compiles each kernel once; a literal kind (numba.literally) compiled every
# caller once per kind, several seconds each on a cold cache, for no measured gain in steps per second.
ACCEL_CONST = 0
ACCEL_CONST_FC = 1
ACCEL_TABLE = 2
ACCEL_TABLE_FC = 3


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


@njit(cache=True)
def fastest_rate_rad_per_s(p, amplitude_m):
    """Largest rate of the unforced mechanics at displacement amplitude ``amplitude_m``, rad/s:
    the frequency of the tangent stiffness at the largest displacement (k + 2|k2|A + 3 k_nl A²,
    hardening only) and the damping rate R/m. The RK4 step is sized from it, not only from the
    drive period."""
    m = p[P_MASS]
    kt = abs(p[P_K]) + 2.0 * abs(p[P_K2]) * amplitude_m + 3.0 * max(p[P_KNL], 0.0) * amplitude_m * amplitude_m
    return max(np.sqrt(kt / m), p[P_DAMP] / m)


@njit(cache=True)
def steps_per_period_with(n_min, n_fast, omega, p, amplitude_m):
    """Even RK4 steps per drive period (angular frequency ``omega``): at least ``n_min`` and at
    least ``n_fast`` per period of the fastest mechanical rate at ``amplitude_m`` — the one rule by
    which every RK4 caller (sweeps, :func:`resonator.simulate.simulate`, the power ledger) sizes
    its step, so a whole number of steps spans the drive period."""
    ratio = fastest_rate_rad_per_s(p, amplitude_m) / omega
    n = n_min
    if ratio * n_fast > n_min:
        n = int(min(np.ceil(ratio * n_fast), MAX_STEPS_PER_PERIOD))
    return n + (n % 2)


@njit(cache=True)
def steps_per_period_for(n_min, omega, p, amplitude_m):
    """:func:`steps_per_period_with` at ``MIN_STEPS_FAST_PERIOD`` per fastest period: enough for a
    steady state, whose free oscillation has decayed, to stay stable and accurate."""
    return steps_per_period_with(n_min, MIN_STEPS_FAST_PERIOD, omega, p, amplitude_m)


@njit(cache=True)
def _rk4_cycle(z, v, p, su, n, h, zlo, zhi, zlim, zs, vs, record, kind):
    """One drive period of RK4 for the 2-state current-driven system; su = u at the half steps."""
    zmin = np.inf
    zmax = -np.inf
    for k in range(n):
        if record:
            zs[k] = z
            vs[k] = v
        z, v = rk4_step(z, v, h, su[2 * k], su[2 * k + 1], su[2 * k + 2], p, kind)
        if z < zmin:
            zmin = z
        if z > zmax:
            zmax = z
    # range checks first: a blow-up inside the period shows as |z| -> inf before it turns into NaN
    st = ST_OK
    if zmin < zlo or zmax > zhi:
        st = ST_LEFT_TABLE
    elif max(-zmin, zmax) > zlim:
        st = ST_ESCAPED
    elif not (np.isfinite(z) and np.isfinite(v)):
        st = ST_NONFINITE
    return z, v, zmin, zmax, st


@njit(cache=True)
def _extremum(theta, a, b, nh, sign):
    """Newton refinement of a maximum (sign=1) or minimum (sign=-1) of sum a_h cos hθ + b_h sin hθ."""
    for _ in range(_PEAK_NEWTON_ITERS):
        d1 = 0.0
        d2 = 0.0
        for hh in range(1, nh + 1):
            c = np.cos(hh * theta)
            s = np.sin(hh * theta)
            d1 += hh * (b[hh] * c - a[hh] * s)
            d2 -= hh * hh * (a[hh] * c + b[hh] * s)
        if sign * d2 >= 0.0:
            break
        step = -d1 / d2
        if abs(step) > 0.2:
            step = 0.2 if step > 0 else -0.2
        theta += step
        if abs(step) < 1e-13:
            break
    f = a[0]
    for hh in range(1, nh + 1):
        f += a[hh] * np.cos(hh * theta) + b[hh] * np.sin(hh * theta)
    return f


@njit(cache=True)
def analyse_cycle(zs, vs, su, n, p, n_harm, harm_amp, harm_phase, scalars):
    """Amplitude, offset, harmonics 1..n_harm and mean powers of one sampled steady-state cycle.

    zs, vs: n samples of z, ż at θ_k = 2πk/n of the drive u = su[2k] = A sin θ_k. Harmonic h is
    reported as z_h(t) = harm_amp[h-1]·sin(h θ + harm_phase[h-1]).
    """
    nh_all = n // 2 - 1
    a = np.zeros(nh_all + 1)
    b = np.zeros(nh_all + 1)
    ct = np.empty(n)
    stt = np.empty(n)
    for k in range(n):
        ct[k] = np.cos(2.0 * np.pi * k / n)
        stt[k] = np.sin(2.0 * np.pi * k / n)
    mean = 0.0
    kmax = 0
    kmin = 0
    for k in range(n):
        mean += zs[k]
        if zs[k] > zs[kmax]:
            kmax = k
        if zs[k] < zs[kmin]:
            kmin = k
    a[0] = mean / n
    for hh in range(1, nh_all + 1):
        sa = 0.0
        sb = 0.0
        for k in range(n):
            idx = (hh * k) % n
            sa += zs[k] * ct[idx]
            sb += zs[k] * stt[idx]
        a[hh] = 2.0 * sa / n
        b[hh] = 2.0 * sb / n
    nh = min(nh_all, _PEAK_HARMONICS)
    zhi = _extremum(2.0 * np.pi * kmax / n, a, b, nh, 1.0)
    zlo = _extremum(2.0 * np.pi * kmin / n, a, b, nh, -1.0)
    zhi = max(zhi, zs[kmax])
    zlo = min(zlo, zs[kmin])
    scalars[S_AMPLITUDE] = 0.5 * (zhi - zlo)
    scalars[S_OFFSET] = a[0]
    for hh in range(1, n_harm + 1):
        if hh <= nh_all:
            harm_amp[hh - 1] = np.hypot(a[hh], b[hh])
            harm_phase[hh - 1] = np.arctan2(a[hh], b[hh])
        else:
            harm_amp[hh - 1] = 0.0
            harm_phase[hh - 1] = 0.0
    pj = 0.0
    pm = 0.0
    pd = 0.0
    pc2 = 0.0
    pfc = 0.0
    rb = p[P_RB]
    fc = p[P_FC]
    for k in range(n):
        i = su[2 * k]
        v = vs[k]
        pj += rb * i * i
        pm += gain(zs[k], p) * v * i
        pd += p[P_DAMP] * v * v
        pc2 += p[P_C2] * v * v * abs(v)
        if fc != 0.0:
            pfc += fc * np.tanh(v / p[P_VSMOOTH]) * v
    scalars[S_P_JOULE] = pj / n
    scalars[S_P_MGY] = pm / n
    scalars[S_P_SOURCE] = (pj + pm) / n
    scalars[S_P_DAMP] = pd / n
    scalars[S_P_C2] = pc2 / n
    scalars[S_P_FC] = pfc / n


# Transient acceleration (``accelerate``): the period map near its fixed point is x -> x* + M (x - x*),
# with M the 2x2 monodromy. Three consecutive cycle-to-cycle differences d0, d1, d2 give M = [d1 d2][d0 d1]^-1
# (exact for a linear resonator), and x* = x + (I - M)^-1 M d2 — a secant (Newton-like) step to the periodic
# orbit. It is taken only when M is contracting (spectral radius < _EXTRAP_RHO_MAX, i.e. the orbit being
# approached is stable — so jumps and hysteresis are unchanged) and the step is moderate; integration then
# continues and the point is still declared by the cycle-to-cycle criterion.
# Grouped arguments of the sweep kernels (numba takes namedtuples as typed tuples).
SweepSettings = namedtuple("SweepSettings", "steps_per_period tol min_cycles max_cycles n_harm accelerate")
MotionLimits = namedtuple("MotionLimits", "zlo zhi zlim")  # table range and escape limit of z, m
SweepOut = namedtuple("SweepOut", "scalars harm_amp harm_phase")  # [sweep, frequency, ...] result arrays

MIN_STEPS_FAST_PERIOD = 32  # RK4 steps per period of the fastest mechanical rate (stable below ~2.3)
MAX_STEPS_PER_PERIOD = 1 << 22  # refuse-level bound; callers estimate the work before they start
_STEP_REFINEMENTS = 3       # a divergence that vanishes with a 4x finer step was numerical, not physical
_EXTRAP_RHO_MAX = 0.95
_EXTRAP_STEP_MAX = 0.5     # largest step, relative to the amplitude (energy norm)
_EXTRAP_MAX = 4            # extrapolations per frequency
_EXTRAP_COLLINEAR = 1e-6   # |det[d0 d1]| / (|d0||d1|) below this: differences too collinear to invert
_TOL_FLOOR = 1e-3          # e <= tol * this: converged whatever the measured ratio (round-off level)


@njit(cache=True)
def _extrapolation_step(a, c, b, d, e, f):
    """Secant step s = (I − M)^-1 M d2 from differences d0 = (a, c), d1 = (b, d), d2 = (e, f).

    Returns (ok, s_0, s_1, spectral radius of M)."""
    det1 = a * d - b * c
    n0 = np.hypot(a, c)
    n1 = np.hypot(b, d)
    if not (abs(det1) > _EXTRAP_COLLINEAR * n0 * n1) or n0 == 0.0 or n1 == 0.0:
        return False, 0.0, 0.0, 1.0
    m11 = (b * d - e * c) / det1
    m12 = (a * e - b * b) / det1
    m21 = (d * d - c * f) / det1
    m22 = (a * f - b * d) / det1
    tr = m11 + m22
    dt = m11 * m22 - m12 * m21
    disc = tr * tr - 4.0 * dt
    if disc < 0.0:
        rho = np.sqrt(max(dt, 0.0))
    else:
        sq = np.sqrt(disc)
        rho = max(abs(0.5 * (tr + sq)), abs(0.5 * (tr - sq)))
    if not (rho < _EXTRAP_RHO_MAX):
        return False, 0.0, 0.0, rho
    y0 = m11 * e + m12 * f
    y1 = m21 * e + m22 * f
    deta = (1.0 - m11) * (1.0 - m22) - m12 * m21
    if deta == 0.0:
        return False, 0.0, 0.0, rho
    s0 = ((1.0 - m22) * y0 + m12 * y1) / deta
    s1 = (m21 * y0 + (1.0 - m11) * y1) / deta
    return True, s0, s1, rho


@njit(cache=True)
def _sweep_one(s, p, freqs, amp_peak, settings, limits, z_init, v_init, out_arrays, kind):
    """One sweep: frequencies freqs[s, :] in the given order at drive peak amp_peak[s], state carried.

    z_init[s], v_init[s] give the starting state and receive the final one; ``kind`` is
    :func:`accel_kind_of` (p); ``accelerate`` enables the secant extrapolation described above.
    """
    n, tol, min_cycles, max_cycles, n_harm, accelerate = settings
    zlo, zhi, zlim = limits
    scalars, harm_amp, harm_phase = out_arrays
    nf = freqs.shape[1]
    amp = amp_peak[s]
    omega_n = np.sqrt(max(p[P_K], 0.0) / p[P_MASS])
    cap = n
    su = np.empty(2 * cap + 1)
    zs = np.empty(cap)
    vs = np.empty(cap)
    z = z_init[s]
    v = v_init[s]
    a_prev = abs(z)
    failed = ST_OK
    for j in range(nf):
        out = scalars[s, j]
        if failed != ST_OK:
            out[S_STATUS] = failed
            out[S_CYCLES] = 0.0
            continue
        f = freqs[s, j]
        period = 1.0 / f
        w = 2.0 * np.pi * f
        # the step follows the fastest time scale (drive, natural or stiffened-spring period), so a
        # drive far below resonance or a very stiff spring does not make RK4 unstable
        nj = steps_per_period_for(n, w, p, a_prev)
        z_start = z
        v_start = v
        refinements = 0
        cycles_total = 0
        while True:
            if nj > cap:
                cap = nj
                su = np.empty(2 * cap + 1)
                zs = np.empty(cap)
                vs = np.empty(cap)
            h = period / nj
            for m in range(2 * nj + 1):
                su[m] = amp * np.sin(w * (0.5 * h * m))
            scale_w = omega_n if omega_n > 0.0 else w  # energy norm; the drive frequency without a spring
            e_prev = np.inf
            r_prev = 1.0
            est = np.inf
            cycles = 0
            status = ST_NOT_CONVERGED
            nhist = 0
            n_extrap = 0
            zmin = 0.0
            zmax = 0.0
            d0z = d0v = d1z = d1v = 0.0
            need = nj
            while cycles < max_cycles:
                z0 = z
                v0 = v
                z, v, zmin, zmax, st = _rk4_cycle(z, v, p, su, nj, h, zlo, zhi, zlim, zs, vs, False, kind)
                cycles += 1
                if st != ST_OK:
                    status = st
                    break
                need = steps_per_period_for(n, w, p, 0.5 * (zmax - zmin) + abs(0.5 * (zmax + zmin)))
                if need > nj + nj // 8 and refinements < _STEP_REFINEMENTS:
                    break  # the spring stiffened beyond what this step resolves: restart finer
                scale = scale_w * max(0.5 * (zmax - zmin), 1e-300)
                d2z = scale_w * (z - z0)
                d2v = v - v0
                e = np.sqrt(d2z * d2z + d2v * d2v) / scale
                r = e / e_prev if e_prev > 0.0 else 0.0
                rr = max(r, r_prev)
                est = e * rr / (1.0 - rr) if rr < 1.0 else np.inf
                if cycles >= min_cycles and e <= tol and (est <= tol or e <= tol * _TOL_FLOOR):
                    status = ST_OK
                    if e <= tol * _TOL_FLOOR:
                        est = min(est, e)
                    break
                e_prev = e
                r_prev = r
                nhist += 1
                if accelerate and nhist >= 3 and n_extrap < _EXTRAP_MAX:
                    ok, sz, sv, rho = _extrapolation_step(d0z, d0v, d1z, d1v, d2z, d2v)
                    if ok and np.hypot(sz, sv) <= _EXTRAP_STEP_MAX * scale:
                        z += sz / scale_w
                        v += sv
                        n_extrap += 1
                        nhist = 0
                        e_prev = np.inf
                        r_prev = 1.0
                        continue
                d0z = d1z
                d0v = d1v
                d1z = d2z
                d1v = d2v
            cycles_total += cycles
            diverged = status != ST_OK and status != ST_NOT_CONVERGED
            if not diverged:
                need = steps_per_period_for(n, w, p, 0.5 * (zmax - zmin) + abs(0.5 * (zmax + zmin)))
            if refinements < _STEP_REFINEMENTS and nj < MAX_STEPS_PER_PERIOD and (
                    diverged or need > nj + nj // 8):
                refinements += 1
                nj = min(max(need, 4 * nj if diverged else nj), MAX_STEPS_PER_PERIOD)
                nj += nj % 2
                z = z_start
                v = v_start
                continue
            if status == ST_NONFINITE or (diverged and nj >= MAX_STEPS_PER_PERIOD):
                # still blowing up at the finest step tried: numerical, not a physical escape
                status = ST_MAX_STEPS
            break
        if status != ST_OK and status != ST_NOT_CONVERGED:
            failed = status
            out[S_STATUS] = status
            out[S_CYCLES] = cycles_total
            continue
        z, v, zmin, zmax, st = _rk4_cycle(z, v, p, su, nj, h, zlo, zhi, zlim, zs, vs, True, kind)
        cycles_total += 1
        if st != ST_OK:
            failed = st
            out[S_STATUS] = st
            out[S_CYCLES] = cycles_total
            continue
        analyse_cycle(zs, vs, su, nj, p, n_harm, harm_amp[s, j], harm_phase[s, j], out)
        a_prev = out[S_AMPLITUDE] + abs(out[S_OFFSET])
        out[S_CYCLES] = cycles_total
        out[S_ERROR] = est
        out[S_STATUS] = status
        out[S_STEPS] = nj
    # hand the final state (drive phase 0 after the last frequency) back to the caller
    z_init[s] = z
    v_init[s] = v


@njit(cache=True, parallel=True)
def sweep_parallel(p, freqs, amp_peak, settings, limits, z_init, v_init, out_arrays, kind):
    """Independent sweeps (rows of freqs) on all cores (numba prange); results into ``out_arrays``
    (a :data:`SweepOut`), with ``settings`` a :data:`SweepSettings` and ``limits`` a :data:`MotionLimits`.

    ``kind`` must be :func:`accel_kind_of` (p). For a single-threaded run call it under
    ``numba.set_num_threads(1)``: a plain serial loop around :func:`_sweep_one` was measured 3-5x
    slower per step than this prange version on one thread (numba 0.68), so there is no serial twin.
    """
    for s in prange(freqs.shape[0]):
        # one signature: the parfor's gufunc types the index uint64, its typing pass int64, and
        # _sweep_one would compile once for each
        _sweep_one(np.int64(s), p, freqs, amp_peak, settings, limits, z_init, v_init, out_arrays, kind)
