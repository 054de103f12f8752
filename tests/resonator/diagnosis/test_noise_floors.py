"""Noise estimates that cannot explode (issue 23 items 10 and 13): a σ count divides by at least the
rounding of the data, phases and offsets are never smoother than the amplitudes they come with, and
an exact curve is not a finding at 1e16 σ."""

import json

import numpy as np
import pytest

from emfield.errors import InputError
from fwnav.cli import main
from resonator.diagnosis.common._noise import resolution_sd
from resonator.diagnosis.sweeps import _features as F

Z = np.linspace(-20e-6, 20e-6, 21)


def test_resolution_of_written_values():
    x = np.round(np.random.default_rng(2).uniform(0.0, 4.0, 40), 3)      # written with three decimals
    assert resolution_sd(x) == pytest.approx(1e-3 / np.sqrt(12), rel=1e-9)
    y = np.random.default_rng(1).standard_normal(50)       # full float64 digits
    assert resolution_sd(y) == pytest.approx(1e3 * np.finfo(float).eps * np.max(np.abs(y)))
    assert resolution_sd(np.zeros(3)) == 0.0


@pytest.mark.parametrize("force", [19.2 * Z, np.round(19.2 * Z, 9),
                                   19.2 * Z * (1 + 0.01 * np.random.default_rng(0).standard_normal(Z.size))])
def test_a_linear_static_curve_has_no_finding(force):
    for f in F.static(Z, force):
        assert not f["significant"] and abs(f["sigma"]) < 10, f


def test_a_real_asymmetry_is_still_found_and_bounded():
    k = 19.2
    force = np.round(k * Z + 0.05 * k / 20e-6 * Z ** 2, 9)
    asym, curv = F.static(Z, force)
    assert asym["significant"] and asym["value"] == pytest.approx(0.05 * k / 20e-6, rel=1e-3)
    assert not curv["significant"]
    assert abs(asym["sigma"]) < 1e6


def test_a_static_curve_that_never_moves_is_refused(tmp_path):
    sweeps = tmp_path / "s.csv"
    lines = ["frequency_Hz,force_peak_N,amplitude_m"] + [
        f"{f:.1f},1e-4,{1e-5 / abs(1 - (f / 100) ** 2 + 0.02j):.6e}" for f in np.linspace(80, 120, 41)]
    sweeps.write_text("\n".join(lines) + "\n")
    static = tmp_path / "st.csv"
    static.write_text("displacement_m,force_N\n" + "".join(f"1e-6,{v:.3e}\n" for v in np.linspace(0, 1e-3, 12)))
    assert main(["-q", "diagnose", str(sweeps), str(static)]) == 2


@pytest.mark.slow
def test_a_noise_free_simulated_sweep_with_phase_names_the_cubic(tmp_path):
    """fwnav's own harmonic-balance sweep (no noise, phase and offset columns): the cause is right and
    the drop at the jump is not a discrepancy of the selected model."""
    sim = tmp_path / "sim.csv"
    assert main(["-q", "sweep", "--current-rms", "0.02", "0.04", "0.06", "--f-start", "240", "--f-stop", "300",
                 "--points", "121", "--direction", "both", "--method", "hb", "--cubic-stiffness", "126e6",
                 "--coupling", "constant", "--out", str(sim)]) == 0
    out = tmp_path / "d.json"
    assert main(["-q", "diagnose", str(sim), "--json", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert doc["selected"] == ["cubic_stiffness:hardening"]
    assert doc["gain"] > 100
    assert "jump" not in doc["noise"]["selected_model"]["remaining"]
