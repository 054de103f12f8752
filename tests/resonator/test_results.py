"""The result protocol of the API (issue 20 item 13): a short repr with the key numbers and never a
whole array, to_dict()/to_json() of every public field, success/status/message as scipy's OdeResult."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from resonator.drive import CurrentSine
from resonator.hb import harmonic_balance
from resonator.model import Model
from resonator.power import power_ledger
from resonator.simulate import simulate
from resonator.steady import sweep

M_KG, K_N_PER_M, R_N_S_PER_M, KEM_N_PER_A = 6.78e-6, 19.1, 0.00085, -0.0042
F1_HZ = math.sqrt(K_N_PER_M / M_KG) / (2 * math.pi)


@pytest.fixture(scope="module")
def model():
    return Model(mass_kg=M_KG, stiffness_N_per_m=K_N_PER_M, damping_N_s_per_m=R_N_S_PER_M,
                 kem_rest_N_per_A=KEM_N_PER_A, resistance_ohm=0.075)


def _linear_peak_amplitude_m(current_rms_A, f_Hz):
    """Closed form of the linear resonator: |F| / |k - m w^2 + i R w|."""
    w = 2 * math.pi * f_Hz
    return abs(KEM_N_PER_A) * current_rms_A * math.sqrt(2) / abs(K_N_PER_M - M_KG * w * w + 1j * R_N_S_PER_M * w)


@pytest.fixture(scope="module")
def results(model):
    f = np.array([250.0, F1_HZ, 280.0])
    return {
        "sweep": sweep(model, f, [0.06], "up", method="hb"),
        "hb": harmonic_balance(model, 0.06 * math.sqrt(2), 255.0, 280.0),
        "simulation": simulate(model, CurrentSine(0.06, F1_HZ), 0.02),
        "ledger": power_ledger(model, 0.06, F1_HZ, cycles=4),
    }


@pytest.mark.parametrize("name", ["sweep", "hb", "simulation", "ledger"])
def test_short_repr_with_status_and_no_array(results, name):
    r = results[name]
    text = repr(r)
    assert text.startswith(type(r).__name__ + "(status='ok'") and "message=" in text
    assert len(text) < 400 and "array(" not in text and "[" not in text.split("message=")[0]


def test_repr_numbers_are_the_physics(results):
    r = results["sweep"]
    peak = _linear_peak_amplitude_m(0.06, F1_HZ)
    assert f"peak_amplitude_m={peak:.4g}" in repr(r)  # the closed form at f1, to repr's 4 digits
    assert "levels=1" in repr(r) and "frequencies=3" in repr(r) and "converged='3/3'" in repr(r)
    assert f"frequency_Hz={F1_HZ:.4g}" in repr(results["ledger"])


@pytest.mark.parametrize("name", ["sweep", "hb", "simulation", "ledger"])
def test_to_dict_to_json_and_success(results, name):
    r = results[name]
    assert r.success is True and r.status == "ok" and r.message
    d = r.to_dict()
    assert d["success"] is True and d["status"] == "ok" and d["message"] == r.message
    assert "model" not in d
    back = json.loads(r.to_json())  # valid JSON: NaN would not be
    assert back["status"] == "ok"


def test_to_dict_arrays_are_the_results_arrays(results):
    d = results["sweep"].to_dict()
    np.testing.assert_array_equal(np.array(d["amplitude_m"]), results["sweep"].amplitude_m)
    assert set(d["power_W"]) >= {"source", "joule", "mgy"}
    s = results["simulation"].to_dict()
    np.testing.assert_array_equal(np.array(s["time_s"]), results["simulation"].time_s)
    assert results["simulation"].time_s[-1] == pytest.approx(0.02, abs=1e-9)


def test_not_converged_is_not_success(results):
    import dataclasses

    r = dataclasses.replace(results["sweep"], status="not_converged", message="2 point(s) did not converge")
    assert r.success is False and r.to_dict()["success"] is False
    assert "status='not_converged'" in repr(r)
