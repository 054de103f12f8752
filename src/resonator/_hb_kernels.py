"""Kernels: harmonic balance of the resonator by alternating frequency-time (AFT).

No objects, no I/O: numba ``@njit(cache=True)`` functions over float64 arrays and floats. The
physics is not restated here: every force, gain and tangent comes from :mod:`resonator._kernels`
(``internal_force``, ``internal_force_dz``, ``internal_force_dv``, ``gain``, ``gain_slope``), so an
effect added there appears in the time-domain and the harmonic-balance solvers at once.

Equation (drive ``u(t) = U cos(ωt)``, τ = ωt)::

    m ω² z_ττ + internal_force(z, ω z_τ) − g(z)·U·cos τ = 0

Unknowns: the truncated Fourier series with H harmonics and the DC term, ``x`` of length
``n = 2H+1``: ``z(τ) = x[0] + Σ_k x[2k−1] cos kτ + x[2k] sin kτ`` (metres).

Residual: Galerkin projection of the equation on the same basis (weights 1 for DC, 2 for the
harmonics, i.e. Fourier coefficients, in N), evaluated on N equidistant samples of one period.
The inertia term is exact in the frequency domain; the forces are sampled in time (AFT).

Jacobian (analytic): with ``s(τ) = ∂f/∂z − g'(z)·U cos τ`` and ``c(τ) = ∂f/∂v`` on the samples,
``J = −m ω² K² + G[s] + ω G[c]·D`` where ``G[w]_ij = weight_i · mean(w φ_i φ_j)`` is built from the
Fourier coefficients of ``w`` up to 2H by the product-to-sum identities (exact on the discrete
grid, O(N·H + H²) instead of O(N·H²)), ``D`` the derivative matrix and ``K`` the harmonic orders.

Coulomb friction (a near-step in time when v_s ≪ |v|) is integrated exactly from the zero
crossings of v instead of being sampled (see ``FRICTION_SIGN_RATIO``), so its coefficients carry
no aliasing error; every other force is sampled.

Stability (1 degree of freedom): Liouville gives the product of the two Floquet multipliers
``exp(−∮ c/m dt) < 1`` for positive damping, so a branch can only lose stability through a real
multiplier crossing +1 (saddle-node: ``det J`` changes sign) or −1 (period doubling: ``det`` of
the Hill matrix on half-integer harmonics changes sign). Both determinants are positive on a
stable branch (they are for the linear oscillator and only change sign at those crossings), so
``stable = det J > 0 and det J_half > 0`` — two small LU factorisations per point, which keeps the
branch-following sweep cheap. The validated API cross-checks this with Hill's eigenvalues.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit

from ._kernels import (P_C2, P_DAMP, P_FC, P_MASS,
                       P_VSMOOTH, accel_kind_of, gain, gain_samples, internal_force, internal_force_dv,
                       internal_force_dz, rk4_step, smooth_force)

__all__ = [
    "ST_OK", "ST_ESCAPED", "ST_OUT_OF_TABLE", "ST_NOT_CONVERGED", "ST_MAX_POINTS", "ST_UNSTABLE",
    "FRICTION_SIGN_RATIO", "trig_tables", "hb_residual", "hb_residual_sampled", "hb_eval", "hb_newton", "hb_stability_signs",
    "waveform_extrema", "td_cycles", "hb_sweep", "hb_continuation", "linear_guess",
    "hill_matrices",
]

# status codes shared with resonator.hb
ST_OK = 0
ST_ESCAPED = 1          # motion left the potential well (softening past its escape amplitude)
ST_OUT_OF_TABLE = 2     # motion left the k_em table range
ST_NOT_CONVERGED = 3    # no periodic solution found (Newton and time-domain fallback failed)
ST_MAX_POINTS = 4       # continuation stopped at its point budget
# the time-domain fallback's fixed-step RK4 went non-finite without crossing an escape bound: a
# numerical blow-up (a spring stiffening too much for the step), not the motion leaving a well
ST_UNSTABLE = 5

_LS_MAX = 8             # line-search halvings
_TWO_PI = 2.0 * np.pi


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


# ----------------------------------------------------------------------------------------------
# tables and signals
# ----------------------------------------------------------------------------------------------
@njit(cache=True)
def trig_tables(n_samples, k_max):
    """cos(kτ_n), sin(kτ_n) for k = 0..k_max on τ_n = 2πn/N; arrays (k_max+1, N)."""
    ct = np.empty((k_max + 1, n_samples))
    st = np.empty((k_max + 1, n_samples))
    for k in range(k_max + 1):
        for j in range(n_samples):
            a = _TWO_PI * ((k * j) % n_samples) / n_samples
            ct[k, j] = np.cos(a)
            st[k, j] = np.sin(a)
    return ct, st


# rows of the sample buffer w.smp (rows of one array, not separate 1-D arrays: a view per
# argument costs reference counting at every call in the point loop)
_Z = 0      # displacement, m
_V = 1      # velocity, m/s
_Q = 2      # internal minus drive force, N
_S = 3      # tangent stiffness, N/m
_C = 4      # tangent damping, N·s/m
_CR = 5     # zero crossings of v (friction means)
_G = 6      # gain g(z)
_GS = 7     # gain slope g'(z)


@njit(cache=True, _nrt=False)
def _signals(x, omega, H, ct, st, a):
    """Displacement (m) and velocity (m/s) of the series x on the N samples, into rows _Z, _V
    of a (harmonic by harmonic: the sample loop is contiguous)."""
    N = ct.shape[1]
    x0 = x[0]
    for j in range(N):
        a[_Z, j] = x0
        a[_V, j] = 0.0
    for k in range(1, H + 1):
        xa = x[2 * k - 1]
        xb = x[2 * k]
        for j in range(N):
            ck = ct[k, j]
            sk = st[k, j]
            a[_Z, j] += xa * ck + xb * sk
            a[_V, j] += k * (xb * ck - xa * sk)
    for j in range(N):
        a[_V, j] *= omega


@njit(cache=True, _nrt=False)
def _fourier(a, row, K, ct, st, C, rc):
    """Plain means C[rc, k] = <w cos kτ>, C[rc+1, k] = <w sin kτ>, k = 0..K, of w = a[row].

    Two harmonics per pass over the samples: four independent sums keep the adder busy (each
    sum still runs over the samples in order, so the means do not depend on the pairing)."""
    N = a.shape[1]
    inv = 1.0 / N
    k = 0
    while k + 1 <= K:
        s0 = 0.0
        s1 = 0.0
        s2 = 0.0
        s3 = 0.0
        for j in range(N):
            wj = a[row, j]
            s0 += wj * ct[k, j]
            s1 += wj * st[k, j]
            s2 += wj * ct[k + 1, j]
            s3 += wj * st[k + 1, j]
        C[rc, k] = s0 * inv
        C[rc + 1, k] = s1 * inv
        C[rc, k + 1] = s2 * inv
        C[rc + 1, k + 1] = s3 * inv
        k += 2
    if k == K:
        s0 = 0.0
        s1 = 0.0
        for j in range(N):
            wj = a[row, j]
            s0 += wj * ct[k, j]
            s1 += wj * st[k, j]
        C[rc, k] = s0 * inv
        C[rc + 1, k] = s1 * inv


@njit(cache=True, _nrt=False)
def _galerkin(C, rc, bas, M, ig):
    """M[ig]_ij = weight_i <w φ_i φ_j> from the Fourier means C[rc] (cos), C[rc+1] (sin) of w
    (product-to-sum, exact on the grid).

    Basis function i is cos (bas[1, i] = 0) or sin (1) of frequency bas[0, i]/2 (the doubled
    integer frequency, so half-integer harmonics share the code); weight 1 for the constant,
    else 2.
    """
    n = bas.shape[1]
    K = C.shape[1]
    constant = C[rc + 1, 0] == 0.0
    for k in range(1, K):
        if C[rc, k] != 0.0 or C[rc + 1, k] != 0.0:
            constant = False
    if constant:
        # w constant (linear damping): G = w·I (the basis is orthonormal under the weights)
        for i in range(n):
            for j in range(n):
                M[ig, i, j] = 0.0
            M[ig, i, i] = C[rc, 0]
        return
    for i in range(n):
        fi = bas[0, i]
        ki = bas[1, i]
        wi = 0.5 if fi == 0 else 1.0           # weight · ½ of the product-to-sum identities
        for j in range(n):
            fj = bas[0, j]
            kj = bas[1, j]
            sp = (fi + fj) // 2                 # frequency of the sum term
            dm = (fi - fj) // 2                 # signed frequency of the difference term (i − j)
            ad = abs(dm)
            if ki == 0 and kj == 0:
                val = C[rc, ad] + C[rc, sp]
            elif ki == 1 and kj == 1:
                val = C[rc, ad] - C[rc, sp]
            elif ki == 0:                       # cos_i sin_j = ½[sin(j+i) + sin(j−i)]
                val = C[rc + 1, sp] + (C[rc + 1, ad] if dm <= 0 else -C[rc + 1, ad])
            else:                               # sin_i cos_j = ½[sin(i+j) + sin(i−j)]
                val = C[rc + 1, sp] + (C[rc + 1, ad] if dm >= 0 else -C[rc + 1, ad])
            M[ig, i, j] = wi * val


@njit(cache=True)
def _basis_full(H):
    n = 2 * H + 1
    f2 = np.zeros(n, dtype=np.int64)
    kind = np.zeros(n, dtype=np.int64)
    for k in range(1, H + 1):
        f2[2 * k - 1] = 2 * k
        f2[2 * k] = 2 * k
        kind[2 * k] = 1
    return f2, kind


@njit(cache=True)
def _basis_half(H):
    n = 2 * H
    f2 = np.zeros(n, dtype=np.int64)
    kind = np.zeros(n, dtype=np.int64)
    for k in range(1, H + 1):
        f2[2 * k - 2] = 2 * k - 1
        f2[2 * k - 1] = 2 * k - 1
        kind[2 * k - 1] = 1
    return f2, kind


@njit(cache=True, _nrt=False)
def _assemble(M, igs, igc, bas, omega, m, iJ):
    """M[iJ] = −m ω² K² + G[s] + ω G[c] D (G[s] = M[igs], G[c] = M[igc]; D: d/dτ on the coefficients)."""
    n = bas.shape[1]
    for i in range(n):
        for j in range(n):
            fj = 0.5 * bas[0, j]
            # column j of G[c]·D: d/dτ cos(fτ) = −f sin(fτ); d/dτ sin(fτ) = f cos(fτ)
            if bas[0, j] == 0:
                gd = 0.0
            elif bas[1, j] == 0:
                gd = -fj * M[igc, i, j + 1]
            else:
                gd = fj * M[igc, i, j - 1]
            M[iJ, i, j] = M[igs, i, j] + omega * gd
        fi = 0.5 * bas[0, i]
        M[iJ, i, i] -= m * omega * omega * fi * fi


# ----------------------------------------------------------------------------------------------
# workspace: every buffer of a point solve, allocated once per sweep (no allocation in the loop)
# ----------------------------------------------------------------------------------------------
# Few fields, each a stack of same-shaped buffers: numba passes a namedtuple field by field, so
# every call taking the workspace costs compile time (and reference counting) per field.
HBWork = namedtuple("HBWork", [
    "smp",                  # samples (8, N): z, v, q, s, c, cr, g, gs (rows _Z.._GS)
    "Q",                    # force means (2, H+3): cos, sin of harmonics 0..H+2 (above H: truncation)
    "tm",                   # tangent means (4, 2H+1): stiffness cos/sin, damping cos/sin, 0..2H
    "vec",                  # vectors (6, n): r, rt, drdw, dx, step, xt
    "mat",                  # matrices (5, n, n): G[s], G[c], J, J trial, kept LU
    "math",                 # half-harmonic Hill matrices (3, 2H, 2H): G[s], G[c], LU
    "piv", "pivh", "bh",    # LU pivots (n, 2H), half-harmonic vector (2H)
    "bas", "bash",          # bases (2, n) and (2, 2H): doubled frequency, cos/sin kind
])


@njit(cache=True)
def _new_work(H, N):
    """Workspace for H harmonics on N samples."""
    n = 2 * H + 1
    nh = 2 * H
    bas = np.empty((2, n), dtype=np.int64)
    bash = np.empty((2, nh), dtype=np.int64)
    f2, kind = _basis_full(H)
    f2h, kindh = _basis_half(H)
    for j in range(n):
        bas[0, j] = f2[j]
        bas[1, j] = kind[j]
    for j in range(nh):
        bash[0, j] = f2h[j]
        bash[1, j] = kindh[j]
    return HBWork(np.zeros((8, N)), np.zeros((2, H + 3)), np.zeros((4, n)), np.zeros((6, n)),
                  np.zeros((5, n, n)), np.zeros((3, nh, nh)), np.zeros(n, dtype=np.int64),
                  np.zeros(nh, dtype=np.int64), np.zeros(nh), bas, bash)


# ----------------------------------------------------------------------------------------------
# residual and Jacobian
# ----------------------------------------------------------------------------------------------
@njit(cache=True, inline="always")
def _hill_jacobian(tm, bas, omega, m, M, iJ):
    """M[iJ] (N/m) from the Fourier means of the tangent stiffness (tm rows 0, 1) and damping
    (rows 2, 3) on the basis bas: Galerkin matrices G[s] -> M[0], G[c] -> M[1], then
    J = G[s] + ω G[c] D − m ω² K² (G[c] is kept: ∂r/∂ω needs it)."""
    _galerkin(tm, np.int64(0), bas, M, np.int64(0))
    _galerkin(tm, np.int64(2), bas, M, np.int64(1))
    _assemble(M, np.int64(0), np.int64(1), bas, omega, m, iJ)


@njit(cache=True, _nrt=False)
def _assemble_residual(x, omega, m, H, Q, r):
    """r = Fourier means of the internal-minus-drive force (Q rows cos, sin) plus the inertia term
    −m ω² k² x_k, N."""
    r[0] = Q[0, 0]
    for k in range(1, H + 1):
        mk = m * omega * omega * k * k
        r[2 * k - 1] = 2.0 * Q[0, k] - mk * x[2 * k - 1]
        r[2 * k] = 2.0 * Q[1, k] - mk * x[2 * k]


@njit(cache=True, inline="always")
def _use_sign_friction(v, p):
    """True when friction is on and v_s < FRICTION_SIGN_RATIO·max|v| on the grid."""
    if p[P_FC] == 0.0:
        return False
    vmax = 0.0
    for j in range(v.shape[0]):
        if abs(v[j]) > vmax:
            vmax = abs(v[j])
    return p[P_VSMOOTH] < FRICTION_SIGN_RATIO * vmax


@njit(cache=True, _nrt=False)
def _force_samples(a, U, p, ct, smooth):
    """a[_Q, j] = internal force minus drive force on the grid, N, from rows _Z, _V and the gain
    row _G (smooth: without friction; the branch stays outside the loops, see the friction-free
    fast path). Returns False if a value is not finite."""
    N = a.shape[1]
    if smooth:
        for j in range(N):
            a[_Q, j] = smooth_force(a[_Z, j], a[_V, j], p) - a[_G, j] * U * ct[1, j]
    else:
        for j in range(N):
            a[_Q, j] = internal_force(a[_Z, j], a[_V, j], p) - a[_G, j] * U * ct[1, j]
    finite = True
    for j in range(N):
        if not np.isfinite(a[_Q, j]):
            finite = False
    return finite


@njit(cache=True, _nrt=False)
def _eval_residual(x, omega, U, p, H, ct, st, w, r, allow_exact):
    """Harmonic-balance residual r into w's buffers; friction from its zero-crossing means when
    allow_exact and v_s is small enough (FRICTION_SIGN_RATIO), else sampled with the other forces.
    Also leaves the force means of harmonics H+1, H+2 in w.Q[0]/w.Q[1] (truncation estimate)."""
    smp = w.smp
    _signals(x, omega, H, ct, st, smp)
    exact = allow_exact and p[P_FC] != 0.0 and _use_sign_friction(smp[_V], p)
    gain_samples(smp, np.int64(_Z), np.int64(_G), np.int64(-1), p)
    finite = _force_samples(smp, U, p, ct, p[P_FC] == 0.0 or exact)
    Kq = min(H + 2, ct.shape[0] - 1)
    _fourier(smp, np.int64(_Q), Kq, ct, st, w.Q, np.int64(0))
    if exact:
        if not _friction_sign_means(x, omega, H, p, smp[_V], H, w.Q[0], w.Q[1], np.int64(-1), w.bh, w.bh, smp[_CR]):
            # no sign change of v on the grid: sample the friction like the other forces
            finite = _force_samples(smp, U, p, ct, p[P_FC] == 0.0)
            _fourier(smp, np.int64(_Q), Kq, ct, st, w.Q, np.int64(0))
    _assemble_residual(x, omega, p[P_MASS], H, w.Q, r)
    return finite


@njit(cache=True)
def hb_residual_sampled(x, omega, U, p, H, ct, st, r):
    """Residual with every force sampled on the grid (the general AFT path)."""
    return _eval_residual(x, omega, U, p, H, ct, st, _new_work(H, ct.shape[1]), r, np.bool_(False))


@njit(cache=True)
def hb_residual(x, omega, U, p, H, ct, st, r):
    """Harmonic-balance residual r (N) of the series x (m) at ω (rad/s), drive amplitude U."""
    return _eval_residual(x, omega, U, p, H, ct, st, _new_work(H, ct.shape[1]), r, np.bool_(True))


@njit(cache=True, _nrt=False)
def _eval_full(x, omega, U, p, H, ct, st, w, r, iJ, with_drdw):
    """Residual r, Jacobian J = ∂r/∂x (into w.mat[iJ]) and, if with_drdw, ∂r/∂ω (w.vec[2]) at (x, ω); keeps the
    Fourier means of the tangent stiffness s (w.tm[0], w.tm[1]) and damping c (w.tm[2], w.tm[3])
    up to 2H for the stability tests. Returns False if a force was not finite."""
    N = ct.shape[1]
    n = 2 * H + 1
    a = w.smp
    _signals(x, omega, H, ct, st, a)
    exact = p[P_FC] != 0.0 and _use_sign_friction(a[_V], p)
    gain_samples(a, np.int64(_Z), np.int64(_G), np.int64(_GS), p)
    if p[P_FC] == 0.0 or exact:
        for j in range(N):
            cu = U * ct[1, j]
            z = a[_Z, j]
            v = a[_V, j]
            a[_Q, j] = smooth_force(z, v, p) - a[_G, j] * cu
            a[_S, j] = internal_force_dz(z, v, p) - a[_GS, j] * cu
            a[_C, j] = _smooth_force_dv(z, v, p)
    else:
        for j in range(N):
            cu = U * ct[1, j]
            z = a[_Z, j]
            v = a[_V, j]
            a[_Q, j] = internal_force(z, v, p) - a[_G, j] * cu
            a[_S, j] = internal_force_dz(z, v, p) - a[_GS, j] * cu
            a[_C, j] = internal_force_dv(z, v, p)
    finite = True
    for j in range(N):
        if not (np.isfinite(a[_Q, j]) and np.isfinite(a[_S, j]) and np.isfinite(a[_C, j])):
            finite = False
    Kq = min(H + 2, ct.shape[0] - 1)
    _fourier(a, np.int64(_Q), Kq, ct, st, w.Q, np.int64(0))
    _fourier(a, np.int64(_S), 2 * H, ct, st, w.tm, np.int64(0))
    if p[P_C2] == 0.0 and (p[P_FC] == 0.0 or exact):
        # the smooth damping is linear: its means are exact without sampling
        for k in range(2 * H + 1):
            w.tm[2, k] = 0.0
            w.tm[3, k] = 0.0
        w.tm[2, 0] = _smooth_force_dv(0.0, 0.0, p)
    else:
        _fourier(a, np.int64(_C), 2 * H, ct, st, w.tm, np.int64(2))
    if exact and not _friction_sign_means(x, omega, H, p, a[_V], H, w.Q[0], w.Q[1], 2 * H, w.tm[2], w.tm[3], a[_CR]):
        # no sign change of v on the grid: sample the friction like the other forces
        for j in range(N):
            cu = U * ct[1, j]
            z = a[_Z, j]
            v = a[_V, j]
            a[_Q, j] = internal_force(z, v, p) - a[_G, j] * cu
            a[_C, j] = internal_force_dv(z, v, p)
        _fourier(a, np.int64(_Q), Kq, ct, st, w.Q, np.int64(0))
        _fourier(a, np.int64(_C), 2 * H, ct, st, w.tm, np.int64(2))
    m = p[P_MASS]
    _assemble_residual(x, omega, m, H, w.Q, r)
    M = w.mat
    _hill_jacobian(w.tm, w.bas, omega, m, M, iJ)
    if not with_drdw:
        return finite
    # ∂r/∂ω = −2 m ω K² x + G[c]·(D x)   (v = ω·(D x) on the grid)
    V = w.vec
    V[3, 0] = 0.0
    for k in range(1, H + 1):
        V[3, 2 * k - 1] = k * x[2 * k]
        V[3, 2 * k] = -k * x[2 * k - 1]
    for i in range(n):
        acc = 0.0
        for j in range(n):
            acc += M[1, i, j] * V[3, j]
        V[2, i] = acc
    for k in range(1, H + 1):
        V[2, 2 * k - 1] -= 2.0 * m * omega * k * k * x[2 * k - 1]
        V[2, 2 * k] -= 2.0 * m * omega * k * k * x[2 * k]
    return finite


@njit(cache=True)
def hb_eval(x, omega, U, p, H, ct, st, r, J, drdw, Sc, Ss, Dc, Ds):
    """Residual r, Jacobian J = ∂r/∂x and ∂r/∂ω at (x, ω); keeps the Fourier means of the
    tangent stiffness s (Sc, Ss) and damping c (Dc, Ds) up to 2H for the stability tests.
    Returns False if a force was not finite."""
    w = _new_work(H, ct.shape[1])
    ok = _eval_full(x, omega, U, p, H, ct, st, w, r, np.int64(2), np.bool_(True))
    for i in range(drdw.shape[0]):
        drdw[i] = w.vec[2, i]
        for j in range(drdw.shape[0]):
            J[i, j] = w.mat[2, i, j]
    _tangent_means_out(w, Sc, Ss, Dc, Ds)
    return ok


@njit(cache=True)
def _tangent_means_out(w, Sc, Ss, Dc, Ds):
    """Copy the tangent means kept in w into the caller's buffers (2H+1 each)."""
    for j in range(Sc.shape[0]):
        Sc[j] = w.tm[0, j]
        Ss[j] = w.tm[1, j]
        Dc[j] = w.tm[2, j]
        Ds[j] = w.tm[3, j]


@njit(cache=True, _nrt=False)
def _lu_factor(A, piv):
    """LU factorisation of A in place (unit-lower multipliers below the diagonal), partial
    pivoting, row swaps in piv; returns sign(det A), 0 if singular."""
    n = A.shape[0]
    sign = 1.0
    for k in range(n):
        p = k
        amax = abs(A[k, k])
        for i in range(k + 1, n):
            if abs(A[i, k]) > amax:
                amax = abs(A[i, k])
                p = i
        piv[k] = p
        if not (amax > 1e-300) or not np.isfinite(amax):
            return 0.0
        if p != k:
            for j in range(n):
                t = A[k, j]
                A[k, j] = A[p, j]
                A[p, j] = t
            sign = -sign
        akk = A[k, k]
        if akk < 0.0:
            sign = -sign
        for i in range(k + 1, n):
            f = A[i, k] / akk
            A[i, k] = f
            if f != 0.0:
                for j in range(k + 1, n):
                    A[i, j] -= f * A[k, j]
    return sign


@njit(cache=True, _nrt=False)
def _lu_apply(A, piv, b):
    """Solve with the factorisation of :func:`_lu_factor`: b <- A⁻¹ b."""
    n = A.shape[0]
    for k in range(n):                 # P b first: the multipliers are in final row order
        p = piv[k]
        if p != k:
            t = b[k]
            b[k] = b[p]
            b[p] = t
    for i in range(1, n):              # row by row: contiguous, same operation order as by column
        acc = b[i]
        for k in range(i):
            acc -= A[i, k] * b[k]
        b[i] = acc
    for i in range(n - 1, -1, -1):
        acc = b[i]
        for j in range(i + 1, n):
            acc -= A[i, j] * b[j]
        b[i] = acc / A[i, i]


@njit(cache=True, inline="always")
def _lu_solve(A, b):
    """Solve A y = b in place (b <- y, A destroyed), partial pivoting; returns sign(det A), 0 if
    singular."""
    piv = np.empty(A.shape[0], dtype=np.int64)
    sign = _lu_factor(A, piv)
    if sign != 0.0:
        _lu_apply(A, piv, b)
    return sign


@njit(cache=True, inline="always")
def _det_sign(A):
    B = A.copy()
    piv = np.empty(A.shape[0], dtype=np.int64)
    return _lu_factor(B, piv)


@njit(cache=True, inline="always")
def _set_row(a, i, x):
    """a[i, :] = x (a loop: a slice assignment compiles numba's shape-mismatch error path)."""
    for j in range(x.shape[0]):
        a[i, j] = x[j]


@njit(cache=True, inline="always")
def _norm2(r):
    acc = 0.0
    for i in range(r.shape[0]):
        acc += r[i] * r[i]
    return np.sqrt(acc)


@njit(cache=True, inline="always")
def _norminf(r):
    acc = 0.0
    for i in range(r.shape[0]):
        a = abs(r[i])
        if a > acc:
            acc = a
    return acc


@njit(cache=True, _nrt=False)
def _newton(x, omega, U, p, H, ct, st, tol, xfloor, maxit, w):
    """Full Newton with backtracking line search on ||r||₂ at fixed ω; x is updated in place.

    Converged when the Newton step, or the next step predicted from quadratic convergence, is
    below ``tol·max(||x||∞, xfloor)``. Trial points are evaluated with their Jacobian so an
    accepted trial costs no second evaluation. The tangent means of w hold the last evaluated
    point, w.mat[4]/w.piv the last factorisation (reused by the chord iterations of the sweep).
    Returns (converged, sign of det J at the solution, iterations).
    """
    n = 2 * H + 1
    r = w.vec[0]
    iJ = np.int64(2)
    rt = w.vec[1]
    iJt = np.int64(3)
    xt = w.vec[5]
    step = w.vec[4]
    lu = w.mat[4]
    prev = np.inf
    have = False
    for it in range(maxit):
        if not have:
            if not _eval_full(x, omega, U, p, H, ct, st, w, r, iJ, np.bool_(False)):
                return False, 0.0, it
        have = False
        for i in range(n):
            step[i] = -r[i]
            for j in range(n):
                lu[i, j] = w.mat[iJ, i, j]
        sign = _lu_factor(lu, w.piv)
        if sign == 0.0:
            return False, 0.0, it
        _lu_apply(lu, w.piv, step)
        scale = max(_norminf(x), xfloor)
        sn = _norminf(step)
        if sn <= tol * scale or (it > 0 and sn < 0.1 * prev and sn * sn / prev <= tol * scale):
            for i in range(n):
                x[i] += step[i]
            return True, sign, it + 1
        if it >= 3 and sn > 0.5 * prev:
            return False, 0.0, it + 1          # not contracting: no solution near, fail fast
        prev = sn
        r0 = _norm2(r)
        alpha = 1.0
        accepted = False
        for ls in range(_LS_MAX):
            for i in range(n):
                xt[i] = x[i] + alpha * step[i]
            if _eval_full(xt, omega, U, p, H, ct, st, w, rt, iJt, np.bool_(False)):
                if _norm2(rt) <= (1.0 - 1e-4 * alpha) * r0:
                    accepted = True
                    break
            alpha *= 0.5
        if not accepted:
            # residual at rounding level: the step is noise-sized, take it and test again
            if alpha * sn <= 1e3 * tol * scale:
                for i in range(n):
                    x[i] += step[i]
                continue
            return False, 0.0, it + 1
        for i in range(n):
            x[i] = xt[i]
        r, rt = rt, r
        iJ, iJt = iJt, iJ
        have = True
    return False, 0.0, maxit


@njit(cache=True)
def hb_newton(x, omega, U, p, H, ct, st, tol, xfloor, maxit, Sc, Ss, Dc, Ds):
    """Newton with backtracking line search at fixed ω (see :func:`_newton`); x is updated in
    place, Sc..Ds hold the tangent Fourier means at the last evaluated point.
    Returns (converged, sign of det J at the solution, iterations)."""
    w = _new_work(H, ct.shape[1])
    res = _newton(x, omega, U, p, H, ct, st, tol, xfloor, maxit, w)
    _tangent_means_out(w, Sc, Ss, Dc, Ds)
    return res


@njit(cache=True, _nrt=False)
def _chord(x, omega, U, p, H, ct, st, tol, xfloor, maxit, theta_max, w, prev_step):
    """Chord (modified) Newton at fixed ω with the kept factorisation w.mat[4]/w.piv: residual-only
    iterations. Converged when the error left after the last step, estimated from the observed
    contraction θ as θ/(1−θ)·step, is below ``tol·max(||x||∞, xfloor)``. Gives up (x then holds
    garbage) when a contraction exceeds ``theta_max``. ``prev_step``: ||step||∞ of a Newton step
    just taken with the same factorisation (np.inf if none), so θ is known from the first
    iteration. Returns (converged, largest θ, iterations)."""
    n = 2 * H + 1
    r = w.vec[0]
    step = w.vec[4]
    prev = prev_step
    theta = 0.0
    for it in range(maxit):
        if not _eval_residual(x, omega, U, p, H, ct, st, w, r, np.bool_(True)):
            return False, theta, it
        for i in range(n):
            step[i] = -r[i]
        _lu_apply(w.mat[4], w.piv, step)
        sn = _norminf(step)
        if not np.isfinite(sn):
            return False, theta, it + 1
        for i in range(n):
            x[i] += step[i]
        scale = max(_norminf(x), xfloor)
        if prev < np.inf:
            th = sn / prev
            if th > theta:
                theta = th
            if theta > theta_max:
                return False, theta, it + 1
            if theta * sn <= (1.0 - theta) * tol * scale:
                return True, theta, it + 1
        elif sn <= 1e-3 * tol * scale:
            return True, theta, it + 1
        prev = sn
    return False, theta, maxit


@njit(cache=True)
def hb_stability_signs(H, omega, m, Sc, Ss, Dc, Ds):
    """(sign det J, sign det J_half) from the Fourier means of the tangent stiffness and damping
    kept by :func:`hb_eval`. Both +1 on a stable branch (see the module docstring)."""
    n = 2 * H + 1
    w = _new_work(H, np.int64(1))
    for j in range(n):
        w.tm[0, j] = Sc[j]
        w.tm[1, j] = Ss[j]
        w.tm[2, j] = Dc[j]
        w.tm[3, j] = Ds[j]
    _hill_jacobian(w.tm, w.bas, omega, m, w.mat, np.int64(2))
    return _det_sign(w.mat[2]), _half_det_sign(H, omega, m, w)


@njit(cache=True, inline="always")
def _half_det_sign(H, omega, m, w):
    """sign det of the Hill matrix on half-integer harmonics (period-doubling test), from the
    tangent means kept in w."""
    _hill_jacobian(w.tm, w.bash, omega, m, w.math, np.int64(2))
    return _lu_factor(w.math[2], w.pivh)


@njit(cache=True)
def hill_matrices(x, omega, U, p, H, ct, st):
    """Hill's quadratic eigenproblem λ² m I + λ B + J = 0 at (x, ω): returns (J, B) with
    B = 2 m ω D + G[c] (perturbation y = e^{λt}·Σ harmonics)."""
    n = 2 * H + 1
    w = _new_work(H, ct.shape[1])
    _eval_full(x, omega, U, p, H, ct, st, w, w.vec[0], np.int64(2), np.bool_(False))
    J = w.mat[2].copy()
    _galerkin(w.tm, np.int64(2), w.bas, w.mat, np.int64(3))
    B = w.mat[3].copy()
    m = p[P_MASS]
    for k in range(1, H + 1):
        B[2 * k, 2 * k - 1] -= 2.0 * m * omega * k
        B[2 * k - 1, 2 * k] += 2.0 * m * omega * k
    return J, B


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


# ----------------------------------------------------------------------------------------------
# short time-domain integration (to find the attractor after a jump)
# ----------------------------------------------------------------------------------------------
@njit(cache=True)
def _td_cycles_kind(z, v, omega, U, p, n_cycles, steps_per_sample, ct, st, H, zlo, zhi, x_out, kind):
    """:func:`td_cycles` for the acceleration ``kind`` of the shared RK4 step."""
    N = ct.shape[1]
    spp = N * steps_per_sample
    h = _TWO_PI / omega / spp
    su = np.empty(2 * spp + 1)             # drive at the half steps: one trig table per call
    for m in range(2 * spp + 1):
        su[m] = U * np.cos(omega * (0.5 * h * m))
    zs = np.empty((1, N))
    change = np.inf
    for cyc in range(n_cycles):
        z_start = z
        v_start = v
        for i in range(spp):
            if i % steps_per_sample == 0:
                zs[0, i // steps_per_sample] = z
            z, v = rk4_step(z, v, h, su[2 * i], su[2 * i + 1], su[2 * i + 2], p, kind)
            if z < zlo or z > zhi:             # an infinite bound is never crossed
                return z, v, ST_ESCAPED, change
            if not (np.isfinite(z) and np.isfinite(v)):
                return z, v, ST_UNSTABLE, change
        change = max(abs(z - z_start), abs(v - v_start) / omega)
    Q = np.empty((2, H + 1))
    _fourier(zs, np.int64(0), H, ct, st, Q, np.int64(0))
    x_out[0] = Q[0, 0]
    for k in range(1, H + 1):
        x_out[2 * k - 1] = 2.0 * Q[0, k]
        x_out[2 * k] = 2.0 * Q[1, k]
    return z, v, ST_OK, change


@njit(cache=True)
def td_cycles(z, v, omega, U, p, n_cycles, steps_per_sample, ct, st, H, zlo, zhi, x_out):
    """Fixed-step RK4 (the shared :func:`resonator._kernels.rk4_step`) over ``n_cycles`` drive
    periods of ``U cos ωt`` from (z, v) at drive phase 0. Fills x_out with the Fourier series
    (H harmonics) of the last period.

    Returns (z, v, status, cycle change): status ST_OK, ST_ESCAPED (z beyond the escape bound
    ``zlo/zhi`` given for it; the caller decides which bound it was) or ST_UNSTABLE (a non-finite
    state inside the bounds: the step is unstable); the change is max(|Δz|, |Δv|/ω) between the
    last two period starts.
    """
    return _td_cycles_kind(z, v, omega, U, p, n_cycles, steps_per_sample, ct, st, H, zlo, zhi, x_out,
                           accel_kind_of(p))


# ----------------------------------------------------------------------------------------------
# branch-following sweep (what a slow experimental sweep does)
# ----------------------------------------------------------------------------------------------
@njit(cache=True, inline="always")
def _check_bounds(zmax, zmin, tab_lo, tab_hi, esc_lo, esc_hi):
    if zmax > esc_hi or zmin < esc_lo:
        return ST_ESCAPED
    if zmax > tab_hi or zmin < tab_lo:
        return ST_OUT_OF_TABLE
    return ST_OK


@njit(cache=True, inline="always")
def _try_point(x, omega, U, p, H, ct, st, tol, xfloor, maxit, w):
    """Newton from x at ω; True if converged to a stable solution."""
    ok, sgn, its = _newton(x, omega, U, p, H, ct, st, tol, xfloor, maxit, w)
    if not ok or sgn <= 0.0:
        return False
    # det J > 0 came with Newton's last factorisation; the period-doubling test remains
    return _half_det_sign(H, omega, p[P_MASS], w) > 0.0


@njit(cache=True, inline="always")
def _rel_change(xa, xb, xref, xfloor):
    acc = 0.0
    for i in range(xa.shape[0]):
        acc = max(acc, abs(xa[i] - xb[i]))
    return acc / max(_norminf(xref), xfloor)


@njit(cache=True)
def _td_attractor(x, omega, U, p, H, ct, st, tol, xfloor, maxit, w,
                  steps_per_sample, max_cycles, esc_lo, esc_hi):
    """Integrate from the state of x at phase 0 until Newton (started from the last period)
    converges to a stable solution; x is overwritten with it. Returns status."""
    n = 2 * H + 1
    z, v = _state_at_zero(x, omega, H)
    xs = np.empty(n)
    done = 0
    batch = np.int64(4)
    while done < max_cycles:
        z, v, status, change = td_cycles(z, v, omega, U, p, batch, steps_per_sample, ct, st, H,
                                         esc_lo, esc_hi, xs)
        done += batch
        if status != ST_OK:
            return status
        amp = max(_norminf(xs), xfloor)
        # settled enough to be in the attractor's basin: let Newton finish (cheap next to RK4)
        if change <= 5e-2 * amp:
            xt = xs.copy()
            if _try_point(xt, omega, U, p, H, ct, st, tol, xfloor, maxit, w):
                zmax, zmin = waveform_extrema(xt, H, ct, st)
                if zmax <= esc_hi and zmin >= esc_lo:
                    for i in range(n):
                        x[i] = xt[i]
                    return ST_OK
    return ST_NOT_CONVERGED


# arclength steps of the jump landing, in the scaled variables (x/||x||∞, ω/sweep range)
_JUMP_DS0 = 0.01
_JUMP_DS_MAX = 0.2


@njit(cache=True)
def _jump_continuation(x, w_from, w_to, U, p, H, ct, st, tol, xfloor, maxit, Ws, max_steps,
                       w):
    """Where the branch through (x, w_from) lands at w_to: follow it by pseudo-arclength, through
    any fold(s) and the unstable part after them, to its first *stable* crossing of w_to; x is
    overwritten. Returns (found within max_steps, turned: the path passed a fold, so the landing
    is a jump to another branch, not a steep stretch of the same one)."""
    n = 2 * H + 1
    n1 = n + 1
    Lz = max(_norminf(x), xfloor)
    y = np.empty(n1)
    for i in range(n):
        y[i] = x[i] / Lz
    y[n] = w_from / Ws
    t0 = np.zeros(n1)
    t0[n] = 1.0 if w_to > w_from else -1.0
    tan = _tangent(y, t0, U, p, H, ct, st, Lz, Ws, w)
    if _norm2(tan) == 0.0:
        return False, False
    ds = _JUMP_DS0
    xe = np.empty(n)
    turned = False
    for step in range(max_steps):
        ok = False
        while not ok:
            yn, tn, ok, its = _arc_step(y, tan, ds, U, p, H, ct, st, Lz, Ws, tol, maxit, w,
                                        np.bool_(True))
            if not ok:
                ds *= 0.5
                if ds < 1e-7:
                    return False, turned
        if tn[n] * t0[n] < 0.0:
            turned = True
        wa = y[n] * Ws
        wb = yn[n] * Ws
        if (wa - w_to) * (wb - w_to) <= 0.0 and wb != wa:
            lam = (w_to - wa) / (wb - wa)
            for i in range(n):
                xe[i] = (y[i] + lam * (yn[i] - y[i])) * Lz
            if _try_point(xe, w_to, U, p, H, ct, st, tol, xfloor, maxit, w):
                for i in range(n):
                    x[i] = xe[i]
                return True, turned
        y = yn
        tan = tn
        if its <= 3:
            ds = min(ds * 1.6, _JUMP_DS_MAX)
        elif its >= 6:
            ds *= 0.6
    return False, turned


@njit(cache=True)
def _first_point(x, omega, U, p, H, ct, st, tol, xfloor, maxit, w,
                 steps_per_sample, max_cycles, esc_lo, esc_hi):
    """Stable solution at the first frequency, as a slow ramp of the drive would find it.

    Newton from the linear response; failing that, natural continuation in the drive amplitude
    from 0 to U (steps halved on failure), and last a time-domain run from the last good state.
    x is overwritten; returns status.
    """
    n = 2 * H + 1
    xl = linear_guess(omega, U, p, H)
    if _try_point(xl, omega, U, p, H, ct, st, tol, xfloor, 4 * maxit, w):
        for i in range(n):
            x[i] = xl[i]
        return ST_OK
    xg = np.zeros(n)
    u = 0.0
    du = U / 16.0
    while u < U and du > U * 1e-4:
        ut = min(u + du, U)
        xt = xg * (ut / u) if u > 0.0 else linear_guess(omega, ut, p, H)
        if _try_point(xt, omega, ut, p, H, ct, st, tol, xfloor, 2 * maxit, w):
            xg = xt
            u = ut
            du *= 1.5
        else:
            du *= 0.5
    if u >= U:
        for i in range(n):
            x[i] = xg[i]
        return ST_OK
    for i in range(n):
        x[i] = xg[i]
    return _td_attractor(x, omega, U, p, H, ct, st, tol, xfloor, 4 * maxit, w,
                         steps_per_sample, max_cycles, esc_lo, esc_hi)


# options and outputs of hb_sweep (grouped: numba passes namedtuples of scalars/arrays as is)
SweepOpts = namedtuple("SweepOpts", [
    "tol", "xfloor", "maxit", "max_rel_change", "steps_per_sample", "max_cycles",
    "tab_lo", "tab_hi", "esc_lo", "esc_hi"])
SweepOut = namedtuple("SweepOut", ["x", "zmax", "zmin", "jump", "trunc_m", "stats"])

# per-sweep counters in SweepOut.stats (the profile in docs/benchmarks.md reads them)
STAT_CHORD_POINTS = 0       # points solved by chord iterations on the kept factorisation
STAT_CHORD_ITERS = 1        # residual-only evaluations of those and of the fresh points
STAT_NEWTON_POINTS = 2      # points solved by full Newton (fresh Jacobian every iteration)
STAT_REFRESHES = 3          # Jacobian + Hill stability refreshed at a chord solution
STAT_ARC_POINTS = 4         # points Newton could not solve, landed by arclength from the point before
STAT_JUMPS = 5              # jumps landed by continuation through the fold
STAT_TD_FALLBACKS = 6       # jumps landed by the time-domain fallback
STAT_BACKTRACKS = 7         # re-solved stretches after a refresh found a stability change
STAT_FRESH_POINTS = 8       # points solved on a Jacobian (and Hill stability) fresh at the predictor
N_STATS = 9

# chord (modified Newton) policy of the sweep: the factorisation is kept while the observed
# contraction θ stays below CHORD_THETA_MAX; the error estimate θ/(1−θ)·step is driven to
# CHORD_TOL_FACTOR·tol so the answers match full Newton's (converged to ~1e-12) to ~tol/10.
CHORD_MAXIT = 8
CHORD_THETA_MAX = 0.3
CHORD_TOL_FACTOR = 0.1
# Chord convergence implies sign det J = sign det J_ref (all eigenvalues μ of J_ref⁻¹J have
# |1 − μ| < 1, so Re μ > 0), so a fold cannot be crossed unseen; the period-doubling determinant
# has no such guarantee and is re-checked (with the Jacobian) when θ or the drift from the
# reference point exceeds these.
REFRESH_THETA = 0.1
REFRESH_DRIFT = 0.02        # ||x − x_ref||∞ / ||x_ref||∞, and |ω − ω_ref| / ω_ref


@njit(cache=True, inline="always")
def _truncation_estimate(w, omega, p, H, K_max):
    """Amplitude (m) of the harmonics H+1, H+2 the truncated series leaves out (one odd, one even:
    a symmetric cubic spring only excites odd ones), from the force means of the last evaluated
    point: the linear response 2|Q_k| / |k_s − m ω² k²| of each, root sum of squares. K_max is
    the highest harmonic the trig tables hold (2H)."""
    acc = 0.0
    for k1 in range(H + 1, min(H + 2, K_max) + 1):
        den = abs(internal_force_dz(0.0, 0.0, p) - p[P_MASS] * omega * omega * k1 * k1)
        a = 2.0 * np.hypot(w.Q[0, k1], w.Q[1, k1]) / max(den, 1e-300)
        acc += a * a
    return np.sqrt(acc)


@njit(cache=True, inline="always")
def _refresh(x, omega, U, p, H, ct, st, w):
    """Fresh Jacobian at the solution x (factorised into w.mat[4] for the next chord points) and the
    Hill stability there: True if stable (det J > 0 and det J_half > 0)."""
    n = 2 * H + 1
    _eval_full(x, omega, U, p, H, ct, st, w, w.vec[0], np.int64(2), np.bool_(False))
    for i in range(n):
        for j in range(n):
            w.mat[4, i, j] = w.mat[2, i, j]
    sgn = _lu_factor(w.mat[4], w.piv)
    if sgn == 0.0:
        return False
    return sgn > 0.0 and _half_det_sign(H, omega, p[P_MASS], w) > 0.0


# outcomes of _fresh_point
_FRESH_OK = 0
_FRESH_FAILED = 1           # no convergence (or a force not finite): the caller tries full Newton
_FRESH_UNSTABLE = 2         # det J or det J_half not positive at the predictor: stability may change


@njit(cache=True, _nrt=False)
def _fresh_point(x, omega, U, p, H, ct, st, tol, xfloor, w):
    """Solve at ω from the predictor x on the Jacobian evaluated there: its factorisation (kept in
    w.mat[4] for the next chord points) gives one Newton step and the chord iterations after it, and
    with the tangent means it gives the Hill stability at the predictor, so a point whose drift
    from the last checked one calls for a check costs one Jacobian instead of a chord solve plus a
    refresh. x is updated in place. Returns (outcome, residual-only iterations)."""
    n = 2 * H + 1
    if not _eval_full(x, omega, U, p, H, ct, st, w, w.vec[0], np.int64(2), np.bool_(False)):
        return _FRESH_FAILED, 0
    for i in range(n):
        for j in range(n):
            w.mat[4, i, j] = w.mat[2, i, j]
    sgn = _lu_factor(w.mat[4], w.piv)
    if sgn == 0.0:
        return _FRESH_FAILED, 0
    if sgn < 0.0 or _half_det_sign(H, omega, p[P_MASS], w) <= 0.0:
        return _FRESH_UNSTABLE, 0
    step = w.vec[4]
    r = w.vec[0]
    for i in range(n):
        step[i] = -r[i]
    _lu_apply(w.mat[4], w.piv, step)
    sn = _norminf(step)
    if not np.isfinite(sn):
        return _FRESH_FAILED, 0
    for i in range(n):
        x[i] += step[i]
    ok, theta, its = _chord(x, omega, U, p, H, ct, st, CHORD_TOL_FACTOR * tol, xfloor,
                            np.int64(CHORD_MAXIT), CHORD_THETA_MAX, w, sn if sn > 0.0 else np.inf)
    return (_FRESH_OK if ok else _FRESH_FAILED), its


@njit(cache=True, _nrt=False)
def _predict(omegas, i, out_x, branch_len, xt):
    """Predictor at omegas[i] from the solutions before it on the same branch: cubic
    extrapolation through four (a chord iteration less than quadratic on coarse grids), quadratic
    through three, secant through two, else the last one."""
    n = xt.shape[0]
    w1 = omegas[i]
    if branch_len >= 4:
        a = omegas[i - 1]
        b = omegas[i - 2]
        c = omegas[i - 3]
        d = omegas[i - 4]
        if a != b and a != c and a != d and b != c and b != d and c != d:
            la = (w1 - b) * (w1 - c) * (w1 - d) / ((a - b) * (a - c) * (a - d))
            lb = (w1 - a) * (w1 - c) * (w1 - d) / ((b - a) * (b - c) * (b - d))
            lc = (w1 - a) * (w1 - b) * (w1 - d) / ((c - a) * (c - b) * (c - d))
            ld = (w1 - a) * (w1 - b) * (w1 - c) / ((d - a) * (d - b) * (d - c))
            for j in range(n):
                xt[j] = la * out_x[i - 1, j] + lb * out_x[i - 2, j] + lc * out_x[i - 3, j] \
                    + ld * out_x[i - 4, j]
            return
    if branch_len >= 3 and omegas[i - 1] != omegas[i - 2] and omegas[i - 2] != omegas[i - 3] \
            and omegas[i - 1] != omegas[i - 3]:
        a = omegas[i - 1]
        b = omegas[i - 2]
        c = omegas[i - 3]
        la = (w1 - b) * (w1 - c) / ((a - b) * (a - c))
        lb = (w1 - a) * (w1 - c) / ((b - a) * (b - c))
        lc = (w1 - a) * (w1 - b) / ((c - a) * (c - b))
        for j in range(n):
            xt[j] = la * out_x[i - 1, j] + lb * out_x[i - 2, j] + lc * out_x[i - 3, j]
    elif branch_len >= 2 and omegas[i - 1] != omegas[i - 2]:
        fac = (w1 - omegas[i - 1]) / (omegas[i - 1] - omegas[i - 2])
        for j in range(n):
            xt[j] = out_x[i - 1, j] + fac * (out_x[i - 1, j] - out_x[i - 2, j])
    else:
        for j in range(n):
            xt[j] = out_x[i - 1, j]


@njit(cache=True, nogil=True)  # callers may run independent sweeps in threads
def hb_sweep(p, U, omegas, H, ct, st, o, out):
    """Follow the branch a slow sweep through ``omegas`` (in that order) stays on.

    ``o`` is a :data:`SweepOpts`, ``out`` a :data:`SweepOut` (arrays of len(omegas) rows).
    Each point starts from a cubic (or lower-order) predictor along the branch. Where the
    predictor has drifted from the last checked point (REFRESH_DRIFT), the point is solved on a
    Jacobian fresh at the predictor, which also gives its Hill stability (:func:`_fresh_point`);
    elsewhere by chord iterations on the factorisation kept from an earlier point, refreshed
    with the stability tests when the contraction degrades (REFRESH_THETA). A check that finds a
    stability change re-solves the stretch since the last checked point with full checks.
    A point the chord cannot solve gets full Newton (and the stability tests). A step whose
    Newton fails, lands on an unstable solution or changes the series by more than
    ``max_rel_change`` follows the response curve from the point before by pseudo-arclength,
    through a fold and its unstable part if there is one, to its first crossing of the new
    frequency on a stable solution: the same branch when the curve is only steep, else the
    jump's landing (in a 1-DOF oscillator with one S-shaped fold pair, the only other stable
    branch). Failing that, a time-domain integration from the last good state at the new
    frequency finds the attractor, polished by Newton. Returns (points done, status).
    """
    n = 2 * H + 1
    npts = omegas.shape[0]
    tol = o.tol
    xfloor = o.xfloor
    maxit = o.maxit
    stats = out.stats
    for k in range(stats.shape[0]):
        stats[k] = 0
    ws = max(abs(omegas[npts - 1] - omegas[0]), 1e-3 * abs(omegas[0]))   # ω scale of arclength
    jump_steps = np.int64(400)
    w = _new_work(H, ct.shape[1])
    x = np.empty(n)
    st0 = _first_point(x, omegas[0], U, p, H, ct, st, tol, xfloor, maxit, w,
                       o.steps_per_sample, o.max_cycles, o.esc_lo, o.esc_hi)
    if st0 != ST_OK:
        return 0, st0
    zmax, zmin = _extrema(x, H, ct, st, w.smp, np.int64(_CR))
    st0 = _check_bounds(zmax, zmin, o.tab_lo, o.tab_hi, o.esc_lo, o.esc_hi)
    if st0 != ST_OK:
        return 0, st0
    _eval_residual(x, omegas[0], U, p, H, ct, st, w, w.vec[0], np.bool_(True))
    _set_row(out.x, np.int64(0), x)
    out.zmax[0] = zmax
    out.zmin[0] = zmin
    out.jump[0] = False
    out.trunc_m[0] = _truncation_estimate(w, omegas[0], p, H, ct.shape[0] - 1)
    xt = np.empty(n)
    xpred = np.empty(n)
    xref = np.empty(n)
    lu_ok = False           # w.mat[4] holds a factorisation usable by the chord
    i_ref = 0               # last point whose stability was checked (stable)
    w_ref = omegas[0]
    careful_until = 0       # points <= this one are solved with full checks (after a backtrack)
    branch_len = np.int64(1)    # solutions on the current branch ending at point i-1
    branch_at_ref = branch_len
    i = np.int64(1)
    while i < npts:
        w0 = omegas[i - 1]
        w1 = omegas[i]
        _predict(omegas, i, out.x, branch_len, xt)
        for j in range(n):
            xpred[j] = xt[j]
        xprev = out.x[i - 1]
        good = False
        checked = False
        trunc = 0.0
        # a check is due before solving when the predictor has drifted from the last checked point
        due = i > careful_until and (not lu_ok or _rel_change(xt, xref, xref, xfloor) > REFRESH_DRIFT
                                     or abs(w1 - w_ref) > REFRESH_DRIFT * abs(w_ref))
        changed = False         # a check found a stability change since the last checked point
        if due:
            outcome, its = _fresh_point(xt, w1, U, p, H, ct, st, tol, xfloor, w)
            stats[STAT_CHORD_ITERS] += its
            if outcome == _FRESH_OK and _rel_change(xt, xpred, xprev, xfloor) <= o.max_rel_change:
                good = True
                checked = True
                stats[STAT_FRESH_POINTS] += 1
                trunc = _truncation_estimate(w, w1, p, H, ct.shape[0] - 1)
            elif outcome == _FRESH_UNSTABLE and lu_ok:
                changed = True
            if not good:
                for j in range(n):
                    xt[j] = xpred[j]
        elif lu_ok and i > careful_until:
            ok, theta, its = _chord(xt, w1, U, p, H, ct, st, CHORD_TOL_FACTOR * tol, xfloor,
                                    np.int64(CHORD_MAXIT), CHORD_THETA_MAX, w, np.inf)
            stats[STAT_CHORD_ITERS] += its
            if ok and _rel_change(xt, xpred, xprev, xfloor) <= o.max_rel_change:
                good = True
                stats[STAT_CHORD_POINTS] += 1
                trunc = _truncation_estimate(w, w1, p, H, ct.shape[0] - 1)
                drift = _rel_change(xt, xref, xref, xfloor)
                if theta > REFRESH_THETA or drift > REFRESH_DRIFT \
                        or abs(w1 - w_ref) > REFRESH_DRIFT * abs(w_ref):
                    stats[STAT_REFRESHES] += 1
                    if _refresh(xt, w1, U, p, H, ct, st, w):
                        checked = True
                    else:
                        changed = True
            if not good:
                for j in range(n):
                    xt[j] = xpred[j]
        if changed:
            # re-solve from the last checked point with full checks (the Newton, arclength and
            # jump logic below then see where the stability changes)
            stats[STAT_BACKTRACKS] += 1
            careful_until = i
            lu_ok = False
            branch_len = branch_at_ref
            i = i_ref + 1
            continue
        jumped = False
        if not good:
            stats[STAT_NEWTON_POINTS] += 1
            good = _try_point(xt, w1, U, p, H, ct, st, tol, xfloor, maxit, w)
            if good and _rel_change(xt, xpred, xprev, xfloor) > o.max_rel_change:
                good = False
            if good:
                checked = True
                trunc = _truncation_estimate(w, w1, p, H, ct.shape[0] - 1)
        if not good:
            stats[STAT_ARC_POINTS] += 1
            # the branch is steep here or ends at a fold before w1: follow the response curve from
            # the last good point by arclength (through the fold and its unstable part) to its
            # first stable crossing of w1, else let a time-domain run find the attractor
            for j in range(n):
                xt[j] = xprev[j]
            found, turned = _jump_continuation(xt, w0, w1, U, p, H, ct, st, tol, xfloor, maxit, ws,
                                               jump_steps, w)
            if found:
                zmax, zmin = _extrema(xt, H, ct, st, w.smp, np.int64(_CR))
                found = _check_bounds(zmax, zmin, o.tab_lo, o.tab_hi, o.esc_lo, o.esc_hi) == ST_OK
            if found:
                jumped = turned
                if turned:
                    stats[STAT_JUMPS] += 1
            else:
                stats[STAT_TD_FALLBACKS] += 1
                for j in range(n):
                    xt[j] = xprev[j]
                status = _td_attractor(xt, w1, U, p, H, ct, st, tol, xfloor, 4 * maxit,
                                       w, o.steps_per_sample, o.max_cycles, o.esc_lo, o.esc_hi)
                if status != ST_OK:
                    return i, status
                jumped = _rel_change(xt, xpred, xprev, xfloor) > o.max_rel_change
            _eval_residual(xt, w1, U, p, H, ct, st, w, w.vec[0], np.bool_(True))
            trunc = _truncation_estimate(w, w1, p, H, ct.shape[0] - 1)
            lu_ok = False
        zmax, zmin = _extrema(xt, H, ct, st, w.smp, np.int64(_CR))
        status = _check_bounds(zmax, zmin, o.tab_lo, o.tab_hi, o.esc_lo, o.esc_hi)
        if status != ST_OK:
            return i, status
        _set_row(out.x, i, xt)
        out.zmax[i] = zmax
        out.zmin[i] = zmin
        out.jump[i] = jumped
        out.trunc_m[i] = trunc
        branch_len = 1 if jumped else branch_len + 1
        if checked:
            lu_ok = True
            i_ref = i
            w_ref = w1
            branch_at_ref = branch_len
            for j in range(n):
                xref[j] = xt[j]
        i += 1
    return npts, ST_OK


# ----------------------------------------------------------------------------------------------
# pseudo-arclength continuation in frequency
# ----------------------------------------------------------------------------------------------
@njit(cache=True)
def _ext_system(y, ypred, tan, U, p, H, ct, st, Lz, Ws, A, b, w):
    """Extended (n+1) system of the arclength corrector in scaled variables y = (x/Lz, ω/Ws):
    A = [[J·Lz, ∂r/∂ω·Ws], [tanᵀ]], b = −[r, tan·(y − ypred)]. Returns False on bad forces."""
    n = 2 * H + 1
    x = np.empty(n)
    for i in range(n):
        x[i] = y[i] * Lz
    omega = y[n] * Ws
    r = w.vec[0]
    ok = _eval_full(x, omega, U, p, H, ct, st, w, r, np.int64(2), np.bool_(True))
    J = w.mat[2]
    drdw = w.vec[2]
    for i in range(n):
        for j in range(n):
            A[i, j] = J[i, j] * Lz
        A[i, n] = drdw[i] * Ws
        b[i] = -r[i]
    acc = 0.0
    for j in range(n + 1):
        A[n, j] = tan[j]
        acc += tan[j] * (y[j] - ypred[j])
    b[n] = -acc
    return ok


@njit(cache=True)
def _tangent(y, tprev, U, p, H, ct, st, Lz, Ws, w):
    """Unit tangent at y with tangent·tprev > 0 (bordered system); zero vector if singular."""
    n1 = 2 * H + 2
    A = np.empty((n1, n1))
    b = np.empty(n1)
    _ext_system(y, y, tprev, U, p, H, ct, st, Lz, Ws, A, b, w)
    rhs = np.zeros(n1)
    rhs[n1 - 1] = 1.0
    sgn = _lu_solve(A, rhs)
    if sgn == 0.0:
        for i in range(n1):
            rhs[i] = 0.0
        return rhs
    nrm = _norm2(rhs)
    for i in range(n1):
        rhs[i] /= nrm
    return rhs


@njit(cache=True)
def _corrector(ypred, tan, U, p, H, ct, st, Lz, Ws, tol, maxit, w, quick, tn):
    """Newton on the extended system from ypred; returns (y, converged, iterations).

    quick (the jump landing, which needs no exact tangent): converged also when the next step
    predicted from quadratic convergence is below tol, and tn receives the unit tangent from the
    last factorisation (the bordered matrix at the last iterate, within one Newton step of y),
    which saves the evaluation and factorisation of :func:`_tangent`; zero if singular."""
    n1 = 2 * H + 2
    y = ypred.copy()
    A = np.empty((n1, n1))
    b = np.empty(n1)
    piv = np.empty(n1, dtype=np.int64)
    prev = np.inf
    for it in range(maxit):
        if not _ext_system(y, ypred, tan, U, p, H, ct, st, Lz, Ws, A, b, w):
            return y, False, it
        if _lu_factor(A, piv) == 0.0:
            return y, False, it
        _lu_apply(A, piv, b)
        for i in range(n1):
            y[i] += b[i]
        if not np.isfinite(_norminf(y)):
            return y, False, it
        sn = _norminf(b)
        scale = tol * max(1.0, _norminf(y))
        if sn <= scale or (quick and it > 0 and sn < 0.1 * prev and sn * sn / prev <= scale):
            if quick:
                for i in range(n1):
                    tn[i] = 0.0
                tn[n1 - 1] = 1.0
                _lu_apply(A, piv, tn)
                nrm = _norm2(tn)
                for i in range(n1):
                    tn[i] /= nrm
            return y, True, it + 1
        prev = sn
    return y, False, maxit


# smallest cosine between consecutive arclength tangents: a sharper turn is a too-long step
_MIN_TANGENT_COSINE = 0.94


@njit(cache=True, inline="always")
def _corrected(y, tan, ds, U, p, H, ct, st, Lz, Ws, tol, maxit, w, quick):
    """Corrector from the predictor y + ds·tan, then the tangent there (oriented along tan; from
    the corrector's last factorisation when quick). Returns (yn, tn, converged, corrector
    iterations); tn = tan when the corrector failed."""
    tq = np.empty(tan.shape[0])
    yn, ok, its = _corrector(y + ds * tan, tan, U, p, H, ct, st, Lz, Ws, tol, maxit, w, quick, tq)
    tn = tan
    if ok:
        tn = tq if quick else _tangent(yn, tan, U, p, H, ct, st, Lz, Ws, w)
    return yn, tn, ok, its


@njit(cache=True, inline="always")
def _arc_step(y, tan, ds, U, p, H, ct, st, Lz, Ws, tol, maxit, w, quick):
    """One pseudo-arclength step of length ds from (y, tan): predictor, corrector, new tangent
    (see :func:`_corrector` for quick). Returns (yn, tn, ok, corrector iterations); ok is False
    when the corrector failed or the tangent turned too sharply."""
    yn, tn, ok, its = _corrected(y, tan, ds, U, p, H, ct, st, Lz, Ws, tol, maxit, w, quick)
    if ok:
        cosang = 0.0
        for j in range(tn.shape[0]):
            cosang += tn[j] * tan[j]
        if _norm2(tn) == 0.0 or cosang < _MIN_TANGENT_COSINE:
            ok = False
    return yn, tn, ok, its


@njit(cache=True)
def _refine_fold(ya, ta, dsab, U, p, H, ct, st, Lz, Ws, tol, maxit, w):
    """Fold between the point ya (tangent ta, ta[ω] > 0 in the march direction) and the point
    reached with step dsab: regula falsi (Illinois) on σ for the ω-component of the tangent of
    the point corrected at ya + σ·ta. Returns (y at the fold, converged)."""
    n = 2 * H + 1
    lo = 0.0
    flo = ta[n]
    hi = dsab
    y, th, ok, its = _corrected(ya, ta, hi, U, p, H, ct, st, Lz, Ws, tol, maxit, w, np.bool_(False))
    if not ok:
        return ya, False
    fhi = th[n]
    ybest = y
    if flo * fhi > 0.0:
        return ybest, False
    side = 0
    for it in range(60):
        sig = (lo * fhi - hi * flo) / (fhi - flo)
        y, ty, ok, its = _corrected(ya, ta, sig, U, p, H, ct, st, Lz, Ws, tol, maxit, w, np.bool_(False))
        if not ok:
            return ybest, False
        fm = ty[n]
        ybest = y
        if abs(fm) < 1e-12 or abs(hi - lo) < 1e-13 * max(1.0, abs(dsab)):
            return y, True
        if fm * flo > 0.0:
            lo = sig
            flo = fm
            if side == -1:
                fhi *= 0.5
            side = -1
        else:
            hi = sig
            fhi = fm
            if side == 1:
                flo *= 0.5
            side = 1
    return ybest, True


@njit(cache=True, nogil=True)  # callers may run independent sweeps in threads
def hb_continuation(x0, w0, w_end, U, p, H, ct, st, Lz, Ws, ds0, ds_min, ds_max, tol, maxit,
                    max_points, tab_lo, tab_hi, esc_lo, esc_hi, out_x, out_w, out_sign,
                    fold_x, fold_w):
    """Pseudo-arclength continuation from the solution x0 at ω = w0 towards w_end.

    Scaled unknowns y = (x/Lz, ω/Ws); step ds adapted to the corrector's iteration count and
    halved when the corrector fails or the tangent turns by more than ~20°. Folds (sign change
    of the tangent's ω component) are refined by :func:`_refine_fold`. The last point is solved
    exactly at w_end. Returns (points, folds, status).
    """
    n = 2 * H + 1
    n1 = n + 1
    w = _new_work(H, ct.shape[1])
    direction = 1.0 if w_end > w0 else -1.0
    y = np.empty(n1)
    for i in range(n):
        y[i] = x0[i] / Lz
    y[n] = w0 / Ws
    t0 = np.zeros(n1)
    t0[n] = direction
    tan = _tangent(y, t0, U, p, H, ct, st, Lz, Ws, w)
    if _norm2(tan) == 0.0:
        return 0, 0, ST_NOT_CONVERGED
    npts = np.int64(0)
    nfold = 0
    ds = ds0
    w_lo = min(w0, w_end) - 0.5 * abs(w_end - w0)
    w_hi = max(w0, w_end) + 0.5 * abs(w_end - w0)
    while True:
        # store the current point
        x = y[:n] * Lz
        omega = y[n] * Ws
        _eval_full(x, omega, U, p, H, ct, st, w, w.vec[0], np.int64(2), np.bool_(False))
        J = w.mat[2]
        _set_row(out_x, npts, x)
        out_w[npts] = omega
        out_sign[npts] = _det_sign(J)
        npts += 1
        zmax, zmin = _extrema(x, H, ct, st, w.smp, np.int64(_CR))
        status = _check_bounds(zmax, zmin, tab_lo, tab_hi, esc_lo, esc_hi)
        if status != ST_OK:
            return npts, nfold, status
        if (omega - w_end) * direction >= 0.0 or omega < w_lo or omega > w_hi:
            return npts, nfold, ST_OK
        if npts >= max_points:
            return npts, nfold, ST_MAX_POINTS
        # next point
        while True:
            yn, tn, ok, its = _arc_step(y, tan, ds, U, p, H, ct, st, Lz, Ws, tol, maxit, w, np.bool_(False))
            if ok:
                break
            ds *= 0.5
            if ds < ds_min:
                return npts, nfold, ST_NOT_CONVERGED
        # crossing the end frequency: solve exactly there (fixed-ω Newton from interpolation)
        wn = yn[n] * Ws
        if (wn - w_end) * direction > 0.0 and (omega - w_end) * direction < 0.0:
            lam = (w_end - omega) / (wn - omega)
            xe = (y[:n] + lam * (yn[:n] - y[:n])) * Lz
            okn, sg, it2 = _newton(xe, w_end, U, p, H, ct, st, tol, 1e-300, 4 * maxit,
                                     w)
            if okn:
                for i in range(n):
                    yn[i] = xe[i] / Lz
                yn[n] = w_end / Ws
                tn = _tangent(yn, tan, U, p, H, ct, st, Lz, Ws, w)
        # fold between y and yn?
        if tan[n] * tn[n] < 0.0 and nfold < fold_w.shape[0]:
            yf, okf = _refine_fold(y, tan, ds, U, p, H, ct, st, Lz, Ws, tol, maxit,
                                   w)
            for i in range(n):
                fold_x[nfold, i] = yf[i] * Lz
            fold_w[nfold] = yf[n] * Ws
            nfold += 1
        y = yn
        tan = tn
        if its <= 3:
            ds = min(ds * 1.6, ds_max)
        elif its >= 6:
            ds = max(ds * 0.6, ds_min)
