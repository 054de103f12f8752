"""Tests of resonator.diagnosis.timeseries and resonator.diagnosis.timeseries._kernels (time-series identification).

References are independent of the code under test: scipy solve_ivp at tight tolerance on the
continuous-time ODE (with the input given as an analytic function or as its exact piecewise form),
the closed-form free decay of a damped oscillator, and superposition for the linear model.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from emfield.errors import InputError
from resonator import layout
from resonator.diagnosis.timeseries import _kernels as ts_kernels
from resonator.diagnosis.timeseries import (
    TimeSeriesDiagnosis, TimeSeriesFit, diagnose_timeseries, fit_timeseries, simulate_timeseries,
    timeseries_discrepancies,
)

M_KG, F0_HZ, ZETA = 1e-3, 50.0, 0.02
K_N_PER_M = M_KG * (2 * math.pi * F0_HZ) ** 2
R_N_S_PER_M = 2 * ZETA * 2 * math.pi * F0_HZ * M_KG
A_M = 1e-3                # displacement scale of the synthetic records
FS_HZ = 1000.0


def _p(m=M_KG, k=K_N_PER_M, r=R_N_S_PER_M, knl=0.0, k2=0.0, c2=0.0, fc=0.0, vs=1e-3, g=1.0):
    p = np.zeros(layout.P_FIXED_SIZE)
    p[layout.P_MASS], p[layout.P_K], p[layout.P_DAMP] = m, k, r
    p[layout.P_KNL], p[layout.P_K2], p[layout.P_C2], p[layout.P_FC], p[layout.P_VSMOOTH] = knl, k2, c2, fc, vs
    p[layout.P_KEM0] = g
    return p


def _q(p, f0=0.0, z0=0.0, v0=0.0):
    return np.concatenate([p, [f0, z0, v0]])


def _force(p, z, v):
    return (p[layout.P_K] * z + p[layout.P_KNL] * z ** 3 + p[layout.P_K2] * z ** 2 + p[layout.P_DAMP] * v
            + p[layout.P_C2] * v * abs(v) + (p[layout.P_FC] * math.tanh(v / p[layout.P_VSMOOTH]) if p[layout.P_FC] else 0.0))


def _multisine(seed, t_end, force_N=2e-2, n_lines=24, f_lo=15.0, f_hi=100.0):
    """Random-phase multisine force with a linear amplitude ramp 0.25 → 1 (continuous in t)."""
    rng = np.random.default_rng(seed)
    f = np.linspace(f_lo, f_hi, n_lines)
    ph = rng.uniform(0.0, 2.0 * np.pi, n_lines)
    a = force_N / math.sqrt(n_lines)

    def F(t):
        t = np.atleast_1d(t)
        ramp = 0.25 + 0.75 * np.clip(t / t_end, 0.0, 1.0)
        return ramp * a * np.sum(np.sin(2 * np.pi * f[:, None] * t[None, :] + ph[:, None]), axis=0)
    return F


def _record(seed=0, T=4.0, noise=0.01, z0=0.0, v0=0.0, **terms):
    """Measured record from solve_ivp (DOP853, rtol 1e-9) of the full model, with white noise."""
    p = _p(**terms)
    F = _multisine(seed, T)

    def rhs(t, s):
        return [s[1], (F(t)[0] - _force(p, s[0], s[1])) / p[layout.P_MASS]]
    t = np.arange(int(T * FS_HZ)) / FS_HZ
    sol = solve_ivp(rhs, (0.0, t[-1]), [z0, v0], t_eval=t, rtol=1e-8, atol=1e-13, method="DOP853")
    z = sol.y[0]
    rng = np.random.default_rng(seed + 1000)
    return t, F(t), z + noise * np.std(z) * rng.standard_normal(z.size), z


# --- kernels ------------------------------------------------------------------------------------
def test_free_decay_matches_closed_form():
    n, dt = 400, 1.0 / FS_HZ
    u3 = np.zeros(((n - 1) * 8, 3))
    out = np.empty(n)
    z0, v0 = 1e-3, 0.0
    st_ = ts_kernels.simulate_sampled(u3, _q(_p(), z0=z0, v0=v0), layout.P_FIXED_SIZE, 8, dt, 1.0, out)
    assert st_ == ts_kernels.STATUS_OK
    w0 = 2 * math.pi * F0_HZ
    wd = w0 * math.sqrt(1 - ZETA ** 2)
    t = np.arange(n) * dt
    ref = np.exp(-ZETA * w0 * t) * (z0 * np.cos(wd * t) + (ZETA * w0 * z0 + v0) / wd * np.sin(wd * t))
    assert np.max(np.abs(out - ref)) < 1e-6 * z0


@pytest.mark.parametrize("mode", [ts_kernels.INTERP_LINEAR, ts_kernels.INTERP_ZOH])
def test_sampled_drive_matches_solve_ivp(mode):
    """Duffing + quadratic damping driven by random samples held (ZOH) or ramped (linear)."""
    rng = np.random.default_rng(3)
    n, dt, n_sub = 200, 1.0 / FS_HZ, 8
    u = 2e-2 * rng.standard_normal(n)
    p = _p(knl=2e7, c2=0.05)
    out = np.empty(n)
    u3 = ts_kernels.input_on_substeps(u, n_sub, mode, 0.0)
    ts_kernels.simulate_sampled(u3, _q(p, f0=1e-3), layout.P_FIXED_SIZE, n_sub, dt, 1.0, out)
    state = [0.0, 0.0]
    ref = [0.0]
    for k in range(n - 1):  # exact piecewise input, interval by interval
        if mode == ts_kernels.INTERP_ZOH:
            def uf(t, k=k):
                return u[k]
        else:
            def uf(t, k=k):
                return u[k] + (t - k * dt) / dt * (u[k + 1] - u[k])

        def rhs(t, s, uf=uf):
            return [s[1], (uf(t) + 1e-3 - _force(p, s[0], s[1])) / p[layout.P_MASS]]
        sol = solve_ivp(rhs, (k * dt, (k + 1) * dt), state, rtol=1e-11, atol=1e-15, method="DOP853")
        state = sol.y[:, -1]
        ref.append(state[0])
    ref = np.array(ref)
    assert np.max(np.abs(out - ref)) < 1e-4 * np.max(np.abs(ref))


def test_band_limited_reconstruction_of_a_sine():
    from resonator.diagnosis.timeseries._fit import _band_limited_u3
    n, n_sub, f = 2000, 3, 0.137  # cycles per sample, well below Nyquist
    u = np.sin(2 * np.pi * f * np.arange(n))
    u3 = _band_limited_u3(u, n_sub, 0.25)
    j = np.arange(u3.shape[0])
    t_mid = (j + 0.5) / n_sub - 0.25
    interior = slice(200 * n_sub, (n - 200) * n_sub)
    err = np.abs(u3[interior, 1] - np.sin(2 * np.pi * f * t_mid[interior]))
    assert np.max(err) < 1e-3
    np.testing.assert_allclose(u3[1:, 0], u3[:-1, 2])  # shared sub-step ends


def test_divergence_is_reported_and_finite():
    n = 300
    u = np.full(n, 1e3)
    out = np.empty(n)
    u3 = ts_kernels.input_on_substeps(u, 2, ts_kernels.INTERP_ZOH, 0.0)
    st_ = ts_kernels.simulate_sampled(u3, _q(_p(k=-1e4)), layout.P_FIXED_SIZE, 2, 1e-3, 1.0, out)
    assert st_ == ts_kernels.STATUS_DIVERGED
    assert np.all(np.isfinite(out))


@settings(max_examples=25, deadline=None, derandomize=True)
@given(a=st.floats(-3, 3), b=st.floats(-3, 3), mode=st.sampled_from([0, 1, 2]))
def test_linear_model_superposition(a, b, mode):
    rng = np.random.default_rng(11)
    n, n_sub, dt = 300, 2, 1.0 / FS_HZ
    u1, u2 = rng.standard_normal(n), rng.standard_normal(n)
    q = _q(_p())

    def sim(u):
        out = np.empty(n)
        ts_kernels.simulate_sampled(ts_kernels.input_on_substeps(u, n_sub, mode, 0.3), q, layout.P_FIXED_SIZE, n_sub, dt,
                            1e9, out)
        return out
    lhs = sim(a * u1 + b * u2)
    rhs = a * sim(u1) + b * sim(u2)
    scale = (abs(a) + abs(b) + 1e-12) * max(np.max(np.abs(sim(u1))), np.max(np.abs(sim(u2))))
    assert np.max(np.abs(lhs - rhs)) <= 1e-10 * scale


# --- fit and simulate ---------------------------------------------------------------------------
@pytest.mark.slow
def test_fit_recovers_duffing_parameters():
    knl = 0.2 * K_N_PER_M / A_M ** 2
    t, u, y, z = _record(knl=knl, z0=2e-4, v0=0.0)
    fit = fit_timeseries(t, u, y, effects=("cubic_stiffness",))
    assert isinstance(fit, TimeSeriesFit) and fit.status == "ok", fit.message
    assert fit.labels == ("cubic_stiffness:hardening",)
    for name, true, tol in [("mass_kg", M_KG, 0.01), ("stiffness_N_per_m", K_N_PER_M, 0.01),
                            ("damping_N_s_per_m", R_N_S_PER_M, 0.03),
                            ("cubic_stiffness_N_per_m3", knl, 0.02)]:
        assert abs(fit.params[name] / true - 1) < tol, (name, fit.params[name], true)
        assert fit.uncertainty[name] > 0
    noise = 0.01 * np.std(z)
    assert fit.rms_error_m < 1.2 * noise
    assert abs(fit.initial_state[0] - 2e-4) < 5 * noise


@pytest.mark.slow
def test_simulate_estimates_the_state_from_the_first_samples():
    t, u, y, z = _record(knl=0.1 * K_N_PER_M / A_M ** 2, T=2.0)
    fit = fit_timeseries(t, u, y, effects=("cubic_stiffness",))
    t2, u2, y2, z2 = _record(seed=5, knl=0.1 * K_N_PER_M / A_M ** 2, T=1.0, z0=5e-4, v0=0.1)
    sim = simulate_timeseries(fit, t2, u2, measured_m=y2, n_initial=50)
    assert sim.status == "ok"
    assert abs(sim.initial_state[0] - 5e-4) < 0.03 * 5e-4
    assert abs(sim.initial_state[1] - 0.1) < 0.05 * 0.1
    assert sim.rms_error_m < 1.5 * 0.01 * np.std(z2)
    at_rest = simulate_timeseries(fit, t2, u2, initial_state=(0.0, 0.0))
    assert at_rest.rms_error_m is None and at_rest.displacement_m[0] == 0.0


# --- diagnosis: hidden effects --------------------------------------------------------------------
V_AMP = 2 * math.pi * F0_HZ * A_M
_CASES = [
    ("none", {}, ()),
    ("hardening", {"knl": 0.2 * K_N_PER_M / A_M ** 2}, ("cubic_stiffness:hardening",)),
    ("softening", {"knl": -0.1 * K_N_PER_M / A_M ** 2}, ("cubic_stiffness:softening",)),
    ("quadratic_stiffness", {"k2": 0.2 * K_N_PER_M / A_M}, ("quadratic_stiffness",)),
    ("quadratic_damping", {"c2": 2 * R_N_S_PER_M / V_AMP}, ("quadratic_damping",)),
    ("coulomb_friction", {"fc": 0.05 * K_N_PER_M * A_M, "vs": 3e-3}, ("coulomb_friction",)),
    ("weak_cubic_below_noise", {"knl": 0.0007 * K_N_PER_M / A_M ** 2}, ()),
    ("pair_hardening_quadratic_damping",
     {"knl": 0.15 * K_N_PER_M / A_M ** 2, "c2": 1.5 * R_N_S_PER_M / V_AMP},
     ("cubic_stiffness:hardening", "quadratic_damping")),
]
# the dearest cases (1.6-5 s each) run with -m slow; the fast selection keeps one of each kind of answer
# (an effect found, nothing claimed below the noise)
_SLOW_CASES = {"none", "softening", "quadratic_stiffness", "quadratic_damping", "coulomb_friction",
               "pair_hardening_quadratic_damping"}


@pytest.mark.parametrize("name,terms,expected",
                         [pytest.param(*c, marks=pytest.mark.slow) if c[0] in _SLOW_CASES else c for c in _CASES],
                         ids=[c[0] for c in _CASES])
def test_diagnosis_finds_the_hidden_effect(name, terms, expected):
    t, u, y, z = _record(seed=7, T=3.0, **terms)
    d = diagnose_timeseries(t, u, y, "force")
    assert isinstance(d, TimeSeriesDiagnosis)
    assert d.selected == expected, d.cause
    if expected:
        assert d.gain > 3.0 and d.selected_fit is not None
        assert d.selected_fit.labels == expected
        assert d.cause.startswith(("hardening", "softening", "asymmetric", "quadratic", "Coulomb"))
        assert d.status == "ok", d.message
    else:
        assert d.gain == 1.0 and d.selected_fit is None
    for f in d.discrepancies:
        assert set(f) == {"feature", "value", "unit", "significant", "text"}
        assert math.isfinite(f["value"])


@pytest.mark.slow
def test_discrepancy_features_name_the_backbone():
    t, u, y, z = _record(knl=0.2 * K_N_PER_M / A_M ** 2)
    fit = fit_timeseries(t, u, y)
    feats = {f["feature"]: f for f in timeseries_discrepancies(fit, t, u, y, noise_rms_m=0.01 * np.std(z))}
    k = feats["timeseries_stiffness_vs_amplitude"]
    assert k["significant"] and k["value"] > 0.05 and "rises" in k["text"]
    assert feats["timeseries_error_vs_noise"]["significant"]
    t, u, y, z = _record(k2=0.2 * K_N_PER_M / A_M)
    fit = fit_timeseries(t, u, y)
    feats = {f["feature"]: f for f in timeseries_discrepancies(fit, t, u, y, noise_rms_m=0.01 * np.std(z))}
    assert feats["timeseries_dc_offset_vs_amplitude"]["significant"]


@pytest.mark.slow
def test_single_tone_harmonics():
    t = np.arange(3000) / FS_HZ
    u = 2e-2 * np.sin(2 * np.pi * 40.0 * t) + 4e-4 * np.sin(2 * np.pi * 90.0 * t)
    p = _p(knl=0.3 * K_N_PER_M / A_M ** 2)

    def rhs(tt, s):
        uu = 2e-2 * np.sin(2 * np.pi * 40.0 * tt) + 4e-4 * np.sin(2 * np.pi * 90.0 * tt)
        return [s[1], (uu - _force(p, s[0], s[1])) / M_KG]
    y = solve_ivp(rhs, (0, t[-1]), [0, 0], t_eval=t, rtol=1e-10, atol=1e-15, method="DOP853").y[0]
    fit = fit_timeseries(t, u, y, initial=None, substeps=4)
    feats = {f["feature"]: f for f in timeseries_discrepancies(fit, t, u, y, noise_rms_m=1e-9)}
    assert feats["timeseries_residual_harmonic_3"]["significant"]


# --- input errors -------------------------------------------------------------------------------
def test_input_errors():
    t = np.arange(200) / FS_HZ
    u = np.sin(2 * np.pi * 30 * t) + np.sin(2 * np.pi * 70 * t) + np.sin(2 * np.pi * 110 * t)
    y = 1e-3 * u
    with pytest.raises(InputError, match="uniform"):
        fit_timeseries(np.r_[t[:100], t[100:] + 0.3e-3], u, y)
    with pytest.raises(InputError, match="not increasing"):
        fit_timeseries(t[::-1], u, y)
    with pytest.raises(InputError, match="sample 5"):
        fit_timeseries(t, np.where(np.arange(200) == 5, np.nan, u), y)
    with pytest.raises(InputError, match="expected 200 samples"):
        fit_timeseries(t, u[:-1], y)
    with pytest.raises(InputError, match="unknown effect"):
        fit_timeseries(t, u, y, effects=("cubic",))
    with pytest.raises(InputError, match="coupling_variation"):
        fit_timeseries(t, u, y, effects=("coupling_variation",))
    with pytest.raises(InputError, match="constant"):
        fit_timeseries(t, np.ones(200), y)
    with pytest.raises(InputError, match="drive_kind"):
        fit_timeseries(t, u, y, drive_kind="voltage")
    with pytest.raises(InputError, match="at least"):
        fit_timeseries(t[:10], u[:10], y[:10])
    with pytest.raises(InputError, match="fewer than 3 frequencies"):
        # a steady single tone and its steady response: neither the spectrum nor the free motion
        # (the ARX start) separates m, k and R
        fit_timeseries(t, np.sin(2 * np.pi * 50 * t), 1e-3 * np.sin(2 * np.pi * 50 * t - 0.3))
    with pytest.raises(InputError, match="candidates"):
        diagnose_timeseries(t, u, y, candidates=[()])


# --- current drive with a k_em table, base acceleration --------------------------------------------
def _gauss_table(kem0=0.5, width_m=3e-3, half_range_m=5e-3, n=1001):
    from emfield.table import KemTable
    s = np.linspace(-half_range_m, half_range_m, n)
    kem = kem0 * np.exp(-(s / width_m) ** 2)
    dkem = -2.0 * s / width_m ** 2 * kem
    return KemTable(z_m=s, kem_N_per_A=kem, dkem_dz_N_per_A_m=dkem, flux_Wb=np.zeros(n))


def _current_record(table, rest_m, seed=2, T=3.0, noise=0.01, knl=0.0):
    from emfield.interp_kernels import kem_interp
    z0, dz = float(table.z_m[0]), float(table.z_m[1] - table.z_m[0])
    F = _multisine(seed, T, force_N=4e-2)  # current in A
    p = _p(knl=knl)

    def rhs(t, s):
        g = kem_interp(rest_m + s[0], z0, dz, table.kem_N_per_A, table.dkem_dz_N_per_A_m)
        return [s[1], (g * F(t)[0] - _force(p, s[0], s[1])) / M_KG]
    t = np.arange(int(T * FS_HZ)) / FS_HZ
    z = solve_ivp(rhs, (0, t[-1]), [0, 0], t_eval=t, rtol=1e-9, atol=1e-14, method="DOP853").y[0]
    rng = np.random.default_rng(seed + 1)
    return t, F(t), z + noise * np.std(z) * rng.standard_normal(z.size)


@pytest.mark.slow
def test_current_drive_finds_coupling_variation():
    from resonator.model import Model
    tab = _gauss_table()
    t, i_A, y = _current_record(tab, rest_m=1e-3)
    dev = Model(mass_kg=M_KG, stiffness_N_per_m=0.9 * K_N_PER_M, damping_N_s_per_m=R_N_S_PER_M,
                coupling="table", table=tab, rest_offset_m=0.7e-3)
    d = diagnose_timeseries(t, i_A, y, "current", initial=dev,
                            candidates=[("cubic_stiffness",), ("quadratic_stiffness",),
                                        ("coupling_variation",)])
    assert d.selected == ("coupling_variation",), d.cause
    assert abs(d.selected_fit.params["rest_offset_m"] - 1e-3) < 0.05e-3
    assert abs(d.selected_fit.params["coupling_scale"] - 1.0) < 0.03
    assert d.selected_fit.params["mass_kg"] == M_KG  # held: not identifiable with current drive


@pytest.mark.slow
def test_base_acceleration_fit():
    from resonator.model import Model
    knl = 0.15 * K_N_PER_M / A_M ** 2
    F = _multisine(4, 2.0, force_N=2e-2 / M_KG)  # base acceleration, m/s²
    p = _p(knl=knl)

    def rhs(t, s):  # the position relative to the base: m·x'' + internal force = −m·a_base
        return [s[1], (-M_KG * F(t)[0] - _force(p, s[0], s[1])) / M_KG]
    t = np.arange(2000) / FS_HZ
    y = solve_ivp(rhs, (0, t[-1]), [0, 0], t_eval=t, rtol=1e-10, atol=1e-15, method="DOP853").y[0]
    dev = Model(mass_kg=M_KG, stiffness_N_per_m=K_N_PER_M, damping_N_s_per_m=R_N_S_PER_M)
    fit = fit_timeseries(t, F(t), y, effects=("cubic_stiffness",), initial=dev,
                         drive_kind="base_acceleration")
    assert fit.status == "ok", fit.message
    assert abs(fit.params["cubic_stiffness_N_per_m3"] / knl - 1) < 1e-3
    assert abs(fit.params["stiffness_N_per_m"] / K_N_PER_M - 1) < 1e-4
    assert fit.params["base_gain_kg"] == M_KG


@pytest.mark.slow
def test_diagnosis_json_dict_is_plain():
    import json
    t, u, y, z = _record(seed=9, T=2.0, knl=0.2 * K_N_PER_M / A_M ** 2)
    d = diagnose_timeseries(t, u, y, "force", candidates=[("cubic_stiffness",), ("quadratic_damping",)],
                            input_interpolation="band_limited")
    j = json.loads(d.to_json())
    assert j == d.to_dict()
    assert j["selected"] == ["cubic_stiffness:hardening"]
    assert j["gain"] == pytest.approx(d.gain)
    assert {c["effects"][0] for c in j["candidates"]} == {"cubic_stiffness", "quadratic_damping"}
    assert j["baseline"]["heldout_rms_error_m"] > j["selected_fit"]["heldout_rms_error_m"]


def test_noise_floor_of_white_noise():
    from resonator.diagnosis.timeseries._fit import _noise_floor
    rng = np.random.default_rng(21)
    t = np.arange(20000) / FS_HZ
    y = 1e-3 * np.sin(2 * np.pi * 40.0 * t) + 2e-6 * rng.standard_normal(t.size)
    assert _noise_floor(y, 1 / FS_HZ, 60.0) == pytest.approx(2e-6, rel=0.05)
    assert _noise_floor(y, 1 / FS_HZ, 450.0) is None  # no room above the band


@pytest.mark.slow
def test_dropouts_are_filled_and_reported():
    t, u, y, z = _record(seed=3, T=2.0, knl=0.2 * K_N_PER_M / A_M ** 2)
    keep = np.ones(t.size, dtype=bool)
    keep[[100, 101, 900, 1500]] = False  # left out by the reader (dropouts)
    full = fit_timeseries(t, u, y, effects=("cubic_stiffness",))
    gap = fit_timeseries(t[keep], u[keep], y[keep], effects=("cubic_stiffness",))
    assert re.search(r"4 of \d+ samples \(0\.\d%\) are missing in 3 gap\(s\)", gap.message), gap.message
    assert gap.simulated_m.shape == t.shape
    assert abs(gap.params["cubic_stiffness_N_per_m3"] / full.params["cubic_stiffness_N_per_m3"] - 1) < 0.01
    with pytest.raises(InputError, match="uniform"):
        fit_timeseries(np.r_[t[:100], t[100:] + 0.5e-3], u, y)
