"""Time series with missing samples (issue 23 item 12): the fit uses the measured samples only,
the drive in a gap comes from its tones, and the gaps are stated."""

import math
from pathlib import Path

import numpy as np
import pytest

from emfield.device import load_device
from resonator.diagnosis.synthetic import make_case
from resonator.diagnosis.timeseries import diagnose_timeseries
from resonator.diagnosis.timeseries._fit import _fill_gaps, gap_spans
from resonator.model import Model


def _gaps(n, share, width=9, seed=0):
    """Seeded gaps of ``width`` samples, at least two measured samples apart, until ``share`` is missing."""
    keep = np.ones(n, dtype=bool)
    for s0 in np.random.default_rng(seed).permutation(np.arange(20, n - 20, width + 3)):
        if (~keep).mean() >= share:
            break
        if keep[s0 - width - 3:s0 + 2 * width + 4].all():
            keep[s0:s0 + width] = False
    return keep


def test_a_sine_drive_is_filled_from_its_tone_and_the_filled_samples_are_marked():
    t = np.arange(1201) / 4000.0
    u = 0.05 * np.sin(2 * math.pi * 207.3 * t + 0.2)
    y = np.cos(2 * math.pi * 207.3 * t)
    keep = _gaps(t.size, 0.14)
    tg, ug, yg, filled = _fill_gaps(t[keep], u[keep], y[keep])
    np.testing.assert_array_equal(filled, ~keep)
    np.testing.assert_allclose(tg, t, rtol=0, atol=1e-12)
    # a line through half a period would miss by the amplitude; the tone's fit by its rounding
    assert np.max(np.abs(ug - u)) < 1e-9
    spans = gap_spans(tg, filled)
    assert len(spans) == np.count_nonzero(np.diff(filled.astype(int)) == 1)
    assert all(b - a == pytest.approx(8 / 4000.0) for a, b in spans)


def test_a_noise_drive_keeps_the_linear_fill():
    rng = np.random.default_rng(4)
    t = np.arange(600) / 1000.0
    u = rng.standard_normal(t.size)
    keep = _gaps(t.size, 0.1)
    _, ug, _, filled = _fill_gaps(t[keep], u[keep], u[keep])
    k = np.flatnonzero(keep)
    np.testing.assert_allclose(ug[filled], np.interp(np.flatnonzero(filled), k, u[k]))


@pytest.mark.slow
def test_14_percent_missing_names_the_same_cause_with_the_same_gain_and_noise(tmp_path):
    make_case(5, ("cubic_stiffness:hardening",), tmp_path, kinds=("sweeps", "timeseries"), with_device=True)
    rows = [ln for ln in (tmp_path / "timeseries.csv").read_text().splitlines() if ln and not ln.startswith("#")]
    head = rows[0].split(",")
    data = np.array([[float(v) for v in r.split(",")] for r in rows[1:]])
    t, i, y = (data[:, head.index(c)] for c in ("time_s", "current_A", "displacement_m"))
    init = Model.from_device(load_device(tmp_path / "device.toml"), coupling="constant")
    keep = _gaps(t.size, 0.14)
    assert 0.14 <= (~keep).mean() < 0.15
    full = diagnose_timeseries(t, i, y, drive_kind="current", initial=init)   # no warning
    with pytest.warns(UserWarning, match="are missing in"):
        gap = diagnose_timeseries(t[keep], i[keep], y[keep], drive_kind="current", initial=init)
    # before: linear fills scored as data, noise 15x, nothing (or the wrong pair) selected, gain 1.2
    assert full.selected == gap.selected == ("cubic_stiffness:hardening",)
    assert 1 / 1.5 < gap.gain / full.gain < 1.5, (gap.gain, full.gain)
    assert 1 / 1.3 < gap.noise_rms_m / full.noise_rms_m < 1.3, (gap.noise_rms_m, full.noise_rms_m)
    assert len(gap.gaps_s) >= 10 and not full.gaps_s
    assert "are missing in" in gap.message and gap.to_dict()["gaps_s"]
