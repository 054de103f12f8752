"""Harmonic balance (resonator.hb, resonator._hb) against independent references.

References written here, not taken from the code under test: the closed-form linear response,
a test-local fixed-step RK4 integrator of the equation of motion written out term by term (no
shared kernels), and jump frequencies of a time-domain up/down sweep with that integrator.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from numba import njit

from emfield.errors import InputError
from _resonator_helpers import hb_trig_tables
from resonator import _hb as hb_kernels
from resonator import layout
from resonator import force_kernels
from resonator import hb
from resonator.model import Model

# Table 2 "used values" of the paper
M_KG = 6.78e-6
K_N_PER_M = 19.1
R_N_S_PER_M = 0.00085
KNL_N_PER_M3 = 126e6
I_PK_80MA = 0.080 * math.sqrt(2.0)
F_GRID_HZ = np.linspace(200.0, 350.0, 200)


def _paper_kem_rest() -> float:
    """k_em of the paper prototype at rest (emfield table), N/A."""
    from emfield import get_table, load_device

    dev = load_device(None)
    tab = get_table(dev)
    return float(tab.kem_at(np.array([dev.mechanics.rest_offset_m]))[0])


@pytest.fixture(scope="module")
def kem_rest():
    return _paper_kem_rest()


def _model(kem=0.004, **kw) -> Model:
    return Model(mass_kg=M_KG, stiffness_N_per_m=K_N_PER_M, damping_N_s_per_m=R_N_S_PER_M,
                 kem_rest_N_per_A=kem, **kw)


# ----------------------------------------------------------------------------------------------
# independent time-domain reference (explicit formula, own RK4)
# ----------------------------------------------------------------------------------------------
@njit(cache=True)
def _ref_accel(z, v, t, q):
    # q = m, R, k, knl, k2, c2, Fc, vs, g0, g1, g2, U, omega ; gain g0 (1 + g1 z + g2 z^2)
    f = (q[2] * z + q[3] * z ** 3 + q[4] * z ** 2 + q[1] * v + q[5] * v * abs(v)
         + q[6] * math.tanh(v / q[7]))
    g = q[8] * (1.0 + q[9] * z + q[10] * z * z)
    return (g * q[11] * math.cos(q[12] * t) - f) / q[0]


@njit(cache=True)
def _ref_periods(z, v, q, spp, n_periods):
    """RK4 over n_periods drive periods from phase 0; returns z, v and z samples of the last."""
    h = 2.0 * math.pi / q[12] / spp
    zs = np.empty(spp)
    for c in range(n_periods):
        for i in range(spp):
            zs[i] = z
            t = i * h
            k1z = v
            k1v = _ref_accel(z, v, t, q)
            k2z = v + 0.5 * h * k1v
            k2v = _ref_accel(z + 0.5 * h * k1z, k2z, t + 0.5 * h, q)
            k3z = v + 0.5 * h * k2v
            k3v = _ref_accel(z + 0.5 * h * k2z, k3z, t + 0.5 * h, q)
            k4z = v + h * k3v
            k4v = _ref_accel(z + h * k3z, k4z, t + h, q)
            z += h / 6.0 * (k1z + 2.0 * k2z + 2.0 * k3z + k4z)
            v += h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v)
    return z, v, zs


@njit(cache=True)
def _ref_steady(z, v, q, spp, rtol, max_periods):
    """Integrate period by period until the state at phase 0 changes by < rtol·amplitude."""
    zs = np.empty(spp)
    for c in range(max_periods):
        z0 = z
        v0 = v
        z, v, zs = _ref_periods(z, v, q, spp, 1)
        amp = 0.5 * (zs.max() - zs.min()) + 1e-300
        if abs(z - z0) < rtol * amp and abs(v - v0) / q[12] < rtol * amp:
            return z, v, zs, True
    return z, v, zs, False


@njit(cache=True)
def _ref_sweep(q, omegas, spp, rtol, max_periods):
    """Time-domain sweep in the given order, state carried over; half peak-to-peak per point."""
    out = np.empty(omegas.shape[0])
    z = 0.0
    v = 0.0
    for i in range(omegas.shape[0]):
        q[12] = omegas[i]
        z, v, zs, ok = _ref_steady(z, v, q, spp, rtol, max_periods)
        out[i] = 0.5 * (_refined_extremum(zs, 1.0) + _refined_extremum(zs, -1.0))
    return out


@njit(cache=True)
def _refined_extremum(zs, sgn):
    """sgn·(max of sgn·z) of periodic samples, refined by a parabola through the 3 nearest."""
    n = zs.shape[0]
    i = np.argmax(sgn * zs)
    a = sgn * zs[(i - 1) % n]
    b = sgn * zs[i]
    c = sgn * zs[(i + 1) % n]
    den = a - 2.0 * b + c
    d = 0.5 * (a - c) / den if den != 0.0 else 0.0
    return b - 0.25 * (a - c) * d


def _q(model: Model, U: float, omega: float, g1=0.0, g2=0.0) -> np.ndarray:
    return np.array([model.mass_kg, model.damping_N_s_per_m, model.stiffness_N_per_m,
                     model.cubic_stiffness_N_per_m3, model.quadratic_stiffness_N_per_m2,
                     model.quadratic_damping_N_s2_per_m2, model.coulomb_force_N,
                     model.coulomb_smoothing_m_per_s, model.kem_rest_N_per_A, g1, g2, U, omega])


def _fourier(zs: np.ndarray, H: int) -> np.ndarray:
    """[a0, a1, b1, ...] of samples over one period starting at phase 0."""
    n = zs.shape[0]
    tau = 2.0 * np.pi * np.arange(n) / n
    x = [zs.mean()]
    for k in range(1, H + 1):
        x += [2.0 * np.mean(zs * np.cos(k * tau)), 2.0 * np.mean(zs * np.sin(k * tau))]
    return np.array(x)


def _peak_to_peak_half(zs: np.ndarray) -> float:
    """Half peak-to-peak with parabolic refinement of the sampled extrema."""
    return 0.5 * (_refined_extremum(zs, 1.0) + _refined_extremum(zs, -1.0))


def _td_check(model, U, f_Hz, hbrow_x, H, g1=0.0, g2=0.0, spp=2048):
    """TD steady state started from the HB state perturbed by 2 %; returns (x_td, amp_td)."""
    q = _q(model, U, 2.0 * np.pi * f_Hz, g1, g2)
    z0 = hbrow_x[0] + hbrow_x[1::2].sum()
    v0 = 2.0 * np.pi * f_Hz * sum(k * hbrow_x[2 * k] for k in range(1, H + 1))
    z, v, zs, ok = _ref_steady(1.02 * z0, 0.98 * v0, q, spp, 1e-11, 5000)
    assert ok
    return _fourier(zs, H), _peak_to_peak_half(zs)


# ----------------------------------------------------------------------------------------------
# linear model: closed form
# ----------------------------------------------------------------------------------------------
def _closed_form(kem, I, f):
    w = 2.0 * np.pi * f
    return kem * I / np.sqrt((K_N_PER_M - M_KG * w ** 2) ** 2 + (R_N_S_PER_M * w) ** 2)


def test_linear_sweep_matches_closed_form():
    r = hb.sweep_packed(_model(0.004).pack(), I_PK_80MA, F_GRID_HZ, "both")
    assert r.status == "ok"
    assert r.frequency_Hz.shape == (400,)
    expect = _closed_form(0.004, I_PK_80MA, r.frequency_Hz)
    assert np.max(np.abs(r.amplitude_m / expect - 1.0)) <= 1e-6
    # phase of a linear oscillator: tan φ = −Rω/(k − mω²), lag in (−π, 0)
    w = 2.0 * np.pi * r.frequency_Hz
    phi = np.arctan2(-R_N_S_PER_M * w, K_N_PER_M - M_KG * w ** 2)
    assert np.max(np.abs(r.phase_rad - phi)) <= 1e-9
    assert np.max(np.abs(r.offset_m)) <= 1e-12 * expect.max()
    assert not np.any(r.jumped)


def test_linear_continuation_matches_closed_form():
    r = hb.harmonic_balance(_model(0.004), I_PK_80MA, 200.0, 350.0)
    assert r.status == "ok" and r.folds == ()
    assert np.all(r.stable)
    assert np.all(np.diff(r.frequency_Hz) > 0.0)
    assert r.frequency_Hz[0] == pytest.approx(200.0, rel=1e-12)
    assert r.frequency_Hz[-1] == pytest.approx(350.0, rel=1e-12)
    expect = _closed_form(0.004, I_PK_80MA, r.frequency_Hz)
    assert np.max(np.abs(r.amplitude_m / expect - 1.0)) <= 1e-6
    # Floquet exponents of the linear oscillator: Re λ = −R/(2m)
    assert np.allclose(r.floquet_max_real_1_per_s, -R_N_S_PER_M / (2.0 * M_KG), rtol=1e-6)


@settings(deadline=None, derandomize=True, max_examples=12)
@given(m=st.floats(1e-6, 1e-4), k=st.floats(1.0, 100.0), zeta=st.floats(0.005, 0.3),
       U=st.floats(1e-4, 1e-2))
def test_linear_invariants(m, k, zeta, U):
    """Any damped linear oscillator (force drive): closed form, up = down, no jumps."""
    R = 2.0 * zeta * math.sqrt(k * m)
    mod = Model(mass_kg=m, stiffness_N_per_m=k, damping_N_s_per_m=R, kem_rest_N_per_A=1.0)
    f0 = math.sqrt(k / m) / (2.0 * math.pi)
    f = np.linspace(0.5 * f0, 1.5 * f0, 41)
    r = hb.sweep_packed(mod.pack(), U, f, "both", harmonics=3)
    w = 2.0 * np.pi * r.frequency_Hz
    expect = U / np.sqrt((k - m * w ** 2) ** 2 + (R * w) ** 2)
    assert r.status == "ok" and not np.any(r.jumped)
    assert np.max(np.abs(r.amplitude_m / expect - 1.0)) <= 1e-8
    assert np.allclose(r.amplitude_m[:41], r.amplitude_m[41:][::-1], rtol=1e-9, atol=0.0)


# ----------------------------------------------------------------------------------------------
# Duffing
# ----------------------------------------------------------------------------------------------
DUFF = dict(cubic_stiffness_N_per_m3=KNL_N_PER_M3)


@pytest.fixture(scope="module")
def duffing_curve():
    return hb.harmonic_balance(_model(0.004, **DUFF), I_PK_80MA, 200.0, 350.0, harmonics=7)


def test_duffing_stable_branch_matches_time_domain(duffing_curve):
    """HB (H = 7) vs the RK4 steady state at stable points on both branches: ≤ 1e-5."""
    r = duffing_curve
    model = _model(0.004, **DUFF)
    f_lo, f_hi = sorted(f.frequency_Hz for f in r.folds)
    picks = []
    for target, want_high in ((250.0, None), (305.0, True), (305.0, False), (340.0, None)):
        cand = np.flatnonzero(r.stable & (np.abs(r.frequency_Hz - target) < 3.0))
        if want_high is not None:
            sel = r.amplitude_m[cand] > np.median(r.amplitude_m[cand])
            cand = cand[sel] if want_high else cand[~sel]
        picks.append(int(cand[0]))
    assert f_lo < 305.0 < f_hi
    for i in picks:
        x_td, a_td = _td_check(model, I_PK_80MA, r.frequency_Hz[i], r.coefficients_m[i], 7)
        a1 = r.harmonic_amplitude_m[i, 0]
        assert np.max(np.abs(r.coefficients_m[i] - x_td)) <= 1e-5 * a1
        assert abs(r.amplitude_m[i] / a_td - 1.0) <= 1e-5


def test_duffing_folds_match_time_domain_jumps(duffing_curve):
    """Jumps of time-domain up/down sweeps (step 0.5 Hz) happen within one step past the folds,
    and sweep_packed jumps at the same grid points."""
    r = duffing_curve
    assert len(r.folds) == 2
    f_lo, f_hi = sorted(q.frequency_Hz for q in r.folds)
    by_f = {q.frequency_Hz: q.jump_sweep for q in r.folds}
    assert by_f[f_hi] == "up" and by_f[f_lo] == "down"   # hardening: up jumps down at the top fold
    model = _model(0.004, **DUFF)
    f = np.arange(280.0, 330.0, 0.5) + 0.123
    q = _q(model, I_PK_80MA, 0.0)
    up = _ref_sweep(q.copy(), 2.0 * np.pi * f, 256, 1e-7, 20000)
    down = _ref_sweep(q.copy(), 2.0 * np.pi * f[::-1], 256, 1e-7, 20000)[::-1]
    j_up = int(np.argmax(up[1:] / up[:-1] < 0.7)) + 1       # first point after the jump down
    j_dn = int(np.argmax(down[1:] / down[:-1] < 0.7))        # first point after the jump (down)
    assert f[j_up - 1] < f_hi <= f[j_up]
    assert f[j_dn] <= f_lo < f[j_dn + 1]
    s_up = hb.sweep_packed(model.pack(), I_PK_80MA, f, "up", harmonics=7)
    s_dn = hb.sweep_packed(model.pack(), I_PK_80MA, f, "down", harmonics=7)
    assert list(s_up.frequency_Hz[s_up.jumped]) == [f[j_up]]
    assert list(s_dn.frequency_Hz[s_dn.jumped]) == [f[j_dn]]
    # away from the jumps the HB sweep agrees with the time-domain sweep (RK4 with 256 steps)
    assert np.max(np.abs(s_up.amplitude_m / up - 1.0)) < 1e-5
    assert np.max(np.abs(s_dn.amplitude_m[::-1] / down - 1.0)) < 1e-5


def test_sweep_branches_lie_on_continuation_curve(duffing_curve):
    r = duffing_curve
    model = _model(0.004, **DUFF)
    fs = np.linspace(290.0, 320.0, 61)
    for d in ("up", "down"):
        s = hb.sweep_packed(model.pack(), I_PK_80MA, fs, d, harmonics=7)
        for f_i, a_i in zip(s.frequency_Hz, s.amplitude_m):
            near = np.abs(r.frequency_Hz - f_i) < 0.6
            # the sweep value lies between continuation neighbours on a stable branch
            assert np.min(np.abs(r.amplitude_m[near & r.stable] / a_i - 1.0)) < 0.02


def test_stability_hill_vs_determinants_and_time_domain(duffing_curve):
    """Hill's method, the determinant test of the sweep kernel and a perturbed time-domain run
    agree: the middle branch between the folds is unstable, the rest stable."""
    r = duffing_curve
    model = _model(0.004, **DUFF)
    p = model.pack()
    H = r.harmonics
    ct, st_ = hb_trig_tables(r.samples, 2 * H)
    f_lo, f_hi = sorted(q.frequency_Hz for q in r.folds)
    n_unstable = int(np.count_nonzero(~r.stable))
    assert n_unstable > 5
    assert np.all((r.frequency_Hz[~r.stable] > f_lo - 1e-6) & (r.frequency_Hz[~r.stable] < f_hi + 1e-6))
    Sc, Ss, Dc, Ds = (np.empty(2 * H + 1) for _ in range(4))
    n = 2 * H + 1
    agree = 0
    for i in range(r.frequency_Hz.shape[0]):
        w = 2.0 * np.pi * r.frequency_Hz[i]
        res = np.empty(n)
        hb_kernels.hb_eval(r.coefficients_m[i], w, I_PK_80MA, p, H, ct, st_, res, np.empty((n, n)), np.empty(n),
                   Sc, Ss, Dc, Ds)
        s_full, s_half = hb_kernels.hb_stability_signs(H, w, M_KG, Sc, Ss, Dc, Ds)
        if abs(r.floquet_max_real_1_per_s[i]) < 1e-3 * R_N_S_PER_M / M_KG:
            continue  # at a fold both tests are at zero
        agree += int((s_full > 0 and s_half > 0) == bool(r.stable[i]))
        assert (s_full > 0 and s_half > 0) == bool(r.stable[i]), r.frequency_Hz[i]
    assert agree > 100
    # perturb an unstable middle-branch point: the time-domain motion leaves it
    i = int(np.flatnonzero(~r.stable)[n_unstable // 2])
    x = r.coefficients_m[i]
    q = _q(model, I_PK_80MA, 2.0 * np.pi * r.frequency_Hz[i])
    z0 = x[0] + x[1::2].sum()
    v0 = q[12] * sum(k * x[2 * k] for k in range(1, H + 1))
    z, v, zs = _ref_periods(z0 * (1 + 1e-4), v0, q, 512, 200)
    assert abs(_peak_to_peak_half(zs) / r.amplitude_m[i] - 1.0) > 0.1


def test_hysteresis_paper_80mA(kem_rest):
    """80 mA rms, k_nl = 126e6 N/m³, k_em of the paper prototype at rest: up and down sweeps
    differ (jumps, hysteresis); the linear model has none."""
    f = np.linspace(200.0, 350.0, 301)
    duff = _model(kem_rest, **DUFF)
    r = hb.sweep_packed(duff.pack(), I_PK_80MA, f, "both")
    assert r.status == "ok"
    up, down = r.amplitude_m[:301], r.amplitude_m[301:][::-1]
    assert np.max(np.abs(up / down - 1.0)) > 0.3
    assert np.count_nonzero(r.jumped[:301]) == 1 and np.count_nonzero(r.jumped[301:]) == 1
    lin = hb.sweep_packed(_model(kem_rest).pack(), I_PK_80MA, f, "both")
    assert not np.any(lin.jumped)
    assert np.max(np.abs(lin.amplitude_m[:301] / lin.amplitude_m[301:][::-1] - 1.0)) < 1e-9
    cont = hb.harmonic_balance(duff, I_PK_80MA, 200.0, 350.0)
    assert len(cont.folds) == 2 and np.any(~cont.stable)


def test_convergence_with_harmonics():
    model = _model(0.004, **DUFF)
    f = np.linspace(295.0, 315.0, 41)
    ref = hb.sweep_packed(model.pack(), I_PK_80MA, f, "up", harmonics=15)
    errs = []
    for H in (1, 3, 5, 7):
        r = hb.sweep_packed(model.pack(), I_PK_80MA, f, "up", harmonics=H)
        same = r.jumped.sum() == ref.jumped.sum() and np.all(r.jumped == ref.jumped)
        mask = np.ones(f.shape[0], bool) if same else np.abs(r.amplitude_m / ref.amplitude_m - 1) < 0.2
        errs.append(np.max(np.abs(r.amplitude_m[mask] / ref.amplitude_m[mask] - 1.0)))
    assert errs[0] > errs[1] > errs[2] > errs[3]
    assert errs[2] < 1e-4 and errs[3] < 1e-6
    # only odd harmonics for a symmetric spring
    assert np.max(ref.harmonic_amplitude_m[:, 1::2]) <= 1e-12 * np.max(ref.amplitude_m)


# ----------------------------------------------------------------------------------------------
# extra terms
# ----------------------------------------------------------------------------------------------
@pytest.mark.parametrize("extra, H, tol", [
    (dict(quadratic_stiffness_N_per_m2=2e4), 7, 1e-5),
    (dict(quadratic_damping_N_s2_per_m2=0.01), 9, 1e-5),
    (dict(coulomb_force_N=2e-5, coulomb_smoothing_m_per_s=1e-2), 15, 1e-5),
    (dict(coulomb_force_N=2e-5), 25, 2e-3),           # default v_s: nearly sign(v); RK4 limits
])
def test_extra_terms_match_time_domain(extra, H, tol):
    model = _model(0.004, **DUFF, **extra)
    f = np.array([240.0, 275.0, 300.0])
    r = hb.sweep_packed(model.pack(), I_PK_80MA, f, "up", harmonics=H,
                    samples=None if H < 12 else 1024)
    assert r.status == "ok"
    for i in range(f.shape[0]):
        x_td, a_td = _td_check(model, I_PK_80MA, f[i], r.coefficients_m[i], H)
        assert np.max(np.abs(r.coefficients_m[i] - x_td)) <= tol * r.harmonic_amplitude_m[i, 0]
        assert abs(r.amplitude_m[i] / a_td - 1.0) <= tol


def test_quadratic_stiffness_offset_and_second_harmonic():
    k2 = 2e4
    r = hb.sweep_packed(_model(0.004, quadratic_stiffness_N_per_m2=k2).pack(), I_PK_80MA, F_GRID_HZ, "up")
    lin = hb.sweep_packed(_model(0.004).pack(), I_PK_80MA, F_GRID_HZ, "up")
    x = r.coefficients_m
    a0 = r.offset_m
    # exact DC force balance of the periodic motion: k a0 + k2 <z²> = 0 (all other forces average
    # to zero), <z²> = a0² + ½ Σ (a_k² + b_k²)
    mean_z2 = a0 ** 2 + 0.5 * np.sum(x[:, 1:] ** 2, axis=1)
    assert np.max(np.abs(K_N_PER_M * a0 + k2 * mean_z2)) <= 1e-9 * K_N_PER_M * np.max(np.abs(a0))
    # first-order averaging a0 ≈ −k2 A²/(2k) at small amplitude; the push is outward (k2 > 0)
    A = r.harmonic_amplitude_m[:, 0]
    assert np.all(a0 < 0.0)
    small = A < 1e-4
    assert np.allclose(a0[small], -k2 * A[small] ** 2 / (2.0 * K_N_PER_M), rtol=0.02)
    assert np.all(r.harmonic_amplitude_m[:, 1] > 1e-3 * A)
    assert np.max(lin.harmonic_amplitude_m[:, 1]) <= 1e-14


def test_damping_terms_lower_the_peak():
    g0 = 0.004
    base = hb.sweep_packed(_model(g0).pack(), I_PK_80MA, F_GRID_HZ, "up").amplitude_m.max()
    c2 = hb.sweep_packed(_model(g0, quadratic_damping_N_s2_per_m2=0.01).pack(), I_PK_80MA, F_GRID_HZ, "up")
    assert c2.status == "ok" and c2.amplitude_m.max() < 0.97 * base
    assert np.max(np.abs(c2.offset_m)) < 1e-12            # symmetric damping: no offset
    # Coulomb at resonance, first-harmonic balance: R ω0 A = g0 U − 4 Fc / π
    fc = 5e-5
    f = np.linspace(262.0, 272.0, 201)
    r = hb.sweep_packed(_model(g0, coulomb_force_N=fc).pack(), I_PK_80MA, f, "up", harmonics=15, samples=512)
    w0 = math.sqrt(K_N_PER_M / M_KG)
    expect = (g0 * I_PK_80MA - 4.0 * fc / math.pi) / (R_N_S_PER_M * w0)
    assert r.status == "ok"
    assert r.harmonic_amplitude_m[:, 0].max() == pytest.approx(expect, rel=0.01)
    assert np.max(np.abs(r.offset_m)) < 1e-12


def test_table_coupling_matches_time_domain():
    """Current drive with k_em(z) varying (synthetic smooth table): gain enters through AFT."""
    g0, g1, g2 = 0.004, 800.0, -4e6                    # k_em = g0 (1 + g1 z + g2 z²)
    rest = 2e-4
    s = np.linspace(-2e-3, 2.4e-3, 4401)
    zz = s - rest
    kem = g0 * (1.0 + g1 * zz + g2 * zz ** 2)
    dkem = g0 * (g1 + 2.0 * g2 * zz)
    model = _model(g0, **DUFF)
    p = np.concatenate([model.pack(), kem, dkem])
    p[layout.P_COUPLING] = layout.COUPLING_TABLE
    p[layout.P_ZREST] = rest
    p[layout.P_TAB_N] = s.shape[0]
    p[layout.P_TAB_Z0] = s[0]
    p[layout.P_TAB_DZ] = s[1] - s[0]
    f = np.array([250.0, 285.0, 320.0])
    r = hb.sweep_packed(p, I_PK_80MA, f, "up", harmonics=9)
    const = hb.sweep_packed(model.pack(), I_PK_80MA, f, "up", harmonics=9)
    assert r.status == "ok"
    assert np.max(np.abs(r.offset_m)) > 1e-3 * r.amplitude_m.max()     # k_em slope → DC force
    assert np.max(np.abs(r.amplitude_m / const.amplitude_m - 1.0)) > 1e-3
    for i in range(3):
        x_td, a_td = _td_check(model, I_PK_80MA, f[i], r.coefficients_m[i], 9, g1, g2)
        assert np.max(np.abs(r.coefficients_m[i] - x_td)) <= 1e-5 * r.harmonic_amplitude_m[i, 0]


def test_out_of_table_status():
    s = np.linspace(-1e-4, 1e-4, 201)
    model = _model(0.004)
    p = np.concatenate([model.pack(), np.full(201, 0.004), np.zeros(201)])
    p[layout.P_COUPLING] = layout.COUPLING_TABLE
    p[layout.P_TAB_N] = 201
    p[layout.P_TAB_Z0] = s[0]
    p[layout.P_TAB_DZ] = s[1] - s[0]
    r = hb.sweep_packed(p, I_PK_80MA, F_GRID_HZ, "up")
    assert r.status == "out_of_table" and "table" in r.message
    assert 0 < r.frequency_Hz.shape[0] < F_GRID_HZ.shape[0]
    assert np.all(np.isfinite(r.amplitude_m)) and np.all(r.amplitude_m < 1e-4)


# ----------------------------------------------------------------------------------------------
# softening: escape
# ----------------------------------------------------------------------------------------------
def test_softening_escape_is_a_status_not_nan():
    soft = _model(0.004, cubic_stiffness_N_per_m3=-126e6)
    zb = math.sqrt(K_N_PER_M / 126e6)
    ok = hb.sweep_packed(soft.pack(), 0.02, F_GRID_HZ, "both")          # small drive: fine
    assert ok.status == "ok" and ok.amplitude_m.max() < zb
    for U in (0.2, 0.4):
        r = hb.sweep_packed(soft.pack(), U, F_GRID_HZ, "up")
        assert r.status == "escaped" and "escaped" in r.message
        assert np.all(np.isfinite(r.amplitude_m)) and np.all(r.amplitude_m < zb)
        assert r.frequency_Hz.shape == r.amplitude_m.shape
    c = hb.harmonic_balance(soft, 0.4, 200.0, 350.0)
    assert c.status == "escaped" and c.frequency_Hz.shape[0] == 0 and "escaped" in c.message
    c = hb.harmonic_balance(soft, 0.05, 200.0, 350.0)
    assert c.status == "ok" and len(c.folds) == 2
    assert all(q.amplitude_m < zb for q in c.folds)


def test_the_time_domain_fallback_runs_outside_the_sweep_kernel_and_lands_on_a_solution():
    """A softening sweep whose jump neither Newton nor the arclength landing can place
    (k_nl = -126e6 N/m³, 0.1 A peak): the sweep kernel hands the point to the time-domain fallback
    (td_attractor, called from Python and compiled only then) and goes on from it; every row, the
    fallback's included, solves the harmonic-balance equations."""
    soft = _model(0.004, cubic_stiffness_N_per_m3=-126e6).pack()
    f = np.linspace(200.0, 350.0, 121)
    r = hb.sweep_packed(soft, 0.1, f, "up")
    assert r.status == "ok" and r.kernel_stats["td_fallbacks"] == 1 and np.count_nonzero(r.jumped) == 1
    assert r.frequency_Hz.shape == f.shape and np.all(np.isfinite(r.amplitude_m))
    H = r.harmonics
    ct, st_ = hb_trig_tables(r.samples, 2 * H)
    res = np.empty(2 * H + 1)
    worst = 0.0
    for fk, x in zip(r.frequency_Hz, r.coefficients_m):
        hb_kernels.hb_residual(x, 2.0 * np.pi * fk, 0.1, soft, H, ct, st_, res)
        worst = max(worst, float(np.max(np.abs(res))))
    assert worst <= 1e-7 * 0.004 * 0.1       # N, against the drive force g U


def test_a_numerical_blow_up_of_a_hardening_spring_is_not_called_an_escape():
    """k_nl = 1e20 N/m³ (a unit slip) has no potential well to leave: when the time-domain fallback's
    RK4 goes non-finite, the sweep is 'not_converged' with that cause, never 'escaped' past an
    infinite escape amplitude, and no row is NaN."""
    stiff = _model(0.004, cubic_stiffness_N_per_m3=1e20)
    assert hb._escape_bounds(stiff.pack()) == (-math.inf, math.inf)
    r = hb.sweep_packed(stiff.pack(), 0.113, np.linspace(250.0, 290.0, 9), "both")
    assert r.status == "not_converged"
    assert "blew up numerically" in r.message and "escape" not in r.message.replace("no escape barrier", "")
    assert "inf m" not in r.message and np.all(np.isfinite(r.amplitude_m))


# ----------------------------------------------------------------------------------------------
# API edges
# ----------------------------------------------------------------------------------------------
def test_model_sweep_and_packed_sweep_agree_and_csv_schema(tmp_path):
    from resonator.steady import sweep

    model = _model(0.004, **DUFF)
    a = hb.sweep_packed(model.pack(), I_PK_80MA, F_GRID_HZ[:50], "down")
    # the one public entry for a Model (rms current, ascending frequency) solves the same branch
    b = sweep(model, F_GRID_HZ[:50], [I_PK_80MA / math.sqrt(2.0)], "down", method="hb")
    np.testing.assert_allclose(b.amplitude_m[0, 0], a.amplitude_m[::-1], rtol=1e-12, atol=0.0)
    with pytest.raises(InputError, match=r"steady\.sweep\(model"):
        hb.sweep_packed(model, I_PK_80MA, F_GRID_HZ[:50], "down")
    assert np.all(np.diff(a.frequency_Hz) < 0.0) and set(a.sweep) == {"down"}
    path = tmp_path / "hb.csv"
    text = a.to_csv(path)
    assert text.splitlines()[0] == "frequency_Hz,current_rms_A,amplitude_m,sweep,phase_rad,offset_m"
    from resonator.diagnosis.measured import read_measured

    mf = read_measured(path)
    assert mf.rows == 50
    ext = a.to_csv(extended=True).splitlines()
    assert ext[0].endswith("harmonic_5_m,jumped") and len(ext) == 51
    c = hb.harmonic_balance(model, I_PK_80MA, 280.0, 330.0, harmonics=3)
    lines = c.to_csv(tmp_path / "c.csv").splitlines()
    assert len(lines) == c.frequency_Hz.shape[0] + 1 and lines[0].startswith("frequency_Hz,amplitude_m")


def test_plots(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    model = _model(0.004, **DUFF)
    from matplotlib.figure import Figure

    fig = hb.sweep_packed(model.pack(), I_PK_80MA, F_GRID_HZ, "both").plot()
    fig2 = hb.harmonic_balance(model, I_PK_80MA, 280.0, 330.0, harmonics=3).plot(tmp_path / "hb.png")
    assert isinstance(fig, Figure) and fig.axes[0].get_lines() and fig2.axes[0].get_lines()   # Figures, issue 20 item 13
    assert (tmp_path / "hb.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and len(list(tmp_path.iterdir())) == 1
    _, ax = plt.subplots()
    assert hb.sweep_packed(model.pack(), I_PK_80MA, F_GRID_HZ, "both").plot(ax=ax) is ax.figure      # drawn into a given Axes
    plt.close("all")


@pytest.mark.parametrize("call", [
    lambda: hb.sweep_packed(_model().pack(), 0.1, F_GRID_HZ, "sideways"),
    lambda: hb.sweep_packed(_model().pack(), -0.1, F_GRID_HZ),
    lambda: hb.sweep_packed(_model().pack(), float("nan"), F_GRID_HZ),
    lambda: hb.sweep_packed(_model().pack(), 0.1, [100.0, -5.0]),
    lambda: hb.sweep_packed(_model().pack(), 0.1, []),
    lambda: hb.sweep_packed(_model().pack(), 0.1, F_GRID_HZ, harmonics=0),
    lambda: hb.sweep_packed(_model().pack(), 0.1, F_GRID_HZ, harmonics=2.5),
    lambda: hb.sweep_packed(_model().pack(), 0.1, F_GRID_HZ, harmonics=5, samples=8),
    lambda: hb.sweep_packed(np.zeros(5), 0.1, F_GRID_HZ),
    lambda: hb.sweep_packed("model", 0.1, F_GRID_HZ),
    lambda: hb.sweep_packed(Model(mass_kg=M_KG, stiffness_N_per_m=K_N_PER_M, damping_N_s_per_m=0.0).pack(), 0.1, F_GRID_HZ),
    lambda: hb.harmonic_balance(_model(), 0.1, 300.0, 300.0),
    lambda: hb.harmonic_balance(_model(), 0.1, 0.0, 300.0),
    lambda: hb.harmonic_balance(_model(), 0.1, 200.0, 300.0, max_points=1),
])
def test_bad_input_raises_input_error(call):
    with pytest.raises(InputError):
        call()


def test_zero_drive_gives_zero_response():
    r = hb.sweep_packed(_model(0.004, **DUFF).pack(), 0.0, F_GRID_HZ, "both")
    assert r.status == "ok" and np.all(r.amplitude_m == 0.0)


def test_friction_free_derivative_matches_shared_kernel():
    """The friction-free fast path uses _smooth_force_dv; it must equal internal_force_dv(Fc = 0)."""
    from resonator._hb.friction_kernels import _smooth_force_dv

    p = _model(0.004, quadratic_stiffness_N_per_m2=3e4, quadratic_damping_N_s2_per_m2=0.01, **DUFF).pack()
    rng = np.random.default_rng(3)
    for z, v in rng.normal(size=(50, 2)) * [3e-4, 0.5]:
        assert _smooth_force_dv(z, v, p) == force_kernels.internal_force_dv(z, v, p)
        assert force_kernels.smooth_force(z, v, p) == force_kernels.internal_force(z, v, p)


@pytest.mark.parametrize("fc", [0.0, 1e-5])
def test_jacobian_matches_finite_differences(fc):
    """Analytic AFT Jacobian (incl. table gain slope and ∂r/∂ω) vs central differences."""
    model = _model(0.004, quadratic_stiffness_N_per_m2=3e4, quadratic_damping_N_s2_per_m2=0.01,
                   coulomb_force_N=fc, coulomb_smoothing_m_per_s=1e-2, **DUFF)
    s = np.linspace(-2e-3, 2e-3, 2001)
    p = np.concatenate([model.pack(), 0.004 * (1 + 500 * s - 3e6 * s * s), 0.004 * (500 - 6e6 * s)])
    p[layout.P_COUPLING] = 1.0
    p[layout.P_TAB_N] = 2001
    p[layout.P_TAB_Z0] = s[0]
    p[layout.P_TAB_DZ] = s[1] - s[0]
    H = 4
    n = 2 * H + 1
    ct, st_ = hb_trig_tables(40, 2 * H)
    rng = np.random.default_rng(7)
    x = rng.normal(size=n) * np.r_[2e-5, np.repeat(2e-4 / np.arange(1, H + 1) ** 2, 2)]
    w = 2.0 * np.pi * 290.0
    U = 0.1
    J = np.empty((n, n))
    dw = np.empty(n)
    r0 = np.empty(n)
    hb_kernels.hb_eval(x, w, U, p, H, ct, st_, r0, J, dw, *(np.empty(2 * H + 1) for _ in range(4)))
    Jfd = np.empty((n, n))
    h = 1e-9
    for j in range(n):
        rp, rm = np.empty(n), np.empty(n)
        xp, xm = x.copy(), x.copy()
        xp[j] += h
        xm[j] -= h
        hb_kernels.hb_residual(xp, w, U, p, H, ct, st_, rp)
        hb_kernels.hb_residual(xm, w, U, p, H, ct, st_, rm)
        Jfd[:, j] = (rp - rm) / (2 * h)
    assert np.max(np.abs(J - Jfd)) <= 1e-5 * np.max(np.abs(J))
    rp, rm = np.empty(n), np.empty(n)
    hb_kernels.hb_residual(x, w * (1 + 1e-7), U, p, H, ct, st_, rp)
    hb_kernels.hb_residual(x, w * (1 - 1e-7), U, p, H, ct, st_, rm)
    assert np.max(np.abs(dw - (rp - rm) / (2e-7 * w))) <= 1e-5 * np.max(np.abs(dw))


def test_paper_table_model_matches_time_domain_engine():
    """Paper prototype with k_em(z) from the emfield table (+ k2): HB against the time-domain
    sweep engine (resonator.steady, RK4 512 steps/period, tight tolerance) — amplitudes, phases
    and harmonics in the shared convention, both directions."""
    from emfield import load_device
    from resonator import steady

    model = Model.from_device(load_device(None), coupling="table", cubic_stiffness_N_per_m3=KNL_N_PER_M3,
                              quadratic_stiffness_N_per_m2=1e4)
    f = np.linspace(285.0, 315.0, 13)
    td = steady.sweep(model, f, [0.06], "both", steps_per_period=512, tol=1e-9, harmonics=5,
                      parallel=False)
    r = hb.sweep_packed(model.pack(), 0.06 * math.sqrt(2.0), f, "both", harmonics=7)
    assert td.status == "ok" and r.status == "ok"
    up = r.sweep == "up"
    for d, sel in ((0, up), (1, ~up)):
        order = slice(None) if d == 0 else slice(None, None, -1)
        a_hb = r.amplitude_m[sel][order]
        assert np.max(np.abs(a_hb / td.amplitude_m[0, d] - 1.0)) <= 1e-5
        assert np.max(np.abs(r.phase_rad[sel][order] - td.phase_rad[0, d])) <= 1e-5
        assert np.max(np.abs(r.offset_m[sel][order] - td.offset_m[0, d])) <= 1e-5 * a_hb.max()
        dh = r.harmonic_amplitude_m[sel][order][:, :3] - td.harmonic_amplitude_m[0, d][:, :3]
        assert np.max(np.abs(dh)) <= 1e-5 * a_hb.max()
        dph = np.angle(np.exp(1j * (r.harmonic_phase_rad[sel][order][:, :3]
                                    - td.harmonic_phase_rad[0, d][:, :3])))
        assert np.max(np.abs(dph)) <= 1e-5
    # hysteresis in the window: the two directions differ somewhere
    assert np.max(np.abs(td.amplitude_m[0, 0] / td.amplitude_m[0, 1] - 1.0)) > 0.2


@pytest.mark.parametrize("vs", [1e-4, 3e-3])
def test_friction_exact_means_match_fine_sampling(vs):
    """The crossing-based friction integration equals brute-force AFT on 2^18 samples, and the
    residual no longer depends on the grid (no aliasing of the near-step)."""
    model = _model(0.004, coulomb_force_N=2e-5, coulomb_smoothing_m_per_s=vs, **DUFF)
    p = model.pack()
    H = 5
    n = 2 * H + 1
    x = np.array([1e-6, 1.2e-4, -1.5e-4, 3e-6, -2e-6, 4e-6, 1e-6, 0, 5e-7, -3e-7, 2e-7])
    w = 2.0 * np.pi * 290.0
    fine = np.empty(n)
    ct, st_ = hb_trig_tables(2 ** 18, 2 * H)
    hb_kernels.hb_residual_sampled(x, w, 0.1, p, H, ct, st_, fine)
    # v_s/v_τ: 4e-4 and 1e-2 → second-order tanh correction leaves O(ratio⁴) relative error
    tol = (1e-10 if vs == 1e-4 else 1e-6) * 2e-5
    for N in (32, 64, 200):
        ct, st_ = hb_trig_tables(N, 2 * H)
        r = np.empty(n)
        hb_kernels.hb_residual(x, w, 0.1, p, H, ct, st_, r)
        assert np.max(np.abs(r - fine)) <= tol, (N, np.max(np.abs(r - fine)))


def test_repeated_and_unsorted_frequencies():
    """Repeated frequencies are solved again on the same branch; rows come back in sweep order."""
    model = _model(0.004, **DUFF)
    f = np.array([300.0, 250.0, 300.0, 320.0, 280.0, 250.0])
    r = hb.sweep_packed(model.pack(), I_PK_80MA, f, "up")
    assert r.status == "ok"
    assert list(r.frequency_Hz) == sorted(f)
    assert r.amplitude_m[0] == pytest.approx(r.amplitude_m[1], rel=1e-9)
    assert r.amplitude_m[3] == pytest.approx(r.amplitude_m[4], rel=1e-9)
    d = hb.sweep_packed(model.pack(), I_PK_80MA, f, "down")
    assert list(d.frequency_Hz) == sorted(f, reverse=True)


def test_period_doubling_detected_by_both_stability_tests():
    """Asymmetric softening spring (k2 < 0) near escape: the T-periodic branch loses stability by
    period doubling (multiplier through −1). The half-harmonic determinant of the sweep kernel and
    Hill's exponents flag the same points; the time-domain motion started there is not T-periodic."""
    model = _model(0.004, quadratic_stiffness_N_per_m2=-3e4)
    p = model.pack()
    U = 0.2
    r = hb.harmonic_balance(model, U, 350.0, 120.0, harmonics=7)
    assert r.status == "ok"
    H = r.harmonics
    n = 2 * H + 1
    ct, st_ = hb_trig_tables(r.samples, 2 * H)
    Sc, Ss, Dc, Ds = (np.empty(2 * H + 1) for _ in range(4))
    pd = []
    for i in range(r.frequency_Hz.shape[0]):
        w = 2.0 * np.pi * r.frequency_Hz[i]
        hb_kernels.hb_eval(r.coefficients_m[i], w, U, p, H, ct, st_, np.empty(n), np.empty((n, n)), np.empty(n),
                   Sc, Ss, Dc, Ds)
        s_full, s_half = hb_kernels.hb_stability_signs(H, w, M_KG, Sc, Ss, Dc, Ds)
        assert (s_full > 0 and s_half > 0) == bool(r.stable[i])
        if s_half < 0 < s_full:
            pd.append(i)
    assert len(pd) > 10
    i = pd[len(pd) // 2]
    w = 2.0 * np.pi * r.frequency_Hz[i]
    lam = hb._hill_exponents(r.coefficients_m[i], w, U, p, H, ct, st_)
    unstable = lam[np.argmax(lam.real)]
    assert unstable.real > 0.0 and abs(abs(unstable.imag) - 0.5 * w) < 1e-6 * w   # multiplier < −1
    x = r.coefficients_m[i]
    q = _q(model, U, w)
    z0 = x[0] + x[1::2].sum()
    v0 = w * sum(k * x[2 * k] for k in range(1, H + 1))
    z, v, zs_a = _ref_periods(z0 * (1 + 1e-4), v0, q, 512, 300)
    z, v, zs_b = _ref_periods(z, v, q, 512, 1)
    periodic = np.all(np.isfinite(zs_b)) and np.max(np.abs(zs_b - zs_a)) < 1e-3 * r.amplitude_m[i]
    assert not periodic
