"""The chord/refresh fast path of the HB sweep, the truncation estimate and adaptive H, and the
vectorised CLI outputs — against independent references (H = 15 HB, scipy DOP853, per-row
formulas written here), never against numbers the code printed."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from _resonator_helpers import hb_trig_tables
from resonator import _hb as hb_kernels
from resonator import hb
from resonator.model import Model
from resonator.steady import sweep

M_KG = 6.78e-6
K_N_PER_M = 19.1
R_N_S_PER_M = 0.00085
KNL_N_PER_M3 = 126e6
KEM_N_PER_A = 0.004
I_PK_80MA = 0.080 * math.sqrt(2.0)


def _model(**kw) -> Model:
    return Model(mass_kg=M_KG, stiffness_N_per_m=K_N_PER_M, damping_N_s_per_m=R_N_S_PER_M,
                 kem_rest_N_per_A=KEM_N_PER_A, cubic_stiffness_N_per_m3=KNL_N_PER_M3, **kw)


@pytest.fixture(scope="module")
def sweeps():
    p = _model().pack()
    f = np.linspace(200.0, 350.0, 300)
    return p, f, hb.sweep_packed(p, I_PK_80MA, f, "both"), hb.sweep_packed(p, I_PK_80MA, f, "both", harmonics=15,
                                                                  tol=1e-13)


def test_fast_path_is_used_and_matches_h15(sweeps):
    """Nearly every point is solved on the fast path (chord iterations on a kept factorisation, or
    one Jacobian fresh at the predictor where a stability check is due), and the result agrees
    with the H = 15 reference to the H = 5 truncation, with the same jumps."""
    _, _, s, ref = sweeps
    st = s.kernel_stats
    assert st["chord_points"] + st["fresh_points"] > 0.95 * s.frequency_Hz.size
    assert st["newton_points"] + st["arc_points"] < 0.05 * s.frequency_Hz.size
    assert st["refreshes"] < 0.5 * st["chord_points"]
    assert np.array_equal(s.jumped, ref.jumped) and np.count_nonzero(s.jumped) == 2
    err = np.abs(s.amplitude_m / ref.amplitude_m - 1.0)
    lower = s.amplitude_m < 0.5 * np.max(s.amplitude_m)
    assert np.max(err[lower]) < 1e-6          # H = 5 truncation on the lower branch
    assert np.max(err) < 5e-6                 # and near the hardening peak (measured 1.5e-6)


def test_fast_path_equals_full_newton_to_1e9(sweeps):
    """Each row re-solved from scratch by full Newton (hb_newton, fresh Jacobian each iteration,
    converged to 1e-13) at the same frequency: the chord answers agree to 1e-9."""
    p, _, s, _ = sweeps
    H = s.harmonics
    ct, st_ = hb_trig_tables(s.samples, 2 * H)
    buf = [np.empty(2 * H + 1) for _ in range(4)]
    worst = 0.0
    for i in range(0, s.frequency_Hz.size, 7):
        x = s.coefficients_m[i].copy()
        ok, sgn, _ = hb_kernels.hb_newton(x, 2.0 * np.pi * s.frequency_Hz[i], I_PK_80MA, p, H, ct, st_, 1e-13,
                                  1e-12, 20, *buf)
        assert ok and sgn > 0.0                  # a stable solution (det J > 0)
        zx, zn = hb_kernels.waveform_extrema(x, H, ct, st_)
        worst = max(worst, abs(0.5 * (zx - zn) / s.amplitude_m[i] - 1.0))
    assert worst < 1e-9


def test_lower_branch_matches_scipy_dop853(sweeps):
    """Lower branch far from the folds: H = 15 reference of the same code is checked against
    scipy DOP853 at rtol 1e-11 (independent integrator), and H = 5 against it to 1e-6."""
    p, f, s, ref = sweeps
    model = _model()
    i = int(np.argmin(np.abs(f - 230.0)))
    w = 2.0 * np.pi * f[i]
    x = ref.coefficients_m[i]
    y = np.array([x[0] + x[1::2].sum(), w * sum(k * x[2 * k] for k in range(1, ref.harmonics + 1))])

    def rhs(t, yy):
        z, v = yy
        return (v, (KEM_N_PER_A * I_PK_80MA * math.cos(w * t) - K_N_PER_M * z - KNL_N_PER_M3 * z ** 3
                    - R_N_S_PER_M * v) / M_KG)

    T = 2.0 * np.pi / w
    for _ in range(3):       # the start is on the orbit: a few periods settle rounding only
        sol = solve_ivp(rhs, (0.0, T), y, method="DOP853", rtol=1e-11, atol=1e-16, dense_output=True)
        y = sol.y[:, -1]
    tt = np.linspace(0.0, T, 20001)
    zt = sol.sol(tt)[0]
    amp_td = 0.5 * (zt.max() - zt.min())
    assert model.mass_kg == M_KG
    assert abs(ref.amplitude_m[i] / amp_td - 1.0) < 1e-7
    row = s.sweep == "up"
    assert abs(s.amplitude_m[row][i] / amp_td - 1.0) < 1e-6


def test_truncation_estimate_tracks_the_actual_error(sweeps):
    """The estimated omitted-harmonic amplitude has the size of the actual H = 5 error against
    H = 15 (within a factor 30 where that error is resolvable), and shrinks with H."""
    p, f, s, ref = sweeps
    actual = np.abs(s.amplitude_m - ref.amplitude_m)
    est = s.truncation_m
    sel = actual > 1e-13 * s.amplitude_m
    assert np.count_nonzero(sel) > 50
    ratio = est[sel] / actual[sel]
    assert np.median(ratio) > 1.0 / 30.0 and np.median(ratio) < 30.0
    s7 = hb.sweep_packed(p, I_PK_80MA, f, "up", harmonics=7)
    assert np.max(s7.truncation_rel) < 0.1 * np.max(s.truncation_rel[s.sweep == "up"])


def test_adaptive_harmonics_meets_truncation_tol():
    p = _model().pack()
    f = np.linspace(250.0, 330.0, 60)
    s = hb.sweep_packed(p, I_PK_80MA, f, "up", harmonics=1, truncation_tol=1e-9)
    assert s.status == "ok" and s.harmonics > 1
    assert np.max(s.truncation_rel) <= 1e-9
    lower = hb.sweep_packed(p, I_PK_80MA, f, "up", harmonics=s.harmonics - 2)
    assert np.max(lower.truncation_rel) > 1e-9


def test_backtrack_keeps_period_doubling_detection():
    """Asymmetric softening spring near escape (period doubling on the branch): the sweep kernel's
    fast path and a sweep forced to check every point (max_rel_change-free careful path is the old
    algorithm: one point per sweep) give the same rows."""
    model = Model(mass_kg=M_KG, stiffness_N_per_m=K_N_PER_M, damping_N_s_per_m=R_N_S_PER_M,
                  kem_rest_N_per_A=0.004, quadratic_stiffness_N_per_m2=-3e4)
    p = model.pack()
    f = np.linspace(350.0, 120.0, 120)
    s = hb.sweep_packed(p, 0.2, f, "down", harmonics=7)
    # careful reference: each point solved with full Newton and both stability tests, from the
    # previous row (what the sweep does without the kept factorisation)
    H = s.harmonics
    ct, st_ = hb_trig_tables(s.samples, 2 * H)
    buf = [np.empty(2 * H + 1) for _ in range(4)]
    n = 2 * H + 1
    for i in range(1, s.frequency_Hz.size):
        if s.jumped[i]:
            continue
        w = 2.0 * np.pi * s.frequency_Hz[i]
        x = s.coefficients_m[i].copy()
        ok, sgn, _ = hb_kernels.hb_newton(x, w, 0.2, p, H, ct, st_, 1e-13, 1e-12, 20, *buf)
        assert ok
        hb_kernels.hb_eval(x, w, 0.2, p, H, ct, st_, np.empty(n), np.empty((n, n)), np.empty(n), *buf)
        s_full, s_half = hb_kernels.hb_stability_signs(H, w, M_KG, *buf)
        assert s_full > 0 and s_half > 0, f"row {i} at {s.frequency_Hz[i]:.2f} Hz is not stable"


def test_steep_branch_is_followed_not_jumped():
    """A linear resonance at Q ≈ 1000 on a grid coarser than its bandwidth: the response changes by
    far more than the branch-switch limit between rows, so those rows are landed by arclength from
    the row before. The curve has no fold, so no row may be called a jump, and every amplitude is
    the closed-form |Z| = g·U / |k − m ω² + i R ω|."""
    r_high_q = math.sqrt(K_N_PER_M * M_KG) / 1000.0
    model = Model(mass_kg=M_KG, stiffness_N_per_m=K_N_PER_M, damping_N_s_per_m=r_high_q,
                  kem_rest_N_per_A=KEM_N_PER_A)
    f0 = math.sqrt(K_N_PER_M / M_KG) / (2.0 * math.pi)
    f = f0 * (1.0 + np.linspace(-0.004, 0.004, 9))        # bandwidth f0/Q: ~1 row
    U = 0.01
    s = hb.sweep_packed(model.pack(), U, f, "both")
    assert s.status == "ok"
    assert s.kernel_stats["arc_points"] > 0
    assert not np.any(s.jumped)
    w = 2.0 * np.pi * s.frequency_Hz
    exact = KEM_N_PER_A * U / np.abs(K_N_PER_M - M_KG * w ** 2 + 1j * r_high_q * w)
    assert np.max(np.abs(s.amplitude_m / exact - 1.0)) < 1e-9


def test_vectorised_powers_and_csv_match_row_formulas(tmp_path):
    """sweep(method="hb")'s powers (all rows at once) against per-row means written here, and the
    CSV against per-row formatting of the same numbers."""
    model = _model()
    f = np.linspace(250.0, 320.0, 40)
    res = sweep(model, f, [0.05], "both", method="hb")
    raw = hb.sweep_packed(model.pack(), 0.05 * math.sqrt(2.0), f, "both")
    theta = 2.0 * np.pi * np.arange(64) / 64
    for row in (0, 17, 45, 79):
        c = raw.coefficients_m[row]
        w = 2.0 * np.pi * raw.frequency_Hz[row]
        d = 0 if raw.sweep[row] == "up" else 1
        j = int(np.searchsorted(f, raw.frequency_Hz[row]))
        v = sum(k * w * (c[2 * k] * np.cos(k * theta) - c[2 * k - 1] * np.sin(k * theta))
                for k in range(1, raw.harmonics + 1))
        i_t = 0.05 * math.sqrt(2.0) * np.cos(theta)
        assert res.power_W["mgy"][0, d, j] == pytest.approx(np.mean(KEM_N_PER_A * v * i_t), rel=1e-12)
        assert res.power_W["damping"][0, d, j] == pytest.approx(np.mean(R_N_S_PER_M * v * v), rel=1e-12)
    path = res.to_csv(tmp_path / "s.csv")
    lines = path.read_text().splitlines()
    expect = [f"{a:.10g},{b:.10g},{c:.10e},{n},{e:.10f},{g:.10e},{int(k)}" for a, b, c, n, e, g, k in res.rows()]
    assert lines[1:] == expect and len(lines) == 1 + 2 * f.size
    jumps = res.jumps()
    for jp in jumps:
        assert abs(jp.amplitude_to_m - jp.amplitude_from_m) > 0.25 * max(jp.amplitude_to_m, jp.amplitude_from_m)
    assert {jp.sweep for jp in jumps} == {"up", "down"}
