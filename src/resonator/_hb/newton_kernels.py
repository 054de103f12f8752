"""Harmonic-balance kernels: the residual and its analytic Jacobian, the small dense LU, Newton and
chord iterations, and the stability signs (det J, det J_half) and Hill matrices."""

from __future__ import annotations

import numpy as np
from numba import njit

from resonator._hb.aft_kernels import (_C, _CR, _G, _GS, _LS_MAX, _Q, _S, _V, _Z, _assemble, _fourier, _galerkin, _new_work, _signals)
from resonator._hb.friction_kernels import FRICTION_SIGN_RATIO, _friction_sign_means, _smooth_force_dv
from resonator.force_kernels import (gain_samples, internal_force, internal_force_dv, internal_force_dz, smooth_force)
from resonator.layout import P_C2, P_FC, P_MASS, P_VSMOOTH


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
