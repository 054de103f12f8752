"""Bond Graph power ledger: closure, conservation, closed-form linear powers, paper readings."""

import math

import numpy as np
import pytest

from resonator.drive import CurrentSine
from resonator.model import Model
from resonator.power import READINGS, power_ledger, resonance_current_drive
from resonator.simulate import simulate
from _resonator_helpers import analytic_table, paper_mechanics

KEM = -0.0042
FULL = dict(cubic_stiffness_N_per_m3=126e6, quadratic_stiffness_N_per_m2=3e3,
            quadratic_damping_N_s2_per_m2=1e-3, coulomb_force_N=1e-5, coulomb_smoothing_m_per_s=2e-2,
            inductance_H=1.4e-7)


@pytest.mark.parametrize("settle", [True, False])
@pytest.mark.parametrize("extra", [{}, FULL])
def test_energy_closure(settle, extra):
    model = Model(**paper_mechanics(kem_rest_N_per_A=KEM, **extra))
    led = power_ledger(model, 0.06, 275.0, settle=settle)
    assert led.closure_residual <= 1e-6
    tight = power_ledger(model, 0.06, 275.0, settle=settle, tight=True)
    assert tight.closure_residual <= 1e-9
    if not settle:  # the window holds the transient: stored energy really changed
        assert abs(tight.stored_energy_change_J) > 1e-3 * tight.source_energy_J


def test_energy_closure_table_coupling():
    model = Model(**paper_mechanics(coupling="table", table=analytic_table(), rest_offset_m=0.4e-3,
                                    kem_rest_N_per_A=0.02, **FULL))
    assert power_ledger(model, 0.05, 270.0, tight=True).closure_residual <= 1e-9


@pytest.mark.parametrize("frequency_Hz", [1.0, 5.0])
def test_ledger_far_below_resonance_matches_closed_form(frequency_Hz):
    """At 1 and 5 Hz the drive period is 50-270 natural periods: the RK4 step of the recorded window
    follows the natural period (not the drive period, which made RK4 unstable), so the quasi-static
    amplitude and the damping power match the linear steady state."""
    model = Model(**paper_mechanics(kem_rest_N_per_A=KEM))
    led = power_ledger(model, 0.02, frequency_Hz)
    w = 2 * math.pi * frequency_Hz
    k, m, r = 19.1, 6.78e-6, 0.00085
    zamp = abs(KEM) * math.sqrt(2) * 0.02 / math.hypot(k - m * w ** 2, r * w)
    assert led.amplitude_m == pytest.approx(zamp, rel=1e-4)
    el = {e.name: e for e in led.elements}
    assert el["R_eq"].mean_W == pytest.approx(0.5 * r * (w * zamp) ** 2, rel=1e-4)
    assert led.time_s[-1] - led.time_s[0] == pytest.approx(4.0 / frequency_Hz, rel=1e-12)  # whole cycles


@pytest.mark.parametrize("method", ["rk4", "dopri5"])
def test_zero_damping_zero_drive_conserves_energy(method):
    model = Model(**paper_mechanics(damping_N_s_per_m=0.0, cubic_stiffness_N_per_m3=126e6,
                                    quadratic_stiffness_N_per_m2=3e3))
    kw = dict(steps_per_period=256) if method == "rk4" else dict(rtol=1e-12, atol_m=1e-18)
    res = simulate(model, CurrentSine(0.0, 267.0), 0.05, method=method, initial_displacement_m=2e-4, **kw)
    z, v = res.displacement_m, res.velocity_m_per_s
    energy = 0.5 * model.mass_kg * v ** 2 + 0.5 * 19.1 * z ** 2 + 126e6 * z ** 4 / 4 + 3e3 * z ** 3 / 3
    drift = np.max(np.abs(energy - energy[0])) / energy[0]
    assert drift <= (1e-9 if method == "dopri5" else 1e-7)
    assert np.all(res.energy_J["source"] == 0.0) and np.all(res.energy_J["damping"] == 0.0)


def test_linear_ledger_against_closed_form():
    model = Model(**paper_mechanics(kem_rest_N_per_A=KEM, inductance_H=1.4e-7))
    f, i_rms = 255.0, 0.06
    led = power_ledger(model, i_rms, f, tight=True)
    w = 2 * math.pi * f
    k, m, r = 19.1, 6.78e-6, 0.00085
    zamp = abs(KEM) * math.sqrt(2) * i_rms / math.hypot(k - m * w ** 2, r * w)
    p_damp = 0.5 * r * (w * zamp) ** 2
    el = {e.name: e for e in led.elements}
    assert el["R_eq"].mean_W == pytest.approx(p_damp, rel=1e-8)
    assert led.power_mgy_W == pytest.approx(p_damp, rel=1e-8)
    assert led.power_joule_W == pytest.approx(0.075 * i_rms ** 2, rel=1e-10)
    assert led.power_source_W == pytest.approx(0.075 * i_rms ** 2 + p_damp, rel=1e-8)
    assert led.eta_e == pytest.approx(p_damp / (0.075 * i_rms ** 2 + p_damp), rel=1e-8)
    assert abs(led.eta_m) < 1e-8 and abs(el["L"].mean_W) < 1e-12 * led.power_source_W
    assert led.joule_share + led.mechanical_share == pytest.approx(1.0)
    # P_I + P_C = -(k - m w^2) w Z^2/2 sin(2θ): amplitude = |reactive|, rms = amplitude/sqrt(2)
    reactive = 0.5 * w * zamp ** 2 * (m * w ** 2 - k)
    rd = led.readings
    assert set(rd) == set(READINGS)
    assert rd["reactive"]["P_u_W"] == pytest.approx(reactive, rel=1e-7)
    assert rd["amplitude"]["P_u_W"] == pytest.approx(abs(reactive), rel=1e-5)
    assert rd["rms"]["P_u_W"] == pytest.approx(abs(reactive) / math.sqrt(2), rel=1e-6)
    assert rd["reactive_magnitude"]["P_u_W"] == pytest.approx(0.5 * w * zamp ** 2 * (m * w ** 2 + k), rel=1e-7)
    assert el["mass"].stored_energy_mean_J == pytest.approx(0.25 * m * (w * zamp) ** 2, rel=1e-7)
    # coil voltage: U = R_b i + L di/dt + k_em z'
    u_amp = abs(complex(0.075, w * 1.4e-7) * math.sqrt(2) * i_rms
                + KEM * 1j * w * KEM * math.sqrt(2) * i_rms / complex(k - m * w ** 2, r * w))
    assert led.voltage_rms_V == pytest.approx(u_amp / math.sqrt(2), rel=1e-6)


def test_table_and_json(tmp_path):
    model = Model(**paper_mechanics(kem_rest_N_per_A=KEM))
    led = power_ledger(model, 0.06, 267.0)
    text = led.table()
    for name in ("source", "R_b", "MGY", "mass", "spring_k", "R_eq", "closure residual", "reactive"):
        assert name in text
    import json
    d = json.loads(led.to_json())
    assert d == json.loads(json.dumps(led.to_dict()))  # to_dict is JSON-ready; to_json is its text
    assert d["power_source_W"] == pytest.approx(led.power_source_W)
    assert len(d["elements"]) == 11


@pytest.mark.parametrize("inductance", [0.0, 1e-4])
def test_voltage_drive_ledger(inductance):
    model = Model(**paper_mechanics(kem_rest_N_per_A=KEM, inductance_H=inductance, cubic_stiffness_N_per_m3=126e6))
    led = power_ledger(model, None, 270.0, voltage_rms_V=0.005)
    assert led.elements[0].kind == "Se" and led.closure_residual <= 1e-9
    assert led.power_source_W == pytest.approx(led.power_joule_W + led.power_mgy_W, rel=1e-7)
    assert led.power_mgy_W == pytest.approx(led.power_mech_dissipated_W, rel=1e-6)
    # the current the voltage source drives: |I| ~ U/|Z_e| with the back-EMF and L included
    assert 0.0 < led.current_rms_measured_A < 0.005 / 0.075


@pytest.mark.parametrize("steps", [2, 15, 64.0])
def test_too_few_steps_per_period_is_refused(steps):
    from emfield.errors import InputError

    with pytest.raises(InputError, match="steps_per_period expected an integer >= 16"):
        power_ledger(Model(**paper_mechanics(kem_rest_N_per_A=KEM)), 0.02, 267.0, steps_per_period=steps)


def test_resonance_closed_forms_match_the_ledger():
    """The design's closed forms (eta_e, I, U at the velocity resonance) against the time-domain ledger."""
    model = Model(**paper_mechanics(kem_rest_N_per_A=KEM))
    f0 = math.sqrt(19.1 / 6.78e-6) / (2 * math.pi)
    amplitude_m = 100e-6
    eta, i_rms, u_rms = resonance_current_drive(KEM, 0.075, 0.00085, f0, amplitude_m)
    led = power_ledger(model, float(i_rms), f0, tight=True)
    assert led.amplitude_m == pytest.approx(amplitude_m, rel=1e-5)
    assert led.eta_e == pytest.approx(float(eta), rel=1e-5)
    assert led.voltage_rms_V == pytest.approx(float(u_rms), rel=1e-5)


def test_ledger_figure_draws_friction_power():
    """PowerLedger.plot() draws every mechanical element with power, Coulomb friction Fc included."""
    from resonator.plotting import ledger_figure
    from resonator.power import ELECTRICAL_ELEMENTS, MECHANICAL_ELEMENTS

    model = Model(**paper_mechanics(kem_rest_N_per_A=KEM, coulomb_force_N=1e-5, coulomb_smoothing_m_per_s=2e-2))
    led = power_ledger(model, 0.06, 267.0)
    assert np.any(led.power_W["Fc"] > 0.0)
    electrical, mechanical = ledger_figure(led).axes[:2]

    def labels(ax):  # matplotlib names unlabelled lines (the zero line) "_child<n>"
        return [line.get_label() for line in ax.get_lines() if not line.get_label().startswith("_")]

    assert labels(electrical) == list(ELECTRICAL_ELEMENTS)
    drawn = labels(mechanical)
    assert "Fc" in drawn
    assert drawn == [n for n in MECHANICAL_ELEMENTS if np.any(led.power_W[n] != 0.0)]


def test_table_prints_scaled_numbers_and_no_noise():
    """Issue 20 item 6: P_a in the prefix of its size, η_m round-off as 0, a reactive "η_t" above 100 % said so."""
    import re

    model = Model(**paper_mechanics(kem_rest_N_per_A=KEM))
    led = power_ledger(model, 0.06, 267.0)
    text = led.table()
    p_a = re.search(r"P_a = (\S+) (\S+),", text)
    scale = {"W": 1.0, "mW": 1e-3, "µW": 1e-6}[p_a.group(2)]
    assert float(p_a.group(1)) * scale == pytest.approx(led.power_source_W, rel=5e-3)
    assert 1.0 <= float(p_a.group(1)) < 1000.0           # engineering prefix: 1 to 999 of it
    assert abs(led.eta_m) < 1e-9 and "η_m = 0 %" in text   # steady state: the MGY's cycle mean is round-off
    assert led.readings["reactive_magnitude"]["eta_t"] > 1.0
    assert "not an efficiency" in text.split("reactive_magnitude")[1]
    assert not re.search(r"\de[+-]\d", text.split("closure residual")[0])   # no 1.2e-05 style numbers
