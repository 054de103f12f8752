"""Tests of resonator.diagnosis.datasets and of the time-series diagnosis on the real Silverbox record.

The data is third-party and not in the repository: every test that needs it is skipped, with the
reason, when neither $FWNAV_SILVERBOX nor $FWNAV_SHARED_DATA/silverbox (tests/conftest.py points it at
<repo>/../shared/data) holds SNLS80mV.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from emfield.errors import InputError
from resonator.diagnosis.datasets import (
    N_INITIAL, SAMPLE_RATE_HZ, SPLITS, TEST_SETS, find_silverbox, load_silverbox, score_silverbox,
)
from resonator.diagnosis.timeseries import diagnose_timeseries


def _folder():
    try:
        return find_silverbox()
    except InputError as exc:
        pytest.skip(f"Silverbox data not available: {exc}")


@pytest.fixture(scope="module")
def data():
    return load_silverbox(_folder())


def test_missing_path_is_a_clear_input_error(tmp_path):
    with pytest.raises(InputError, match="SNLS80mV"):
        load_silverbox(tmp_path / "nowhere")


def test_standard_split(data):
    assert SAMPLE_RATE_HZ == 610.3515625
    for name, (a, b) in SPLITS.items():
        s = data.sets[name]
        assert s.u_V.shape == s.y_V.shape == s.time_s.shape == (b - a,)
        assert s.time_s[1] == pytest.approx(1.0 / SAMPLE_RATE_HZ)
    np.testing.assert_array_equal(data.sets["test_arrow_no_extrapolation"].y_V,
                                  data.sets["test_arrow_full"].y_V[:32000])
    # the README's amplitudes: 216 mV (train), 232 mV (arrow, no extrapolation), 300 mV (full arrow)
    for name, peak in [("train_val", 0.216), ("test_arrow_no_extrapolation", 0.232),
                       ("test_arrow_full", 0.300)]:
        assert np.max(np.abs(data.sets[name].y_V)) == pytest.approx(peak, abs=0.002)


def test_csv_matches_mat(data):
    folder = _folder()
    folder = folder if folder.is_dir() else folder.parent
    csv = Path(folder) / "SNLS80mV.csv"
    if not csv.is_file():
        pytest.skip("SNLS80mV.csv not present next to the .mat")
    c = load_silverbox(csv)
    for name in SPLITS:
        np.testing.assert_allclose(c.sets[name].u_V, data.sets[name].u_V, atol=1e-5)
        np.testing.assert_allclose(c.sets[name].y_V, data.sets[name].y_V, atol=1e-5)


@pytest.mark.slow
def test_diagnosis_names_hardening_cubic_stiffness(data):
    tv = data.sets["train_val"]
    d = diagnose_timeseries(tv.time_s, tv.u_V, tv.y_V, "force")
    assert "cubic_stiffness:hardening" in d.selected, d.cause
    # the second effect is resolved on train_val's held-out part (see docs/diagnosis.md)
    assert set(d.selected) == {"cubic_stiffness:hardening", "quadratic_damping"}, d.cause
    assert d.gain >= 5.0, d.cause
    assert d.cause.startswith("hardening cubic stiffness")
    stiff = {f["feature"]: f for f in d.discrepancies}["timeseries_stiffness_vs_amplitude"]
    assert stiff["significant"] and stiff["value"] > 0
    base = score_silverbox(d.baseline, data)
    sel = score_silverbox(d.selected_fit, data)
    # published linear baselines: 6.96 / 14.4 / 6.58 mV (Champneys et al. 2024)
    assert 6.0 < base["test_multisine"].rms_error_mV < 8.0
    assert 12.0 < base["test_arrow_full"].rms_error_mV < 17.0
    for name in TEST_SETS:
        assert sel[name].status == "ok"
        assert sel[name].rms_error_mV < 1.0, (name, sel[name].rms_error_mV)
        assert sel[name].simulated_V.shape == data.sets[name].y_V.shape
    assert N_INITIAL == 50
