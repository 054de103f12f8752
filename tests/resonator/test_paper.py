"""The paper's Fig. 8, Fig. 10 and Section V reproduced (resonator.paper)."""

import math

import numpy as np
import pytest

from resonator import paper
from resonator.model import Model
from _resonator_helpers import paper_mechanics

KEM = -0.0042


@pytest.fixture(scope="module")
def model():
    return Model(**paper_mechanics(kem_rest_N_per_A=KEM, inductance_H=1.4e-7))


def test_fig8_resonance_independent_of_amplitude(model):
    r = paper.fig8(model, points=151)
    assert r.natural_frequency_Hz == pytest.approx(267.0, abs=0.2)  # Table 2 -> 267 Hz
    zeta = 0.00085 / (2 * math.sqrt(19.1 * 6.78e-6))
    peak = r.natural_frequency_Hz * math.sqrt(1 - 2 * zeta ** 2)
    assert np.all(np.abs(r.peak_frequency_Hz - peak) < 0.05)
    assert r.peak_spread_Hz < 1e-6
    amp = r.sweep.amplitude_m.max(axis=(1, 2))
    assert np.allclose(amp / np.asarray(paper.FIG8_CURRENTS_RMS_A), amp[0] / paper.FIG8_CURRENTS_RMS_A[0], rtol=1e-6)
    assert "independent of amplitude" in r.message


def test_fig10_shift_and_jumps(model):
    r = paper.fig10(model, points=151)
    assert r.peak_shift_Hz > 20.0 and r.hysteresis > 0.3
    assert r.up_jump_Hz > r.down_jump_Hz > r.linear.peak_frequency_Hz()[0, 0]
    assert r.linear.hysteresis()[0] < 1e-4


def test_fig10_without_a_jump_says_none_not_0_Hz(model):
    # issue 20 item 2: a linear device (k_nl = 0) has no jump; it used to be reported as 0 Hz
    r = paper.fig10(model, cubic_stiffness_N_per_m3=0.0, points=41, method="hb")
    assert r.jumps == [] and r.up_jump_Hz is None and r.down_jump_Hz is None
    assert r.to_dict()["up_jump_Hz"] is None
    assert "the up sweep does not jump" in r.message and "jumps down at 0" not in r.message


def test_section5_arithmetic_and_readings(model):
    s = paper.section5(model)
    a = s.arithmetic
    assert a["R_b_from_P_a_ohm"] == pytest.approx(0.08) and a["R_b_from_U_rms_ohm"] == pytest.approx(0.08)
    assert a["eta_t_from_P_u_over_P_a"] == pytest.approx(4.6 / 288)
    assert a["eta_t_from_eta_e_eta_m"] == pytest.approx(0.02 * 0.73)
    # the reactive reading: mechanical share 27 % where |m w^2 - k| / (R w) = 0.73/0.27, for any k_em
    m, k, r = 6.78e-6, 19.1, 0.00085
    q = 0.73 / 0.27 * r
    expect = sorted([(sgn * q + math.sqrt(q * q + 4 * m * k)) / (2 * m) / (2 * math.pi) for sgn in (-1, 1)])
    got = sorted(sol["frequency_Hz"] for sol in s.reading_frequencies["reactive"]["solutions"])
    assert got == pytest.approx(expect, abs=0.02)
    # at resonance the active P_I + P_C vanishes and the net reactive power of I and C nearly cancels
    rd = s.ledger.readings
    assert abs(rd["active"]["P_u_W"]) < 1e-9 * s.ledger.power_source_W
    assert abs(rd["reactive"]["P_u_W"]) < 0.01 * rd["reactive_magnitude"]["P_u_W"]
    # linear model: the amplitude of P_I + P_C is the magnitude of the reactive power
    assert rd["amplitude"]["P_u_W"] == pytest.approx(abs(rd["reactive"]["P_u_W"]), rel=1e-4)
    assert s.ledger.closure_residual < 1e-9
    assert s.best_reading["reading"] in paper.SCAN_READINGS
    names = [row.quantity for row in s.rows]
    for q_name in ("P_a", "U_rms", "eta_t (active)", "Joule share of losses"):
        assert q_name in names
    text = s.table()
    assert "288" in text and "80 mΩ" in text
