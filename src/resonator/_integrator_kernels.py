"""Kernels: the drives, the full-state right-hand side and the transient integrators (RK4, DOPRI5).

The state vector, drive array and status codes are laid out in :mod:`resonator.layout`; the forces
come from :mod:`resonator.force_kernels`. Also the one rule by which every RK4 caller sizes its
step (:func:`steps_per_period_with`). ``@njit(cache=True)``, no objects, no I/O.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from resonator.force_kernels import gain, internal_force
from resonator.layout import (D_MULTISINE, MODE_CURRENT, MODE_VOLTAGE, N_PHYS, N_STATE, P_C2, P_DAMP, P_FC, P_K, P_K2, P_KNL,
                              P_L, P_MASS, P_RB, P_VSMOOTH, Q_C2, Q_DAMP, Q_FC, Q_JOULE, Q_MGY, Q_SOURCE, ST_ESCAPED,
                              ST_LEFT_TABLE, ST_MAX_STEPS, ST_NONFINITE, ST_OK, ST_STEP_UNDERFLOW, Y_I, Y_V, Y_Z)

__all__ = [
    "drive_value", "drive_slope", "coil_current", "coil_voltage", "rhs", "integrate_rk4",
    "integrate_dopri5", "coil_outputs", "fastest_rate_rad_per_s", "steps_per_period_with",
    "steps_per_period_for", "MIN_STEPS_FAST_PERIOD", "MAX_STEPS_PER_PERIOD",
]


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


# --- the RK4 step size -------------------------------------------------------------------------
MIN_STEPS_FAST_PERIOD = 32  # RK4 steps per period of the fastest mechanical rate (stable below ~2.3)
MAX_STEPS_PER_PERIOD = 1 << 22  # refuse-level bound; callers estimate the work before they start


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
