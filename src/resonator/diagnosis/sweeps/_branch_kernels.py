"""Kernels: the stable first-harmonic response branches of a model and
the distance of measured sweep points to them.

The response curve of ``m z'' + f(z, z') = F cos ωt`` at first harmonic,
``(P(A) − mω²A)² + Q(Aω)² = F²``, is traced parametrically in the amplitude A: for each A the
two flanks ω₋(A) < ω_b(A) < ω₊(A) about the backbone ``ω_b² = P(A)/(mA)`` are roots in ω, found by
bracketed bisection. P and Q are the in-phase part of the stiffness force and the quadrature part of
the dissipative force of :func:`resonator.force_kernels.internal_force` (separable in z and v), with the
DC offset of an asymmetric spring solved. Every coexisting steady state at a frequency lies on the
curve; a vertex is stable where ``∂G/∂A > 0`` at fixed ω (G the left side minus F², the
saddle-node condition of the slow flow; the trace condition holds for any positive damping).
First harmonic means what it says: an asymmetric spring's DC offset is balanced, its second
harmonic is not, so a fitted k2 reads about √(6/5) of the value a multi-harmonic balance gives
(its backbone coefficient is (k2/k)² here, 5/6 of that with the second harmonic).

A measured point's residual is its signed distance, in noise-scaled (ln ω / σ_f, ln A / σ_a), to the
nearest *stable* part of the curve: a point on the resonant branch is scored on that branch
whichever way the sweep went and wherever a perturbation made it jump, and a point beyond the
model's fold is scored by how far in frequency the fold would have to move, not by the whole drop to
the other branch.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from resonator import layout
from resonator import force_kernels

__all__: list[str] = []

SAMPLES = 24                 # samples per cycle of the dissipative force's quadrature integral
P_SAMPLES = 8                # ... of the stiffness force's: exact for a polynomial spring up to degree 6
DC_NEWTON = 4                # Newton steps of the DC offset (asymmetric spring only)
ROOT_ITER = 80               # regula-falsi steps of a flank root (converges in ~10)
ROOT_TOL = 1e-13             # bracket width of a flank root in ln ω
TOP_BISECT = 60              # bisection steps of the largest amplitude in ln A
STAB_STEP = 1e-5             # relative amplitude step of the stability derivative
GROW_STEPS = 60              # doublings of the amplitude in search of the curve's top


@njit(cache=True)
def dc_offset(p, a):
    """Mean displacement z0 that makes the mean stiffness force vanish over z0 + A cos θ, m."""
    if p[layout.P_K2] == 0.0:
        return 0.0
    z0 = 0.0
    for _ in range(DC_NEWTON):
        fm = 0.0
        dm = 0.0
        for j in range(P_SAMPLES):
            z = z0 + a * math.cos(2.0 * math.pi * j / P_SAMPLES)
            fm += force_kernels.internal_force(z, 0.0, p)
            dm += force_kernels.internal_force_dz(z, 0.0, p)
        if dm == 0.0:
            break
        z0 -= fm / dm
    return z0


@njit(cache=True)
def in_phase(p, z0, a):
    """First-harmonic in-phase part P of the stiffness force over z0 + A cos θ, N."""
    s = 0.0
    for j in range(P_SAMPLES):
        th = 2.0 * math.pi * j / P_SAMPLES
        s += force_kernels.internal_force(z0 + a * math.cos(th), 0.0, p) * math.cos(th)
    return 2.0 * s / P_SAMPLES


@njit(cache=True)
def quadrature(p, vamp):
    """First-harmonic quadrature part Q of the dissipative force at velocity −V sin θ, N (> 0 for
    positive damping)."""
    if p[layout.P_C2] == 0.0 and p[layout.P_FC] == 0.0:
        # viscous only: the integral below is exactly R·V
        return p[layout.P_DAMP] * vamp
    s = 0.0
    for j in range(SAMPLES):
        th = 2.0 * math.pi * j / SAMPLES
        s += force_kernels.internal_force(0.0, -vamp * math.sin(th), p) * math.sin(th)
    return -2.0 * s / SAMPLES


@njit(cache=True)
def _top_excess(p, a, f):
    """Q(A·ω_b) − F at the backbone of amplitude A (> 0: A is above the curve's top); +inf where the
    backbone does not exist (P ≤ 0: the softening spring has let go)."""
    pa = in_phase(p, dc_offset(p, a), a)
    if not pa > 0.0:
        return math.inf
    wb = math.sqrt(pa / (p[layout.P_MASS] * a))
    return quadrature(p, a * wb) - f


@njit(cache=True)
def _h(p, a, pa, w, f):
    """G(A, ω) with the in-phase part P(A) = ``pa`` already known (it does not depend on ω)."""
    d = pa - p[layout.P_MASS] * w * w * a
    q = quadrature(p, a * w)
    return d * d + q * q - f * f


@njit(cache=True)
def _flank_root(p, a, pa, f, w_in, w_out):
    """Root of G(A, ·) between w_in (G < 0, the backbone) and w_out (G > 0): regula falsi in ln ω
    (Illinois), converged to ROOT_TOL."""
    x0 = math.log(w_in)
    x1 = math.log(w_out)
    g0 = _h(p, a, pa, w_in, f)
    g1 = _h(p, a, pa, w_out, f)
    side = 0
    x = x0
    for _ in range(ROOT_ITER):
        x = (x0 * g1 - x1 * g0) / (g1 - g0)
        gx = _h(p, a, pa, math.exp(x), f)
        if gx == 0.0 or abs(x1 - x0) < ROOT_TOL:
            break
        if (gx < 0.0) == (g0 < 0.0):
            x0 = x
            g0 = gx
            if side == -1:
                g1 *= 0.5
            side = -1
        else:
            x1 = x
            g1 = gx
            if side == 1:
                g0 *= 0.5
            side = 1
    return math.exp(x)


@njit(cache=True)
def response_curve(p, force, a_lo, n_half, out_lw, out_la, out_z0, out_ph, out_ok, out_stable):
    """Trace the first-harmonic response curve at drive force ``force`` (signed, N).

    Writes up to ``2 n_half + 1`` vertices, ordered along the curve: the low flank from ``a_lo`` up
    to the top, the top, then the high flank back down to ``a_lo``: ln ω, ln A, offset (m), phase of
    the displacement against the drive (rad, z = A cos(ωt + φ)), a validity and a stability flag.
    Returns the number of vertices (0 when the curve does not exist above ``a_lo``); the top is
    the largest amplitude, or where the backbone ends (an escape) when the top is not reached."""
    f = abs(force)
    sgn = 1.0 if force >= 0.0 else -1.0
    m = p[layout.P_MASS]
    if not (f > 0.0 and a_lo > 0.0 and m > 0.0):
        return 0
    # the smallest amplitude must lie below the curve's top
    a0 = a_lo
    for _ in range(GROW_STEPS):
        if _top_excess(p, a0, f) < 0.0:
            break
        a0 *= 0.5
    else:
        return 0
    # grow until above the top (or past the end of the backbone), then bisect
    a1 = a0 * 2.0
    for _ in range(GROW_STEPS):
        if _top_excess(p, a1, f) >= 0.0:
            break
        a1 *= 2.0
    lo = math.log(a0)
    hi = math.log(a1)
    for _ in range(TOP_BISECT):
        mid = 0.5 * (lo + hi)
        if _top_excess(p, math.exp(mid), f) < 0.0:
            lo = mid
        else:
            hi = mid
    ln_top = lo
    ln_lo = math.log(a0)
    viscous = p[layout.P_C2] == 0.0 and p[layout.P_FC] == 0.0
    nv = 2 * n_half + 1
    for j in range(nv):
        out_ok[j] = False
        out_stable[j] = False
    for j in range(n_half + 1):
        # dense near the top, where the flanks turn fastest
        t = j / n_half
        s = 1.0 - (1.0 - t) * (1.0 - t)
        la = ln_lo + (ln_top - ln_lo) * s
        a = math.exp(la)
        z0 = dc_offset(p, a)
        pa = in_phase(p, z0, a)
        # P at A ± h for the stability derivative, shared by both flanks
        h = STAB_STEP * a
        p_up = in_phase(p, dc_offset(p, a + h), a + h)
        p_dn = in_phase(p, dc_offset(p, a - h), a - h)
        wb = math.sqrt(pa / (m * a)) if pa > 0.0 else 0.0
        if j == n_half:
            ws = (wb, wb)
        elif viscous:
            # Q = R·A·ω: G is a quadratic in x = ω², both flanks in closed form
            ca = p[layout.P_DAMP] * a
            ma = m * a
            bq = ca * ca - 2.0 * pa * ma
            cq = pa * pa - f * f
            disc = bq * bq - 4.0 * ma * ma * cq
            w_low = 0.0
            w_high = 0.0
            if disc >= 0.0:
                sq = math.sqrt(disc)
                # the stable form of the two roots (no cancellation between -bq and sq)
                x_hi = (-bq + sq) / (2.0 * ma * ma) if bq <= 0.0 else 2.0 * cq / (-bq - sq)
                x_lo = cq / (ma * ma * x_hi) if x_hi != 0.0 else 0.0
                if x_hi > 0.0:
                    w_high = math.sqrt(x_hi)
                if x_lo > 0.0 and cq > 0.0:
                    w_low = math.sqrt(x_lo)
            ws = (w_low, w_high)
        else:
            w_low = 0.0
            if wb > 0.0 and _h(p, a, pa, wb, f) < 0.0:
                # low flank: G(ω → 0) = P² − F² > 0 when the static deflection is above A
                wl = wb * 1e-3
                if _h(p, a, pa, wl, f) > 0.0:
                    w_low = _flank_root(p, a, pa, f, wb, wl)
                wh = wb * 2.0
                for _ in range(GROW_STEPS):
                    if _h(p, a, pa, wh, f) > 0.0:
                        break
                    wh *= 2.0
                w_high = _flank_root(p, a, pa, f, wb, wh)
            else:
                w_high = 0.0
            ws = (w_low, w_high)
        for side in range(2):
            w = ws[side]
            k = j if side == 0 else nv - 1 - j
            if j == n_half and side == 1:
                continue
            if not w > 0.0:
                continue
            d = pa - m * w * w * a
            q = quadrature(p, a * w)
            out_lw[k] = math.log(w)
            out_la[k] = la
            out_z0[k] = z0
            out_ph[k] = -math.atan2(sgn * q, sgn * d)
            out_ok[k] = True
            out_stable[k] = _h(p, a + h, p_up, w, f) - _h(p, a - h, p_dn, w, f) > 0.0
    return nv


@njit(cache=True)
def nearest_stable(lw, la, z0, ph, ok, stable, nv, x_lw, x_la, sig_f, sig_a, out_d, out_la, out_z0, out_ph,
                   out_vla):
    """For each measured point (ln ω, ln A): the signed distance (noise units, the sign of ln A minus
    the nearest point's) to the nearest stable segment of the curve in (ln ω/σ_f, ln A/σ_a), with the
    nearest point's ln A, offset and phase; ``out_vla`` is ln A of the stable state at the point's
    own frequency nearest in amplitude (the prediction a plot draws), the 2-D nearest where no stable
    segment spans that frequency. A curve without a stable segment gives NaN."""
    n = x_lw.shape[0]
    for i in range(n):
        xw = x_lw[i] / sig_f
        xa = x_la[i] / sig_a
        best = math.inf
        b_la = math.nan
        b_z0 = math.nan
        b_ph = math.nan
        v_best = math.inf
        v_la = math.nan
        for k in range(nv - 1):
            if not (ok[k] and ok[k + 1] and stable[k] and stable[k + 1]):
                continue
            aw = lw[k] / sig_f
            aa = la[k] / sig_a
            dw = lw[k + 1] / sig_f - aw
            da = la[k + 1] / sig_a - aa
            ll = dw * dw + da * da
            t = 0.0
            if ll > 0.0:
                t = ((xw - aw) * dw + (xa - aa) * da) / ll
                t = min(max(t, 0.0), 1.0)
            ew = aw + t * dw - xw
            ea = aa + t * da - xa
            dd = ew * ew + ea * ea
            if dd < best:
                best = dd
                b_la = la[k] + t * (la[k + 1] - la[k])
                b_z0 = z0[k] + t * (z0[k + 1] - z0[k])
                b_ph = ph[k] + t * (ph[k + 1] - ph[k])
            # the stable state at this very frequency, if the segment spans it
            w0 = lw[k]
            w1 = lw[k + 1]
            if (w0 - x_lw[i]) * (w1 - x_lw[i]) <= 0.0 and w0 != w1:
                u = (x_lw[i] - w0) / (w1 - w0)
                lv = la[k] + u * (la[k + 1] - la[k])
                e = abs(lv - x_la[i])
                if e < v_best:
                    v_best = e
                    v_la = lv
        if best == math.inf:
            out_d[i] = math.nan
            out_la[i] = math.nan
            out_z0[i] = math.nan
            out_ph[i] = math.nan
            out_vla[i] = math.nan
            continue
        dist = math.sqrt(best)
        out_d[i] = dist if x_la[i] >= b_la else -dist
        out_la[i] = b_la
        out_z0[i] = b_z0
        out_ph[i] = b_ph
        out_vla[i] = v_la if v_best < math.inf else b_la
