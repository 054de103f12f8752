"""Time series without a spring: a positioning stage (motor force in, position out) with Coulomb
friction under closed-loop PD control.

The records come from :func:`resonator.diagnosis.synthetic.make_stage_record`, which solves the
carriage exactly (piecewise exponentials, Coulomb sticking) — not the smoothed tanh friction and
RK4 of the diagnosis. The generator itself is checked against scipy's solve_ivp here.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from resonator import layout as K
from resonator.diagnosis.timeseries import _inverse as INV
from resonator.diagnosis.timeseries import _kernels as TK
from resonator.diagnosis.common import vocabulary as V
from resonator.diagnosis.timeseries._fit import _linear_closed_form
from resonator.diagnosis.synthetic import _free_mass_step, make_stage_record
from resonator.diagnosis.timeseries import diagnose_timeseries, fit_timeseries

M, C, FC = 0.5, 2.0, 1.5


def test_free_mass_step_matches_solve_ivp_and_sticks():
    """Sliding to a stop under a force below Fc: the stop time and place of solve_ivp (an event at
    v = 0), then the body stays; a force above Fc moves it again."""
    v0, force = 0.02, 0.6  # below Fc: the carriage decelerates and sticks

    def rhs(t, s):
        return [s[1], (force - C * s[1] - FC) / M]

    def stop(t, s):
        return s[1]
    stop.terminal = True
    sol = solve_ivp(rhs, (0.0, 1.0), [0.0, v0], events=stop, rtol=1e-12, atol=1e-15, method="DOP853")
    t_stop, x_stop = float(sol.t_events[0][0]), float(sol.y_events[0][0][0])
    assert t_stop == pytest.approx((M / C) * math.log(1.0 + C * v0 / (FC - force)), rel=1e-9)
    x, v = _free_mass_step(0.0, v0, force, 0.5 * t_stop, M, C, FC)
    x, v = _free_mass_step(x, v, force, 2.0 * t_stop, M, C, FC)  # passes the stop inside this step
    assert v == 0.0 and x == pytest.approx(x_stop, rel=1e-9)
    assert _free_mass_step(x, 0.0, 0.99 * FC, 1e-3, M, C, FC) == (x, 0.0)
    x2, v2 = _free_mass_step(x, 0.0, -1.2 * FC, 1e-3, M, C, FC)
    assert v2 < 0.0 and x2 < x


def test_shared_step_free_mass_with_friction_matches_solve_ivp():
    """k = 0, smoothed friction and a force offset: the shared RK4 step of the time-series kernel
    against solve_ivp of the same equation with the input held (ZOH)."""
    rng = np.random.default_rng(5)
    n, dt, n_sub, vs, f0 = 120, 1e-3, 8, 2e-3, 0.05
    u = 2.0 * rng.standard_normal(n)
    p = np.zeros(K.P_FIXED_SIZE)
    p[K.P_MASS], p[K.P_DAMP], p[K.P_FC], p[K.P_VSMOOTH], p[K.P_KEM0] = M, C, FC, vs, 1.0
    q = np.concatenate([p, [f0, 1e-3, 0.01]])
    out = np.empty(n)
    assert TK.simulate_sampled(TK.input_on_substeps(u, n_sub, TK.INTERP_ZOH, 0.0), q, K.P_FIXED_SIZE,
                               n_sub, dt, 1.0, out) == TK.STATUS_OK
    state, ref = [1e-3, 0.01], [1e-3]
    for k in range(n - 1):
        def rhs(t, s, k=k):
            return [s[1], (u[k] + f0 - C * s[1] - FC * math.tanh(s[1] / vs)) / M]
        state = solve_ivp(rhs, (k * dt, (k + 1) * dt), state, rtol=1e-11, atol=1e-15, method="DOP853").y[:, -1]
        ref.append(state[0])
    ref = np.array(ref)
    assert np.max(np.abs(out - ref)) < 1e-5 * np.ptp(ref)


def test_closed_form_start_of_a_free_mass_is_k_zero():
    """A viscous free mass (no friction, no spring) in closed loop: the frequency-domain start has
    k = 0 instead of a refusal (its m is biased: where the sensor noise dominates, feedback makes
    Y/U the controller's inverse), and the output-error fit keeps k >= 0 and finds m and c."""
    r = make_stage_record(3, n_samples=3000, coulomb_N=0.0)
    k_g, m_g, _ = _linear_closed_form(1e-3, r.force_N, r.displacement_m)
    assert k_g == 0.0 and m_g > 0.0
    fit = fit_timeseries(r.time_s, r.force_N, r.displacement_m, input_interpolation="zoh")
    assert fit.params["stiffness_N_per_m"] >= 0.0
    assert fit.params["mass_kg"] == pytest.approx(M, rel=0.01)
    assert fit.params["damping_N_s_per_m"] == pytest.approx(C, rel=0.05)


def test_savitzky_golay_derivatives_and_their_noise():
    """Derivatives of a slow sine are exact to the filter's order; the noise it reports is the
    standard deviation measured on pure white noise."""
    dt, n = 1e-3, 20000
    t = np.arange(n) * dt
    w = 2.0 * math.pi * 2.0
    d = INV.derivatives(np.sin(w * t), dt, 25.0, 1e-9)
    core = slice(200, n - 200)
    assert np.max(np.abs(d.velocity_m_per_s[core] - w * np.cos(w * t[core]))) < 1e-3 * w
    assert np.max(np.abs(d.acceleration_m_per_s2[core] + w * w * np.sin(w * t[core]))) < 1e-3 * w * w
    noise = np.random.default_rng(0).standard_normal(n) * 1e-6
    dn = INV.derivatives(np.sin(w * t) + noise, dt, 25.0, 1e-6)
    assert np.std(dn.velocity_m_per_s[core] - d.velocity_m_per_s[core]) == pytest.approx(
        dn.velocity_noise_m_per_s, rel=0.1)
    # white noise alone cannot be differentiated (ÿ is its own noise)
    assert INV.derivatives(noise, dt, 25.0, 1e-6) is None
    assert INV.derivatives(np.sin(w * t), dt, 25.0, None) is None


@pytest.mark.slow
def test_stage_with_coulomb_friction_is_named_with_no_spring():
    """PD-controlled rigid carriage, viscous + Coulomb friction, 0.5 µm sensor noise."""
    r = make_stage_record(0, n_samples=3000)
    d = diagnose_timeseries(r.time_s, r.force_N, r.displacement_m, drive_kind="force",
                            candidates=[("coulomb_friction",)], input_interpolation="zoh")
    assert d.selected == ("coulomb_friction",), d.cause
    f = d.selected_fit
    assert f.params["coulomb_force_N"] == pytest.approx(FC, rel=0.02)
    assert f.params["mass_kg"] == pytest.approx(M, rel=0.1)
    assert f.params["stiffness_N_per_m"] * np.ptp(r.displacement_m) < 0.01 * np.std(r.force_N)  # k·A negligible
    assert "no restoring spring" in d.cause and V.separating_measurement(V.VISCOUS, "coulomb_friction") in d.cause
    # honest about the drift: far above the 0.5 µm sensor noise, and it says so
    assert f.heldout_rms_error_m > 10 * r.truth["noise_m"] and "inadequate" in d.cause
    dwell = {x["feature"]: x for x in d.discrepancies}["timeseries_reversal_dwell"]
    assert dwell["significant"] and "dead-band" in dwell["text"]
    # the inverse dynamics alone already points at the friction
    assert d.equation_error["coulomb_friction"]["named"] and "names Coulomb friction" in d.message


def test_spring_mass_without_friction_is_not_coulomb():
    """The same loop around a spring-mass (f0 = 4.5 Hz) without friction: nothing is named, and
    the velocity reversals show no dead-band."""
    r = make_stage_record(1, n_samples=3000, coulomb_N=0.0, stiffness_N_per_m=400.0)
    d = diagnose_timeseries(r.time_s, r.force_N, r.displacement_m, drive_kind="force",
                            candidates=[("coulomb_friction",)])
    assert d.selected == ()
    assert d.baseline.params["stiffness_N_per_m"] == pytest.approx(400.0, rel=1e-3)
    assert "no restoring spring" not in d.cause
    dwell = {x["feature"]: x for x in d.discrepancies}["timeseries_reversal_dwell"]
    assert not dwell["significant"]
    assert not d.equation_error["coulomb_friction"]["named"]


@pytest.mark.slow
def test_stage_20k_samples_default_candidates():
    r = make_stage_record(0, n_samples=20000)
    d = diagnose_timeseries(r.time_s, r.force_N, r.displacement_m, drive_kind="force")
    assert "coulomb_friction" in d.selected, d.cause
    f = d.selected_fit
    assert f.params["coulomb_force_N"] == pytest.approx(FC, rel=0.03)
    assert "no restoring spring" in d.cause
    assert d.gain > 5.0


@pytest.mark.slow
def test_spring_mass_default_candidates_never_coulomb():
    r = make_stage_record(1, n_samples=8000, coulomb_N=0.0, stiffness_N_per_m=400.0)
    d = diagnose_timeseries(r.time_s, r.force_N, r.displacement_m, drive_kind="force")
    assert "coulomb_friction" not in d.selected, d.cause
