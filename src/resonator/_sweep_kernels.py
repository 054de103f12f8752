"""Kernels: the time-domain steady-state sweep loops (sinusoidal current drive, state carried from
point to point), their cycle analysis and the transient acceleration; the outputs are laid out in
:mod:`resonator.layout` (``S_*``). ``@njit(cache=True)``, no objects, no I/O.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit, prange

from resonator._integrator_kernels import MAX_STEPS_PER_PERIOD, steps_per_period_for
from resonator.force_kernels import gain, rk4_step
from resonator.layout import (P_C2, P_DAMP, P_FC, P_K, P_MASS, P_RB, P_VSMOOTH, ST_ESCAPED, ST_LEFT_TABLE, ST_MAX_STEPS,
                              ST_NONFINITE, ST_NOT_CONVERGED, ST_OK, S_AMPLITUDE, S_CYCLES, S_ERROR, S_OFFSET, S_P_C2, S_P_DAMP,
                              S_P_FC, S_P_JOULE, S_P_MGY, S_P_SOURCE, S_STATUS, S_STEPS)

__all__ = [
    "SweepSettings", "MotionLimits", "SweepOut", "analyse_cycle", "sweep_parallel",
]

_PEAK_HARMONICS = 24     # harmonics used to locate the extrema of the trigonometric interpolant
_PEAK_NEWTON_ITERS = 8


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
