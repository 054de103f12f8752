"""Dense sweep files: the vectorised reader agrees with the exact one and still names a bad line;
dense sweeps are binned (never across a jump, curvature-corrected against the closed form) and
the binning is said; a binned diagnosis names the same cause as the undecimated one."""

from __future__ import annotations

import logging
import math

import numpy as np
import pytest

from resonator.diagnosis.sweeps._binning import MAX_SWEEP_POINTS, SWEEP_BINS, MAX_BINS_FACTOR, bin_sweep
from resonator.diagnosis.measured import MeasuredDataError, read_measured, read_measured_set
from resonator.diagnosis.measured.reader import _data_rows, _parse_fast, _parse_table, _read_header, _read_lines


def _lorentz(f, f0=200.0, q=200.0, scale=1e-4):
    r = f / f0
    return scale / np.sqrt((1 - r * r) ** 2 + (r / q) ** 2)


def _dense_file(tmp_path, n=3000, levels=(0.01, 0.02), name="dense.csv", seed=0):
    rng = np.random.default_rng(seed)
    f = np.linspace(150.0, 250.0, n)
    lines = ["# dense synthetic sweep (closed-form linear response, 1 % noise)",
             "frequency_Hz,current_rms_A,amplitude_m,sweep"]
    for i_rms in levels:
        for way, fs in (("up", f), ("down", f[::-1])):
            a = _lorentz(fs, q=20.0, scale=i_rms * 1e-2) * (1 + 0.01 * rng.standard_normal(n))
            lines += [f"{x:.9g},{i_rms},{y:.9g},{way}" for x, y in zip(fs, a)]
    p = tmp_path / name
    p.write_text("\n".join(lines) + "\n")
    return p


def test_fast_reader_matches_the_exact_path(tmp_path):
    text = ("# c\nfrequency_Hz,current_rms_A,amplitude_m,sweep,phase_rad\n"
            + "\n".join(f"{200 + i}, 0.02 ,{(1 + i) * 1e-6},{' Up' if i % 3 else 'down'},{-0.01 * i}" +
                        ("\n\n" if i == 4 else "") for i in range(10)) + "\n")
    p = tmp_path / "q.csv"
    p.write_text(text)
    lines = _read_lines(p)
    header, at, _ = _read_header(p, lines)
    fast = _parse_fast(header, lines, at)
    exact = _parse_table(str(p), header, _data_rows(str(p), lines, at))
    assert fast is not None
    for name in exact[0]:
        np.testing.assert_array_equal(fast[0][name], exact[0][name])
    assert list(fast[1]) == list(exact[1])
    np.testing.assert_array_equal(fast[2], exact[2])     # line numbers, blank lines skipped


def test_bad_line_deep_in_a_big_file_is_named(tmp_path):
    rows = [f"{100 + 1e-3 * i:.4f},0.02,{1e-6 * (1 + 1e-4 * i):.6g},up" for i in range(50000)]
    rows[39997] = "140.0,0.02,1e-6 abc,up"
    p = tmp_path / "big.csv"
    p.write_text("frequency_Hz,current_rms_A,amplitude_m,sweep\n" + "\n".join(rows) + "\n")
    with pytest.raises(MeasuredDataError, match=r"big\.csv:39999: column 'amplitude_m': expected a number, got '1e-6 abc'"):
        read_measured(p)


def test_curvature_corrected_bins_match_the_closed_form():
    # a resonance narrow against the bins (Q = 200: 1 Hz wide, even bins of 0.33 Hz): the bins
    # at the peak are halved, and their means corrected for the curvature agree with the closed
    # form at the bin frequency far better than the plain means
    f = np.linspace(150.0, 250.0, 200_000)
    a = _lorentz(f)
    b = bin_sweep(f, a)
    exact = _lorentz(b.frequency_Hz)
    plain = np.add.reduceat(a, b.start) / b.count
    assert SWEEP_BINS <= b.start.size <= MAX_BINS_FACTOR * SWEEP_BINS
    width = np.diff(np.concatenate([b.start, [f.size]]))
    peak = int(np.argmin(np.abs(b.frequency_Hz - 200.0)))
    assert width[peak] * 4 <= width[0]
    corrected = np.max(np.abs(b.values(a) / exact - 1))
    assert corrected < 1e-5
    assert np.max(np.abs(plain / exact - 1)) > 3 * corrected


def test_bins_never_straddle_a_jump():
    rng = np.random.default_rng(3)
    n, j = 20_000, 12_345
    f = np.linspace(200.0, 300.0, n)
    a = np.where(np.arange(n) < j, 2e-4, 0.8e-4) * (1 + 0.02 * rng.standard_normal(n))
    b = bin_sweep(f, a)
    assert list(b.jumps) == [j]
    assert j in set(b.start.tolist())
    assert np.all(np.diff(b.frequency_Hz) > 0)


def test_dense_file_is_binned_and_said(tmp_path, caplog):
    p = _dense_file(tmp_path)
    with caplog.at_level(logging.WARNING):
        data = read_measured_set([p])
    assert data.files[0].rows == 4 * 3000
    assert len(data.sweeps) == 4
    for s in data.sweeps:
        assert SWEEP_BINS * 0.9 <= s.frequency_Hz.size <= MAX_BINS_FACTOR * SWEEP_BINS
        assert s.valid.all() and s.lines.size == s.frequency_Hz.size
    said = [w for w in data.files[0].warnings if "bins of about" in w]
    assert len(said) == 4 and "3000 usable points" in said[0] and "bounds the fitting cost" in said[0]
    assert any("bins of about" in r.message for r in caplog.records)
    assert all(s.frequency_Hz.size == 3000 for s in read_measured_set([p], max_sweep_points=None).sweeps)
    # a sweep at the limit is left alone
    small = _dense_file(tmp_path, n=MAX_SWEEP_POINTS, name="small.csv")
    assert all(s.frequency_Hz.size == MAX_SWEEP_POINTS for s in read_measured_set([small]).sweeps)


@pytest.mark.slow
def test_binned_diagnosis_names_the_same_cause_as_the_undecimated_one(tmp_path):
    from resonator.diagnosis.diagnose import diagnose
    from resonator.diagnosis.synthetic import make_case

    case = make_case(4, ("cubic_stiffness:hardening",), tmp_path, n_levels=3, points=3000, layout="one_file",
                     with_device=False)
    binned = diagnose(read_measured_set(case.files))
    full = diagnose(read_measured_set(case.files, max_sweep_points=None))
    assert sum(s.frequency_Hz.size for s in read_measured_set(case.files).sweeps) < 6 * 3000 / 2
    assert binned.selected == full.selected == ("cubic_stiffness:hardening",)
    ratio = "cubic_over_linear_stiffness_per_m2"
    pb, pf = binned.selected_candidate.params[ratio], full.selected_candidate.params[ratio]
    truth = case.truth_model.cubic_stiffness_N_per_m3 / case.truth_model.stiffness_N_per_m
    for p in (pb, pf):
        assert abs(p["value"] - truth) < 4 * p["uncertainty"] + 0.01 * truth
    assert abs(pb["value"] - pf["value"]) < 3 * math.hypot(pb["uncertainty"], pf["uncertainty"]) + 0.01 * truth
