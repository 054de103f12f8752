"""Harmonic-balance kernels: pseudo-arclength continuation in frequency (folds, stable and unstable
branches), and the arclength steps the sweep uses to cross a fold."""

from __future__ import annotations

import numpy as np
from numba import njit

from resonator._hb.aft_kernels import _CR, _new_work
from resonator._hb.newton_kernels import (_det_sign, _eval_full, _lu_apply, _lu_factor, _lu_solve, _newton, _norm2, _norminf, _set_row)
from resonator._hb.waveform_kernels import _extrema
from resonator.layout import ST_ESCAPED, ST_LEFT_TABLE, ST_MAX_POINTS, ST_NOT_CONVERGED, ST_OK


# ----------------------------------------------------------------------------------------------
# branch-following sweep (what a slow experimental sweep does)
# ----------------------------------------------------------------------------------------------
@njit(cache=True, inline="always")
def _check_bounds(zmax, zmin, tab_lo, tab_hi, esc_lo, esc_hi):
    if zmax > esc_hi or zmin < esc_lo:
        return ST_ESCAPED
    if zmax > tab_hi or zmin < tab_lo:
        return ST_LEFT_TABLE
    return ST_OK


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
