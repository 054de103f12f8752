"""Harmonic-balance kernels: Coulomb friction integrated exactly from the zero crossings of v, and the
friction-free fast path (no tanh in the sample loops when Fc = 0)."""

from __future__ import annotations

import numpy as np
from numba import njit

from resonator._hb.aft_kernels import _TWO_PI
from resonator.layout import P_C2, P_DAMP, P_FC, P_VSMOOTH


# ----------------------------------------------------------------------------------------------
# friction-free fast path
# ----------------------------------------------------------------------------------------------
# A run-time branch on Fc inside the sample loop makes LLVM evaluate tanh speculatively (~10x the
# cost of the smooth forces), so the loops below are split on Fc == 0 outside the loop: without
# friction they call smooth_force and this derivative, with friction the general kernels.
@njit(cache=True, inline="always")
def _smooth_force_dv(z, v, p):
    """∂(smooth_force)/∂v, N·s/m: internal_force_dv without friction (equality tested)."""
    return p[P_DAMP] + 2.0 * p[P_C2] * abs(v)


# Coulomb friction Fc·tanh(v/v_s) with v_s ≪ max|v| is a near-step in time: sampled on N points
# its Fourier coefficients carry an O(1/N) aliasing error (~1e-2 of the friction effect at N = 32).
# Below this ratio v_s/max|v| the friction means are integrated exactly instead, from the zero
# crossings τ_c of v: the sign(v) part in closed form plus the tanh correction to second order,
# −sgn(v_τ)·Fc·(π²/12)·(v_s/v_τ)²·(φ' − φ·v_ττ/v_τ) per crossing (error O((v_s/v_τ)⁴)); the tangent damping
# Fc/v_s·sech²(v/v_s) becomes its limit 2 Fc δ(v) = Σ_c 2 Fc δ(τ − τ_c)/|v_τ|.
FRICTION_SIGN_RATIO = 0.05


@njit(cache=True, _nrt=False)
def _series_derivs(x, H, tau):
    """z, z_τ, z_ττ, z_τττ of the series x at τ (angle-addition recurrence: two trig calls);
    ṽ = z_τ is the velocity over ω, so (d1, d2, d3) are ṽ and its first two τ-derivatives."""
    c1 = np.cos(tau)
    s1 = np.sin(tau)
    ck = 1.0
    sk = 0.0
    z = x[0]
    d1 = 0.0
    d2 = 0.0
    d3 = 0.0
    for k in range(1, H + 1):
        ck, sk = ck * c1 - sk * s1, sk * c1 + ck * s1
        a = x[2 * k - 1]
        b = x[2 * k]
        z += a * ck + b * sk
        d1 += k * (b * ck - a * sk)
        d2 -= k * k * (a * ck + b * sk)
        d3 -= k * k * k * (b * ck - a * sk)
    return z, d1, d2, d3


@njit(cache=True, _nrt=False)
def _friction_sign_means(x, omega, H, p, v, Kq, Qc, Qs, Kc, Dc, Ds, cr):
    """Add the exact means <F cos kτ>, <F sin kτ> (k ≤ Kq) of the friction force to Qc, Qs and,
    if Kc >= 0, those of its tangent damping (k ≤ Kc) to Dc, Ds (see FRICTION_SIGN_RATIO).
    Returns False when v has no sign change on the grid (caller samples instead)."""
    N = v.shape[0]
    h = _TWO_PI / N
    m = 0
    for j in range(N):
        va = v[j]
        vb = v[(j + 1) % N]
        if (va < 0.0) != (vb < 0.0) or va == 0.0:
            lo = j * h
            hi = lo + h
            _, fa, _, _ = _series_derivs(x, H, lo)
            t = lo + h * va / (va - vb) if va != vb else lo
            for it in range(40):            # Newton safeguarded by bisection
                _, ft, dt, _ = _series_derivs(x, H, t)
                if (ft < 0.0) == (fa < 0.0):
                    lo = t
                    fa = ft
                else:
                    hi = t
                tn = t - ft / dt if dt != 0.0 else 0.5 * (lo + hi)
                if not (lo < tn < hi):
                    tn = 0.5 * (lo + hi)
                if abs(tn - t) < 1e-14:
                    t = tn
                    break
                t = tn
            cr[m] = t
            m += 1
    if m < 2:
        return False
    fc = p[P_FC]
    vs = p[P_VSMOOTH]
    inv2pi = 1.0 / _TWO_PI
    for i in range(m):
        c0 = cr[i]
        c1 = cr[i + 1] if i + 1 < m else cr[0] + _TWO_PI
        _, _, d1, d2 = _series_derivs(x, H, c0)
        vt0 = d1 * omega                            # dv/dτ at the crossing (physical)
        curv = d2 / d1                              # v_ττ / v_τ
        sgn = 1.0 if vt0 > 0.0 else -1.0            # sign of v on (c0, c1)
        g = fc * sgn * inv2pi
        Qc[0] += g * (c1 - c0)
        # tanh correction at c0: −sgn·Fc/(2π)·(π²/12)(v_s/v_τ)²·(φ' − φ·v_ττ/v_τ)
        w2 = -sgn * (vs / vt0) ** 2 * (np.pi * np.pi / 12.0) * fc * inv2pi
        Qc[0] += w2 * (-curv)
        for k in range(1, Kq + 1):
            Qc[k] += g * (np.sin(k * c1) - np.sin(k * c0)) / k
            Qs[k] += g * (np.cos(k * c0) - np.cos(k * c1)) / k
            ck0 = np.cos(k * c0)
            sk0 = np.sin(k * c0)
            Qc[k] += w2 * (-k * sk0 - ck0 * curv)
            Qs[k] += w2 * (k * ck0 - sk0 * curv)
        if Kc >= 0:
            wd = 2.0 * fc * inv2pi / abs(vt0)
            for k in range(Kc + 1):
                Dc[k] += wd * np.cos(k * c0)
                Ds[k] += wd * np.sin(k * c0)
    return True
