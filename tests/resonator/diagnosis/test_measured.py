"""Reader and validation of measured-data CSV files (resonator.diagnosis.measured)."""

from __future__ import annotations

import logging
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as hst

from emfield import paper_prototype
from resonator.diagnosis.measured import (MIN_SWEEP_POINTS, MeasuredDataError, read_measured, read_measured_set)


def _sweep_text(n=8, drive="current_rms_A", value=0.02, extra="", rows=None):
    head = f"# a comment\n# another\nfrequency_Hz,{drive},amplitude_m,sweep{extra}\n"
    if rows is None:
        rows = [f"{200 + 10 * i},{value},{(50 + 5 * i) * 1e-6},up" for i in range(n)]
    return head + "\n".join(rows) + "\n"


def _write(tmp_path, text, name="data.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_sweep_file_is_read_with_levels_and_directions(tmp_path):
    rows = [f"{200 + 10 * i},0.01,{(20 + i) * 1e-6},up" for i in range(6)]
    rows += [f"{250 - 10 * i},0.01,{(30 - i) * 1e-6},down" for i in range(6)]
    rows += [f"{200 + 10 * i},0.08,{(90 + i) * 1e-6},up" for i in range(6)]
    f = read_measured(_write(tmp_path, _sweep_text(rows=rows)), paper_prototype())
    assert f.kind == "frequency_sweep" and f.rows == 18
    assert [(s.drive, s.direction, s.frequency_Hz.size) for s in f.sweeps] == [
        (0.01, "up", 6), (0.01, "down", 6), (0.08, "up", 6)]
    s = f.sweeps[0]
    assert s.drive_peak == pytest.approx(0.01 * math.sqrt(2))
    assert s.valid.all() and s.lines[0] == 4          # two comments + header before it
    assert s.label == "10 mA rms up"


def test_default_direction_is_up_and_optional_columns(tmp_path):
    text = "frequency_Hz,force_peak_N,amplitude_m,phase_rad,offset_m\n" + "\n".join(
        f"{100 + i},1e-4,{1e-5 * (1 + i)},{-0.1 * i},{1e-7 * i}" for i in range(5))
    f = read_measured(_write(tmp_path, text))
    s = f.sweeps[0]
    assert s.direction == "up" and s.phase_rad is not None and s.offset_m[2] == pytest.approx(2e-7)


@pytest.mark.parametrize("text, kind", [
    ("time_s,displacement_m\n" + "\n".join(f"{i * 1e-4},{1e-5 * math.cos(i)}" for i in range(50)), "ring_down"),
    ("displacement_m,force_N\n" + "\n".join(f"{(i - 5) * 1e-5},{19.1 * (i - 5) * 1e-5}" for i in range(11)),
     "static_curve"),
    ("time_s,current_A,displacement_m,voltage_V\n" + "\n".join(
        f"{i * 1e-4},{0.05 * math.sin(i)},{1e-5 * math.cos(i)},{1e-3}" for i in range(50)), "time_series"),
    ("time_s,force_N,displacement_m\n" + "\n".join(
        f"{i * 1e-4},{1e-4 * math.sin(i)},{1e-5 * math.cos(i)}" for i in range(50)), "time_series"),
])
def test_kind_follows_from_columns(tmp_path, text, kind):
    f = read_measured(_write(tmp_path, text))
    assert f.kind == kind


def _error(tmp_path, text, device=None):
    with pytest.raises(MeasuredDataError) as exc:
        read_measured(_write(tmp_path, text), device)
    return str(exc.value)


def test_unknown_column_set(tmp_path):
    msg = _error(tmp_path, "freq,amp\n1,2\n")
    assert "data.csv:1" in msg and "unknown column set" in msg and "frequency_Hz" in msg


def test_unknown_extra_column_is_named(tmp_path):
    msg = _error(tmp_path, _sweep_text(extra=",temperature_C").replace(",up\n", ",up,20\n"))
    assert "data.csv:3: column 'temperature_C'" in msg


def test_two_drive_columns(tmp_path):
    text = "frequency_Hz,current_rms_A,current_peak_A,amplitude_m\n" + "\n".join(
        f"{200 + i},0.01,0.014,1e-5" for i in range(6))
    msg = _error(tmp_path, text)
    assert "two drive columns" in msg and "current_rms_A" in msg and "current_peak_A" in msg and ":1:" in msg


def test_non_numeric_cell_names_line_and_column(tmp_path):
    rows = [f"{200 + 10 * i},0.02,{(50 + i) * 1e-6},up" for i in range(8)]
    rows[3] = "230,0.02,abc,up"
    msg = _error(tmp_path, _sweep_text(rows=rows))
    assert "data.csv:7: column 'amplitude_m'" in msg and "'abc'" in msg


@pytest.mark.parametrize("cell", ["nan", "inf", "-inf", "NaN"])
def test_nan_and_inf_are_errors(tmp_path, cell):
    rows = [f"{200 + 10 * i},0.02,{(50 + i) * 1e-6},up" for i in range(8)]
    rows[1] = f"210,0.02,{cell},up"
    msg = _error(tmp_path, _sweep_text(rows=rows))
    assert "data.csv:5: column 'amplitude_m'" in msg and "finite" in msg


@pytest.mark.parametrize("freq", ["0", "-5"])
def test_non_positive_frequency(tmp_path, freq):
    rows = [f"{200 + 10 * i},0.02,{(50 + i) * 1e-6},up" for i in range(8)]
    rows[0] = f"{freq},0.02,5e-5,up"
    msg = _error(tmp_path, _sweep_text(rows=rows))
    assert "data.csv:4: column 'frequency_Hz'" in msg and "> 0" in msg


def test_negative_amplitude(tmp_path):
    rows = [f"{200 + 10 * i},0.02,{(50 + i) * 1e-6},up" for i in range(8)]
    rows[2] = "220,0.02,-1e-6,up"
    msg = _error(tmp_path, _sweep_text(rows=rows))
    assert "data.csv:6: column 'amplitude_m'" in msg and ">= 0" in msg


def test_non_increasing_time(tmp_path):
    text = "time_s,displacement_m\n" + "\n".join(f"{t},{1e-5}" for t in (0, 1e-4, 2e-4, 2e-4, 3e-4))
    msg = _error(tmp_path, text)
    assert "data.csv:5: column 'time_s'" in msg and "increase" in msg


def test_sweep_with_too_few_points(tmp_path):
    msg = _error(tmp_path, _sweep_text(n=MIN_SWEEP_POINTS - 1))
    assert "at least 5" in msg and "20 mA rms up sweep" in msg and "data.csv:4" in msg


def test_up_sweep_out_of_order(tmp_path):
    rows = [f"{200 + 10 * i},0.02,{(50 + i) * 1e-6},up" for i in range(8)]
    rows[4], rows[5] = rows[5], rows[4]
    msg = _error(tmp_path, _sweep_text(rows=rows))
    assert "data.csv:9: column 'frequency_Hz'" in msg and "measurement order" in msg


def test_bad_direction_word(tmp_path):
    rows = [f"{200 + 10 * i},0.02,{(50 + i) * 1e-6},up" for i in range(8)]
    rows[0] = "200,0.02,5e-5,sideways"
    msg = _error(tmp_path, _sweep_text(rows=rows))
    assert "column 'sweep'" in msg and "'up' or 'down'" in msg


def test_wrong_cell_count(tmp_path):
    rows = [f"{200 + 10 * i},0.02,{(50 + i) * 1e-6},up" for i in range(8)]
    rows[6] = "260,0.02,5e-5"
    msg = _error(tmp_path, _sweep_text(rows=rows))
    assert "data.csv:10" in msg and "expected 4 cells" in msg


def test_amplitude_in_micrometres_is_a_unit_slip_with_device(tmp_path):
    rows = [f"{200 + 10 * i},0.02,{50 + i},up" for i in range(8)]
    msg = _error(tmp_path, _sweep_text(rows=rows), paper_prototype())
    assert "coil height" in msg and "micrometre" in msg and "column 'amplitude_m'" in msg


@pytest.mark.parametrize("value, kilo", [(80.0, False), (2500.0, True)])
def test_kiloampere_drive_is_a_unit_slip_with_device(tmp_path, value, kilo):
    msg = _error(tmp_path, _sweep_text(value=value), paper_prototype())
    assert f"{value:g} A" in msg and ("kiloamperes" in msg) == kilo
    assert "milliampere" in msg and "column 'current_rms_A'" in msg


def test_implausible_values_only_warn_without_device(tmp_path, caplog):
    rows = [f"{200 + 10 * i},80,{50 + i},up" for i in range(8)]
    with caplog.at_level(logging.WARNING):
        f = read_measured(_write(tmp_path, _sweep_text(drive="current_rms_A", rows=rows)))
    assert len(f.warnings) == 2
    assert any("micrometre" in w for w in f.warnings) and any("milliampere" in w for w in f.warnings)
    assert all("no device file" in w for w in f.warnings)
    assert sum("no device file" in r.getMessage() for r in caplog.records) == 2


def test_set_without_device_warns(tmp_path, caplog):
    p = _write(tmp_path, _sweep_text())
    with caplog.at_level(logging.WARNING):
        s = read_measured_set([p])
    assert any("no device file given" in w for w in s.warnings)
    assert any("no device file given" in r.getMessage() for r in caplog.records)


def test_dropouts_and_outliers_are_ignored_with_warnings(tmp_path, caplog):
    f = np.linspace(200, 340, 15)
    a = 1e-5 / np.sqrt((1 - (f / 267) ** 2) ** 2 + (f / 267 / 13) ** 2)
    rows = [f"{f[i]},0.02,{a[i]},up" for i in range(15)]
    rows[3] = f"{f[3]},0.02,0,up"                     # dropout
    rows[13] = f"{f[13]},0.02,{a[13] * 6},up"         # isolated spike
    with caplog.at_level(logging.WARNING):
        m = read_measured(_write(tmp_path, _sweep_text(rows=rows)), paper_prototype())
    s = m.sweeps[0]
    assert not s.valid[3] and not s.valid[13] and s.valid.sum() == 13
    assert any("dropout" in w and "lines 7" in w for w in m.warnings)
    assert any("outlier" in w and "lines 17" in w for w in m.warnings)
    assert len([r for r in caplog.records if r.levelno == logging.WARNING]) == 2


def test_resonance_peak_and_jump_are_not_outliers(tmp_path):
    # a sharp peak and a Duffing-like drop: neighbours disagree, so nothing is flagged
    a = [10, 12, 15, 20, 30, 60, 90, 20, 12, 9, 8]
    rows = [f"{200 + 5 * i},0.02,{x * 1e-6},up" for i, x in enumerate(a)]
    m = read_measured(_write(tmp_path, _sweep_text(rows=rows)), paper_prototype())
    assert m.sweeps[0].valid.all() and not m.warnings


def test_ringdown_dropout_flagged_but_zero_crossing_kept(tmp_path):
    t = np.arange(200) * 1e-4
    x = 1e-4 * np.exp(-t * 30) * np.cos(2 * np.pi * 267 * t)
    x[0] = 1e-4
    x[57] = 0.0                                          # dropout inside same-sign data
    text = "time_s,displacement_m\n" + "\n".join(f"{float(t[i])!r},{float(x[i])!r}" for i in range(t.size))
    m = read_measured(_write(tmp_path, text))
    rd = m.ring_down
    assert not rd.valid[57] and rd.valid.sum() == 199
    assert any("dropout" in w for w in m.warnings)


def test_missing_file_and_empty_file(tmp_path):
    with pytest.raises(MeasuredDataError, match="no such data file"):
        read_measured(tmp_path / "nope.csv")
    with pytest.raises(MeasuredDataError, match="no header"):
        read_measured(_write(tmp_path, "# only a comment\n"))
    with pytest.raises(MeasuredDataError, match="no data rows"):
        read_measured(_write(tmp_path, "frequency_Hz,current_rms_A,amplitude_m\n"))


def test_different_drive_columns_across_files(tmp_path):
    a = _write(tmp_path, _sweep_text(), "a.csv")
    b = _write(tmp_path, _sweep_text(drive="force_peak_N", value=1e-4), "b.csv")
    with pytest.raises(MeasuredDataError, match="different drive columns"):
        read_measured_set([a, b])


def test_levels_group_across_files(tmp_path):
    a = _write(tmp_path, _sweep_text(value=0.01), "a.csv")
    b = _write(tmp_path, _sweep_text(value=0.03), "b.csv")
    c = _write(tmp_path, _sweep_text(value=0.01).replace(",up\n", ",down\n").replace(
        "\n2", "\n9"), "c.csv")
    s = read_measured_set([a, b], paper_prototype())
    assert s.levels() == pytest.approx([0.01 * math.sqrt(2), 0.03 * math.sqrt(2)])
    assert [s.level_index(x) for x in s.sweeps] == [0, 1]
    del c


@settings(deadline=None, derandomize=True, max_examples=40)
@given(hst.lists(hst.floats(1e-7, 5e-4, allow_nan=False), min_size=5, max_size=30))
def test_round_trip_of_valid_sweeps(amps):
    import tempfile
    from pathlib import Path

    rows = [f"{100 + i * 3.5!r},0.02,{a!r},up" for i, a in enumerate(amps)]
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "s.csv"
        p.write_text(_sweep_text(rows=rows))
        try:
            m = read_measured(p, paper_prototype())
        except MeasuredDataError as exc:      # too many spikes: refused loudly, not dropped
            assert "usable point" in str(exc)
            return
    s = m.sweeps[0]
    # every row is kept or, if flagged, reported: nothing silently dropped
    flagged = int((~s.valid).sum())
    reported = sum(int(w.split(" ignored ")[1].split(" ")[0]) for w in m.warnings)
    assert flagged == reported
    assert np.array_equal(s.amplitude_m, np.array(amps))


def test_time_series_spike_is_an_outlier_but_edges_and_peaks_are_not(tmp_path):
    t = np.arange(400) / (20 * 267.0)
    x = 1e-4 * np.sin(2 * np.pi * 267 * t + 0.3)
    x[123] += 5e-5                                       # a spike of half the amplitude
    text = "time_s,current_A,displacement_m\n" + "\n".join(
        f"{float(t[i])!r},{0.05 * math.sin(i)!r},{float(x[i])!r}" for i in range(t.size))
    m = read_measured(_write(tmp_path, text), paper_prototype())
    assert m.kind == "time_series"
    assert np.flatnonzero(~m.series.valid).tolist() == [123]
    assert any("outlier" in w and "lines 125" in w for w in m.warnings)


def test_declared_sensor_units_are_kept_and_said(tmp_path):
    """'# response_unit = ...' / '# drive_unit = ...' before the header: the set carries the units,
    a warning says the diagnosis works in them, two files may not disagree."""
    from resonator.diagnosis.measured import MeasuredDataError, read_measured_set

    rows = "\n".join(f"{200 + 5 * i},0.5,{1e-6 * (1 + i)},up" for i in range(6))
    a = tmp_path / "a.csv"
    a.write_text(f"# response_unit = strain\n# drive_unit: V\nfrequency_Hz,base_acceleration_peak_m_s2,amplitude_m,sweep\n{rows}\n")
    m = read_measured_set([a])
    assert m.units == {"response_unit": "strain", "drive_unit": "V"}
    assert any("declared in strain" in w and "works in strain" in w for w in m.warnings)
    b = tmp_path / "b.csv"
    b.write_text(f"# response_unit = V\nfrequency_Hz,base_acceleration_peak_m_s2,amplitude_m,sweep\n{rows}\n")
    with pytest.raises(MeasuredDataError, match="one unit per quantity"):
        read_measured_set([a, b])


def test_spike_at_a_resonance_is_flagged_by_the_other_direction(tmp_path):
    """A point ×10 at the resonance of a sharp peak: its neighbours disagree (the one-sweep rule
    cannot call it), but the down sweep at the same frequency and the neighbours agree."""
    from resonator.diagnosis.measured import read_measured_set

    f = np.linspace(250, 290, 21)
    a = 1e-5 / np.sqrt((1 - (f / 268) ** 2) ** 2 + (f / 268 / 40) ** 2)
    up = a.copy()
    i = int(np.argmin(np.abs(f - 270)))
    up[i] *= 10
    rows = [f"{f[k]},0.02,{up[k]},up" for k in range(f.size)] + [f"{f[k]},0.02,{a[k]},down" for k in
                                                                  range(f.size - 1, -1, -1)]
    p = tmp_path / "s.csv"
    p.write_text("frequency_Hz,current_rms_A,amplitude_m,sweep\n" + "\n".join(rows) + "\n")
    m = read_measured_set([p])
    s_up = next(s for s in m.sweeps if s.direction == "up")
    assert not s_up.valid[i] and s_up.valid.sum() == f.size - 1
    assert any("down sweep at the same frequency" in w and f"lines {i + 2}" in w for w in m.warnings)
    # a real hysteresis (the up sweep on the upper branch) is not an outlier
    up2 = a.copy()
    up2[8:12] *= 4
    rows = [f"{f[k]},0.02,{up2[k]},up" for k in range(f.size)] + [f"{f[k]},0.02,{a[k]},down" for k in
                                                                   range(f.size - 1, -1, -1)]
    p.write_text("frequency_Hz,current_rms_A,amplitude_m,sweep\n" + "\n".join(rows) + "\n")
    assert all(s.valid.all() for s in read_measured_set([p]).sweeps)


def test_series_outlier_loop_matches_the_greedy_reference():
    """The heap-based outlier loop flags exactly what 'remove the worst, recompute everything, repeat'
    flags (the reference below), spikes in clusters included."""
    from resonator.diagnosis.measured import plausibility as M

    rng = np.random.default_rng(3)
    t = np.arange(4000) / 40.0
    x = np.sin(2 * np.pi * t) * np.exp(-t / 60) + 1e-3 * rng.standard_normal(t.size)
    spikes = rng.choice(np.arange(10, t.size - 10), 40, replace=False)
    x[spikes] += rng.choice([-1, 1], spikes.size) * rng.uniform(0.5, 0.8, spikes.size)
    x[spikes[:5] + 1] += 0.5                  # neighbouring spikes
    _, got = M._series_flags(x)

    n = x.size
    y = x.copy()

    def dev_of(v):
        d = np.full(n, np.nan)
        d[2:-2] = np.abs(v[2:-2] - (-v[:-4] + 4.0 * v[1:-3] + 4.0 * v[3:-1] - v[4:]) / 6.0)
        return d

    dev = dev_of(y)
    sigma = 1.4826 * np.median(dev[np.isfinite(dev)])
    thresh = max(M.SERIES_OUTLIER_SIGMAS * sigma, M.SERIES_OUTLIER_FRACTION * np.max(np.abs(x)))
    ref = []
    for _ in range(n // 10):
        j = int(np.nanargmax(dev))
        if not dev[j] > thresh:
            break
        ref.append(j)
        y[j] = np.nan
        dev = dev_of(y)
    assert list(got) == sorted(ref)
    # (a pair of neighbouring spikes can leave a neighbour flagged instead; the greedy rule, not the loop)
    assert len(set(spikes) & set(got)) >= 0.8 * spikes.size


@pytest.mark.parametrize("text, words", [
    ("frequency_Hz;current_rms_A;amplitude_m\n250;0,02;1e-5\n", "separated by semicolons"),
    ("frequency_Hz\tcurrent_rms_A\tamplitude_m\n250\t0.02\t1e-5\n", "separated by tabs"),
    ("frequency_Hz,current_rms_A,amplitude_m\n250,0,02,0,00001\n", "decimal commas"),
])
def test_spreadsheet_exports_get_a_hint_naming_the_cause(tmp_path, text, words):
    path = tmp_path / "export.csv"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(MeasuredDataError, match=words):
        read_measured(path)


def _swapped_sweep(tmp_path, header):
    f = np.linspace(200.0, 350.0, 12)
    a = 1e-4 / np.sqrt((1 - (f / 270) ** 2) ** 2 + (f / 270 / 15) ** 2) / 1e3
    rows = [f"{x:.6g},0.02,{y:.6g},up" for x, y in zip(f, a)] + [f"{x:.6g},0.04,{2 * y:.6g},up" for x, y in zip(f, a)]
    return _write(tmp_path, header + "\n" + "\n".join(rows) + "\n")


@pytest.mark.parametrize("header, words", [
    ("amplitude_m,current_rms_A,frequency_Hz,sweep", "frequency_Hz and amplitude_m|two columns look exchanged"),
    ("frequency_Hz,amplitude_m,current_rms_A,sweep", "current_rms_A and amplitude_m look exchanged"),
])
def test_swapped_sweep_columns_are_named(tmp_path, header, words):
    p = _swapped_sweep(tmp_path, header)
    with pytest.raises(MeasuredDataError, match=words) as err:
        read_measured(p)
    assert str(err.value).startswith(f"{p}:1")


def test_swapped_time_and_displacement_are_named(tmp_path):
    t = np.arange(40) / 2000.0
    x = 1e-4 * np.exp(-20 * t) * np.cos(2 * np.pi * 250 * t)
    p = _write(tmp_path, "displacement_m,time_s\n" + "\n".join(f"{a:.6g},{b:.6g}" for a, b in zip(t, x)) + "\n")
    with pytest.raises(MeasuredDataError, match="time_s and displacement_m columns exchanged"):
        read_measured(p)
