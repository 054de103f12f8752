"""Harmonic-balance kernels: the branch-following sweep (what a slow experimental sweep does),
its predictor, chord and fresh-Jacobian points, jumps and the time-domain fallback."""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit

from resonator._hb.aft_kernels import _CR, _new_work
from resonator._hb.continuation_kernels import _arc_step, _check_bounds, _tangent
from resonator._hb.newton_kernels import (_chord, _eval_full, _eval_residual, _half_det_sign, _lu_apply, _lu_factor, _newton, _norm2,
                                          _norminf, _set_row)
from resonator._hb.timedomain_kernels import td_cycles
from resonator._hb.waveform_kernels import _extrema, _state_at_zero, linear_guess, waveform_extrema
from resonator.force_kernels import internal_force_dz
from resonator.layout import P_MASS, ST_NOT_CONVERGED, ST_OK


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
def td_attractor(x, omega, U, p, H, ct, st, tol, xfloor, maxit, w,
                  steps_per_sample, max_cycles, esc_lo, esc_hi):
    """Integrate from the state of x at phase 0 until Newton (started from the last period)
    converges to a stable solution; x is overwritten with it. Returns status.

    The time-domain fallback of :func:`hb_sweep`, called by its driver (``resonator.hb``) when the
    kernel asks for it (:data:`NEED_TD`): a sweep that never needs it never compiles it (the RK4
    integration and its Newton polish were a third of the sweep kernel's compile time)."""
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
def _first_point(x, omega, U, p, H, ct, st, tol, xfloor, maxit, w):
    """Stable solution at the first frequency, as a slow ramp of the drive would find it.

    Newton from the linear response; failing that, natural continuation in the drive amplitude
    from 0 to U (steps halved on failure), and last a time-domain run from the last good state
    (:data:`NEED_TD`: x holds that state, the caller runs :func:`td_attractor`). x is overwritten;
    returns status.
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
    return NEED_TD      # the caller runs td_attractor(x, ..., 4 * maxit, ...) from here


# hb_sweep asks its caller for the time-domain fallback with this code (not a status: the caller
# runs td_attractor on out.x[done] and calls hb_sweep again with the same ``state``)
NEED_TD = -1
# ``state.ints`` of a sweep that stopped for the fallback: where to resume and the branch bookkeeping
R_PHASE = 0         # PHASE_START, PHASE_FIRST_TD (row 0 holds the fallback's result), PHASE_JUMP_TD (row i)
R_I = 1
R_I_REF = 2
R_CAREFUL = 3
R_BRANCH = 4
R_BRANCH_REF = 5
N_RESUME = 6
PHASE_START = 0
PHASE_FIRST_TD = 1
PHASE_JUMP_TD = 2
# state.ints, and state.xref = x_ref (2H+1) then ω_ref
SweepState = namedtuple("SweepState", ["ints", "xref"])


def new_state(H):
    """A fresh :data:`SweepState` for H harmonics (Python side)."""
    return SweepState(np.zeros(N_RESUME, dtype=np.int64), np.zeros(2 * H + 2))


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


@njit(cache=True, inline="always")
def _store_point(out, i, x, jumped, trunc, H, ct, st, w, o):
    """Row i of the sweep's output from its solution x, once its waveform is inside the table and the
    potential well (else that status, and nothing is written)."""
    zmax, zmin = _extrema(x, H, ct, st, w.smp, np.int64(_CR))
    status = _check_bounds(zmax, zmin, o.tab_lo, o.tab_hi, o.esc_lo, o.esc_hi)
    if status != ST_OK:
        return status
    _set_row(out.x, i, x)
    out.zmax[i] = zmax
    out.zmin[i] = zmin
    out.jump[i] = jumped
    out.trunc_m[i] = trunc
    return ST_OK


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
def hb_sweep(p, U, omegas, H, ct, st, o, out, state):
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

    That fallback is not compiled into this kernel: the sweep returns (i, :data:`NEED_TD`) with
    the state to integrate from in ``out.x[i]`` and its bookkeeping in ``state`` (a
    :data:`SweepState`, zeros for a new sweep); the caller overwrites ``out.x[i]`` with
    :func:`td_attractor`'s solution and calls again, and the sweep goes on exactly as if it had
    integrated itself.
    """
    n = 2 * H + 1
    npts = omegas.shape[0]
    tol = o.tol
    xfloor = o.xfloor
    maxit = o.maxit
    stats = out.stats
    ri = state.ints
    phase = ri[R_PHASE]
    ri[R_PHASE] = PHASE_START
    if phase == PHASE_START:
        for k in range(stats.shape[0]):
            stats[k] = 0
    ws = max(abs(omegas[npts - 1] - omegas[0]), 1e-3 * abs(omegas[0]))   # ω scale of arclength
    jump_steps = np.int64(400)
    w = _new_work(H, ct.shape[1])
    x = np.empty(n)
    xt = np.empty(n)
    xpred = np.empty(n)
    xref = np.empty(n)
    lu_ok = False           # w.mat[4] holds a factorisation usable by the chord
    i_ref = np.int64(0)     # last point whose stability was checked (stable)
    w_ref = omegas[0]
    careful_until = np.int64(0)     # points <= this one are solved with full checks (after a backtrack)
    branch_len = np.int64(1)    # solutions on the current branch ending at point i-1
    branch_at_ref = branch_len
    i = np.int64(1)
    if phase == PHASE_JUMP_TD:
        i = ri[R_I]
        i_ref = ri[R_I_REF]
        careful_until = ri[R_CAREFUL]
        branch_len = ri[R_BRANCH]
        branch_at_ref = ri[R_BRANCH_REF]
        for j in range(n):
            xref[j] = state.xref[j]
        w_ref = state.xref[n]
    else:
        if phase == PHASE_FIRST_TD:
            for j in range(n):
                x[j] = out.x[0, j]
        else:
            st0 = _first_point(x, omegas[0], U, p, H, ct, st, tol, xfloor, maxit, w)
            if st0 == NEED_TD:
                _set_row(out.x, np.int64(0), x)
                ri[R_PHASE] = PHASE_FIRST_TD
                return 0, NEED_TD
            if st0 != ST_OK:
                return 0, st0
        _eval_residual(x, omegas[0], U, p, H, ct, st, w, w.vec[0], np.bool_(True))
        st0 = _store_point(out, np.int64(0), x, False, _truncation_estimate(w, omegas[0], p, H, ct.shape[0] - 1),
                           H, ct, st, w, o)
        if st0 != ST_OK:
            return 0, st0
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
        if phase == PHASE_JUMP_TD:
            # back from the time-domain fallback at point i: its solution is in out.x[i]
            phase = PHASE_START
            for j in range(n):
                xt[j] = out.x[i, j]
            jumped = _rel_change(xt, xpred, xprev, xfloor) > o.max_rel_change
            _eval_residual(xt, w1, U, p, H, ct, st, w, w.vec[0], np.bool_(True))
            trunc = _truncation_estimate(w, w1, p, H, ct.shape[0] - 1)
            lu_ok = False
            status = _store_point(out, i, xt, jumped, trunc, H, ct, st, w, o)
            if status != ST_OK:
                return i, status
            branch_len = 1 if jumped else branch_len + 1
            i += 1
            continue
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
                # the caller integrates from the last good state (td_attractor with 4 * maxit) and
                # comes back to the PHASE_JUMP_TD branch above
                _set_row(out.x, i, xprev)
                ri[R_PHASE] = PHASE_JUMP_TD
                ri[R_I] = i
                ri[R_I_REF] = i_ref
                ri[R_CAREFUL] = careful_until
                ri[R_BRANCH] = branch_len
                ri[R_BRANCH_REF] = branch_at_ref
                for j in range(n):
                    state.xref[j] = xref[j]
                state.xref[n] = w_ref
                return i, NEED_TD
            _eval_residual(xt, w1, U, p, H, ct, st, w, w.vec[0], np.bool_(True))
            trunc = _truncation_estimate(w, w1, p, H, ct.shape[0] - 1)
            lu_ok = False
        status = _store_point(out, i, xt, jumped, trunc, H, ct, st, w, o)
        if status != ST_OK:
            return i, status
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
