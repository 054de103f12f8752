"""The stable response branches that sweeps are scored on (``_branch_kernels``), checked against the
closed-form first-harmonic Duffing response, and the model-free rules that decide the family."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from resonator import layout as K
from resonator.diagnosis.sweeps import _branch_kernels as BK
from resonator.diagnosis.sweeps import _features as F
from resonator.diagnosis import diagnose as D

M, F0, Q = 6.78e-6, 267.0, 300.0
KLIN = M * (2 * math.pi * F0) ** 2
C = math.sqrt(KLIN * M) / Q
NV = 160


def _p(kappa=2e7, k2=0.0, c2=0.0):
    p = np.zeros(K.P_FIXED_SIZE)
    p[K.P_MASS], p[K.P_K], p[K.P_DAMP], p[K.P_KNL], p[K.P_K2], p[K.P_C2] = M, KLIN, C, KLIN * kappa, k2, c2
    p[K.P_KEM0] = 1.0
    p[K.P_VSMOOTH] = 1e-3
    return p


def _curve(p, force, a_lo=1e-7):
    n = 2 * NV + 1
    lw, la, z0, ph = (np.zeros(n) for _ in range(4))
    ok, stable = np.zeros(n, np.bool_), np.zeros(n, np.bool_)
    count = BK.response_curve(p, force, a_lo, NV, lw, la, z0, ph, ok, stable)
    return count, lw, la, z0, ph, ok, stable


def _duffing_roots(p, force, w):
    """Amplitudes of every first-harmonic steady state at ω: the real positive roots of the cubic in
    x = A² of ((k − mω² + ¾k_nl x)² + (cω)²)·x = F² (independent closed form)."""
    k, knl, m, c = p[K.P_K], p[K.P_KNL], p[K.P_MASS], p[K.P_DAMP]
    d = k - m * w * w
    b = 0.75 * knl
    coeffs = [b * b, 2 * b * d, d * d + (c * w) ** 2, -force * force]
    r = np.roots(coeffs)
    x = np.sort(r[(np.abs(r.imag) < 1e-9 * np.abs(r.real)) & (r.real > 0)].real)
    return np.sqrt(x)


def _score(p, force, f_Hz, a, sig_f=1e-3, sig_a=1e-2):
    count, lw, la, z0, ph, ok, stable = _curve(p, force)
    x_lw, x_la = np.log(2 * math.pi * np.atleast_1d(f_Hz)), np.log(np.atleast_1d(a))
    out = [np.zeros(x_lw.size) for _ in range(5)]
    BK.nearest_stable(lw, la, z0, ph, ok, stable, count, x_lw, x_la, sig_f, sig_a, *out)
    return out


def test_curve_vertices_satisfy_the_closed_form_duffing_response():
    """Every valid vertex (ω, A) solves the Duffing first-harmonic equation to 1e-9 of F²."""
    p, force = _p(), KLIN * 2e-5
    count, lw, la, _, _, ok, _ = _curve(p, force)
    assert count == 2 * NV + 1 and ok.sum() > NV
    w, a = np.exp(lw[ok]), np.exp(la[ok])
    g = ((KLIN + 0.75 * p[K.P_KNL] * a * a - M * w * w) * a) ** 2 + (C * w * a) ** 2
    assert np.max(np.abs(g / force ** 2 - 1.0)) < 1e-9


def test_both_stable_branches_score_zero_and_the_middle_one_does_not():
    """Inside the hysteresis band the cubic in A² has three roots: the largest and the smallest are
    stable states (distance ~0 whichever sweep measured them), the middle one is not on a stable
    branch."""
    p, force = _p(), KLIN * 2e-5
    w_band = None
    for f in np.linspace(F0, 2 * F0, 400):
        roots = _duffing_roots(p, force, 2 * math.pi * f)
        if roots.size == 3 and roots[2] / roots[0] > 5:
            w_band, three = f, roots
            break
    assert w_band is not None
    d, near_la, _, _, vla = _score(p, force, np.full(3, w_band), three)
    assert abs(d[0]) < 0.1 and abs(d[2]) < 0.1      # the chord of the traced curve: a tenth of the noise
    assert abs(d[1]) > 5.0
    # the prediction at the point's own frequency is the stable state nearest in amplitude
    assert np.exp(vla[2]) == pytest.approx(three[2], rel=1e-3)
    assert np.exp(vla[0]) == pytest.approx(three[0], rel=1e-3)


def test_a_point_beyond_the_fold_is_scored_by_the_frequency_to_the_fold():
    """A point on the extension of the resonant branch past the model's fold: its distance is the
    frequency gap to the fold in σ_f, far below the drop to the lower branch in σ_a."""
    p, force = _p(), KLIN * 2e-5
    count, lw, la, _, _, ok, stable = _curve(p, force)
    top = int(np.argmax(np.where(ok, la, -np.inf)))
    f_top, a_top = math.exp(lw[top]) / (2 * math.pi), math.exp(la[top])
    sig_f = 1e-3
    d, *_ = _score(p, force, f_top * (1 + 3 * sig_f), a_top, sig_f=sig_f)
    lower = _duffing_roots(p, force, 2 * math.pi * f_top * (1 + 3 * sig_f))[0]
    assert abs(d[0]) < 4.0
    assert abs(math.log(a_top / lower)) / 1e-2 > 100


def test_phase_and_offset_follow_the_harmonic_balance_convention():
    """z = A cos(ωt + φ): far below resonance φ → 0, far above → −π; a symmetric spring has no offset."""
    p, force = _p(kappa=0.0), KLIN * 1e-6
    d, _, z0, ph, _ = _score(p, force, np.array([0.3 * F0, 3 * F0]),
                             np.array([1e-6 / (1 - 0.09), 1e-6 / 8.0]))
    assert abs(ph[0]) < 0.01 and abs(ph[1] + math.pi) < 0.01
    assert np.all(z0 == 0.0)


@settings(max_examples=25)
@given(kappa=st.floats(-4e6, 4e7), level=st.floats(2e-6, 4e-5))
def test_curve_top_is_the_damping_limited_peak(kappa, level):
    """The largest amplitude of the curve is where the quadrature balances the drive on the
    backbone: c·ω_b·A = F (linear damping), for hardening and softening springs alike."""
    p, force = _p(kappa=kappa), KLIN * level
    count, lw, la, _, _, ok, _ = _curve(p, force)
    if count == 0:
        return
    top = int(np.argmax(np.where(ok, la, -np.inf)))
    a, w = math.exp(la[top]), math.exp(lw[top])
    if KLIN + 0.75 * p[K.P_KNL] * a * a <= 0:
        return
    wb = math.sqrt((KLIN + 0.75 * p[K.P_KNL] * a * a) / M)
    assert w == pytest.approx(wb, rel=1e-6)
    if kappa >= 0:
        assert C * wb * a == pytest.approx(force, rel=1e-6)


def test_model_free_backbone_decides_the_sign():
    """Peaks moving up with amplitude: hardening, decisive at many σ; moving down: softening; a flat
    set within the grid: flat (no decision)."""
    f = np.linspace(90.0, 110.0, 201)

    def level(fpk, apk):
        return ("L", f, apk / (1.0 + ((f - fpk) / 0.5) ** 2))

    hard = F.model_free_backbone([level(100.0, 1.0), level(102.0, 2.0), level(106.0, 3.0)])
    soft = F.model_free_backbone([level(100.0, 1.0), level(98.0, 2.0), level(95.0, 3.0)])
    flat = F.model_free_backbone([level(100.0, 1.0), level(100.0, 2.0), level(100.0, 3.0)])
    assert hard["direction"] == "hardening" and hard["decisive"] and hard["sigma"] > 10
    assert soft["direction"] == "softening" and soft["decisive"]
    assert flat["direction"] == "flat" and not flat["decisive"]
    assert F.model_free_backbone([level(100.0, 1.0)]) is None


def test_a_fit_against_a_decisive_backbone_has_failed():
    hard = {"direction": "hardening", "decisive": True}
    weak = {"direction": "hardening", "decisive": False}
    assert D._contradicts(hard, -0.01)
    assert not D._contradicts(hard, 0.01)
    assert not D._contradicts(hard, 0.0)          # a damping effect does not bend the resonance
    assert not D._contradicts(weak, -0.01)
    assert not D._contradicts(None, -0.01)
    assert D._contradicts({"direction": "softening", "decisive": True}, 0.02)


def test_backbone_shift_of_a_fit_is_the_first_harmonic_stiffness_change():
    """Hardening cubic: ¾κA²; asymmetric spring: softening, −(k2·A/k)² to leading order with the DC
    offset of the first-harmonic balance (the second harmonic, which would make it 5/6 of that, is
    outside a first-harmonic curve)."""
    class _Sp:
        names = ["x"]

        def __init__(self, p):
            self._p = p

        def pack(self, theta):
            return self._p

    a = 1e-4
    assert D._backbone_shift(_Sp(_p(kappa=2e7)), np.zeros(1), a) == pytest.approx(0.75 * 2e7 * a * a, rel=1e-9)
    k2 = 0.05 * KLIN / a
    shift = D._backbone_shift(_Sp(_p(kappa=0.0, k2=k2)), np.zeros(1), a)
    assert shift < 0
    assert shift == pytest.approx(-(k2 * a / KLIN) ** 2, rel=0.02)


def _cand(rho, chi2=100.0, effects=("x",)):
    return D.Candidate(effects, effects, {}, chi2, chi2, float(np.sum(rho)), 1.0, (1.0,), 1.0, 4,
                       heldout_rho=np.asarray(rho, float))


def test_heldout_tie_within_the_uncertainty_of_the_difference():
    rng = np.random.default_rng(3)
    a = rng.chisquare(1, 400)
    noisy = a + rng.normal(0.0, 3.0, a.size)        # differs row by row, not on average
    assert D._heldout_tie(_cand(noisy), _cand(a))
    assert not D._heldout_tie(_cand(a + 1.0), _cand(a))     # 400 worse in total: told apart


def test_drive_tail_finds_a_drive_that_is_not_proportional():
    """The measured tail per unit drive falls 20 % from the lowest to the top level while the model's
    stays: significant; when the model falls the same way, it is not."""
    f = np.linspace(80.0, 120.0, 161)
    shape = 1.0 / np.abs(1.0 - (f / 100.0) ** 2 + 0.01j)
    levels, same = [], []
    for u, scale in ((1.0, 1.0), (2.0, 0.9), (4.0, 0.8)):
        am = u * scale * shape
        levels.append((f"{u} V", u, f, am, u * shape))
        same.append((f"{u} V", u, f, am, am))
    (feat,) = F.drive_tail(levels, 0.01)
    assert feat["significant"] and feat["value"] == pytest.approx(-20.0, abs=0.5)
    (feat2,) = F.drive_tail(same, 0.01)
    assert not feat2["significant"]


def test_level_consistency_names_a_level_dependent_gain():
    per_level = [{"gain_per_mass": {"value": v, "uncertainty": 0.001, "unit": "1/kg"}} for v in (0.10, 0.095, 0.09)]
    cands = {(): _cand([1.0]), ("drive_exponent",): _cand([1.0], effects=("drive_exponent",))}
    (f,) = D._level_consistency(per_level, ["1 V", "2 V", "3 V"], cands)
    assert f["significant"] and f["chi2_per_dof"] == pytest.approx(25.0 * 2 / 2, rel=1e-9)
    assert f["candidate"] == ["drive_exponent"] and f["candidate_gain"] == pytest.approx(1.0)
    flat = [{"gain_per_mass": {"value": v, "uncertainty": 0.01, "unit": "1/kg"}} for v in (0.10, 0.101, 0.099)]
    (g,) = D._level_consistency(flat, ["1 V", "2 V", "3 V"], cands)
    assert not g["significant"]
