"""Uncertainties of a fit whose prediction jumps: the covariance's Jacobian must not cross a fold."""

import importlib

import numpy as np
import pytest

from emfield import load_device
from resonator.diagnosis.sweeps import _fit as FF
from resonator.diagnosis import synthetic as S
from resonator.diagnosis.measured import read_measured_set

D = importlib.import_module("resonator.diagnosis.diagnose")


def _bounds(sp, prob):
    return (np.concatenate([sp.lower, np.full(prob.n_nuisance(), -1.0)]),
            np.concatenate([sp.upper, np.full(prob.n_nuisance(), 1.0)]))


def _differences(residuals, theta, steps):
    """One-sided differences of ``residuals`` over ``steps`` (one per parameter, signed)."""
    r0 = residuals(theta)
    J = np.empty((r0.size, theta.size))
    for q in range(theta.size):
        t = theta.copy()
        t[q] += steps[q]
        J[:, q] = (residuals(t) - r0) / (t[q] - theta[q])
    return J


def _sigma(J):
    return np.sqrt(np.diag(np.linalg.pinv(J.T @ J, rcond=1e-12)))


def test_a_data_point_at_a_predicted_jump_does_not_shrink_the_uncertainty(tmp_path):
    """Hardening Duffing sweeps; θ placed half a finite-difference step below the value of k_nl where
    the up sweep's predicted jump passes a data point, so the forward difference of that row crosses
    the jump (its entry is the jump over the step). The covariance from jump_robust_jacobian matches
    the one from central differences 1000 times finer (no crossing) to 1e-3; scipy's forward
    difference alone would make σ(k_nl) many times too small."""
    case = S.make_case(7, ("cubic_stiffness:hardening",), tmp_path, n_levels=3, points=30, noise_rel=0.01,
                       phase=False, offset=False, layout="one_file")
    dev = load_device(case.device)
    st = D._setup(read_measured_set(case.files, dev), dev, None)
    prob, sp = st.prob, D._space(st, ("cubic_stiffness",))
    # the branch-following objective (kept for a k_em(z) drive) is the one whose prediction jumps
    prob.branch_scales = None
    full = FF.fit(sp, prob, np.array([0.0, 0.0, 0.0, 0.3]))
    assert full.success

    def residuals(th):
        return FF.normalized(FF.evaluate(sp, th, prob), prob)

    j = list(sp.names).index("cubic_stiffness")
    # a k_nl where one row's prediction jumps: scan, then bisect to 1e-14
    grid = full.theta[j] + np.linspace(-0.05, 0.05, 41)
    rows = np.array([residuals(np.where(np.arange(full.theta.size) == j, c, full.theta)) for c in grid])
    steps = np.abs(np.diff(rows, axis=0))
    k, i = np.unravel_index(np.argmax(steps), steps.shape)
    assert steps[k, i] > 20.0            # a jump of the prediction, in noise units
    lo, hi = grid[k], grid[k + 1]
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        t = full.theta.copy()
        t[j] = mid
        lo, hi = (mid, hi) if abs(residuals(t)[i] - rows[k, i]) < 0.5 * steps[k, i] else (lo, mid)
    theta = full.theta.copy()
    theta[j] = lo - 0.5 * FF.DIFF_STEP * abs(lo)      # scipy's forward step (DIFF_STEP·|θ|) crosses the jump

    r0 = residuals(theta)
    scale = ((1.0 + (r0 / FF.ROBUST_SCALE) ** 2) ** -0.75)[:, None]   # scipy's soft-L1 rows
    steps = FF.scipy_forward_steps(theta, *_bounds(sp, prob))
    assert 0.0 < theta[j] + steps[j] - lo < abs(steps[j])
    forward = _differences(residuals, theta, steps) * scale
    at = FF.Fit(theta, FF.evaluate(sp, theta, prob), forward, r0.size, 0, True)
    robust = FF.jump_robust_jacobian(sp, prob, at)
    fine = 0.5 * (_differences(residuals, theta, 1e-3 * steps) + _differences(residuals, theta, -1e-3 * steps)) * scale
    assert abs(forward[i, j]) > 1e3 * abs(fine[i, j])          # the crossing this test is about
    assert np.max(np.abs(_sigma(robust) / _sigma(fine) - 1.0)) < 1e-3
    assert _sigma(forward)[j] < 0.2 * _sigma(fine)[j]
    assert np.allclose(FF.covariance(at, 2.0, robust), 2.0 * np.linalg.pinv(robust.T @ robust, rcond=1e-12))


def test_smooth_rows_keep_the_fits_own_jacobian(tmp_path):
    """scipy's steps are what scipy_forward_steps says (a fit's own Jacobian is the forward difference
    over them to 1e-9), and where no jump is crossed the robust Jacobian is scipy's (rows whose two
    sides agree), the rest differing from it only by the curvature term: the covariance is the same
    to 1 %."""
    case = S.make_case(11, (), tmp_path, n_levels=3, points=20, noise_rel=0.02, phase=False, offset=False,
                       layout="one_file")
    dev = load_device(case.device)
    st = D._setup(read_measured_set(case.files, dev), dev, None)
    sp = D._space(st, ())
    full = FF.fit(sp, st.prob, np.zeros(3))
    r0 = FF.normalized(full.raw, st.prob)
    own = FF._unscaled_jacobian(full, r0)
    steps = FF.scipy_forward_steps(full.theta, *_bounds(sp, st.prob))
    ours = _differences(lambda th: FF.normalized(FF.evaluate(sp, th, st.prob), st.prob), full.theta, steps)
    assert np.max(np.abs(ours - own)) <= 1e-9 * np.max(np.abs(own))
    robust = FF.jump_robust_jacobian(sp, st.prob, full)
    assert robust.shape == full.jac.shape
    agree = np.isclose(robust, full.jac, rtol=1e-12, atol=0)
    assert agree.mean() > 0.9
    assert _sigma(robust) == pytest.approx(_sigma(full.jac), rel=1e-2)


def test_branch_scores_do_not_jump_where_the_path_does(tmp_path):
    """The same scan of k_nl across the fit: on the branch-following path one row jumps by tens of
    noise units; scored on the stable branches no row moves by more than a few noise units between
    neighbouring k_nl (the fold moving past a point moves its distance continuously)."""
    case = S.make_case(7, ("cubic_stiffness:hardening",), tmp_path, n_levels=3, points=30, noise_rel=0.01,
                       phase=False, offset=False, layout="one_file")
    dev = load_device(case.device)
    st = D._setup(read_measured_set(case.files, dev), dev, None)
    prob, sp = st.prob, D._space(st, ("cubic_stiffness",))
    assert prob.branch_scales is not None
    full = FF.fit(sp, prob, np.array([0.0, 0.0, 0.0, 0.3]))
    j = list(sp.names).index("cubic_stiffness")
    grid = full.theta[j] + np.linspace(-0.05, 0.05, 41)

    def scan():
        return np.array([FF.normalized(FF.evaluate(sp, np.where(np.arange(full.theta.size) == j, c, full.theta),
                                                   prob), prob) for c in grid])

    branch = np.abs(np.diff(scan(), axis=0)).max()
    prob.branch_scales = None
    path = np.abs(np.diff(scan(), axis=0)).max()
    assert path > 20.0
    assert branch < 0.1 * path
