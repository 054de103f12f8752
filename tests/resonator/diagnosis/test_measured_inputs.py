"""Bad inputs of the measured-data reader (issue 23, items 6, 14, 15, 19): bounded reading, unit
declarations, levels in another unit, files given twice, numbers too large for the fits."""

from __future__ import annotations

import math
import os
import warnings

import numpy as np
import pytest

import resonator.diagnosis.measured.reader as M  # the module whose read bounds the reader uses
from emfield import paper_prototype
from emfield.errors import InputError
from resonator.diagnosis.measured import MeasuredDataError, read_measured, read_measured_set

HEADER = "frequency_Hz,current_rms_A,amplitude_m,sweep\n"
F_HZ = np.linspace(200.0, 350.0, 16)


def _linear_peak_m(f_Hz, i_rms):
    """Closed-form steady amplitude of the linear paper prototype (constant k_em at rest)."""
    m, k, r, kem = 6.78e-6, 19.1, 0.00085, 4.18911e-3
    w = 2 * math.pi * f_Hz
    return kem * i_rms * math.sqrt(2) / math.hypot(k - m * w * w, r * w)


def _levels(written, true=None, head="", f_scale=1.0):
    """Up sweeps of the linear prototype at the ``true`` levels, ``written`` in the current column."""
    rows = []
    for lw, lt in zip(written, true or written):
        rows += [f"{f * f_scale:.9g},{lw:g},{_linear_peak_m(f, lt):.9g},up" for f in F_HZ]
    return head + HEADER + "\n".join(rows) + "\n"


def _write(tmp_path, text, name="s.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


# -- item 6: bounded reading ------------------------------------------------------------------


def test_dev_zero_is_refused_before_any_read():
    if not os.path.exists("/dev/zero"):
        pytest.skip("no /dev/zero on this system")
    with pytest.raises(MeasuredDataError, match=r"^/dev/zero: is not a regular file"):
        read_measured("/dev/zero")


def test_fifo_is_refused_without_blocking(tmp_path):
    if not hasattr(os, "mkfifo"):
        pytest.skip("no FIFOs on this system")
    p = tmp_path / "pipe.csv"
    os.mkfifo(p)           # no writer: an open for reading would block forever
    with pytest.raises(MeasuredDataError, match=r"pipe\.csv: is not a regular file"):
        read_measured(p)


def test_binary_content_in_the_first_block_is_refused(tmp_path):
    p = tmp_path / "b.csv"
    p.write_bytes(HEADER.encode() + b"200,0.02,\x00\x01\x02,up\n")
    with pytest.raises(MeasuredDataError, match=r"b\.csv: binary content \(NUL bytes\) in its first 64 KiB"):
        read_measured(p)


def test_size_and_line_limits_name_the_file(tmp_path, monkeypatch):
    p = _write(tmp_path, _levels((0.02,)))
    size = p.stat().st_size
    monkeypatch.setattr(M, "MAX_DATA_FILE_BYTES", size - 1)
    with pytest.raises(MeasuredDataError, match=r"s\.csv: .* MiB is larger than the .* a data file may have"):
        read_measured(p)
    monkeypatch.setattr(M, "MAX_DATA_FILE_BYTES", size)
    monkeypatch.setattr(M, "MAX_DATA_LINES", 10)
    with pytest.raises(MeasuredDataError, match=r"s\.csv: 17 lines, more than the 10 a data file may have"):
        read_measured(p)
    monkeypatch.setattr(M, "MAX_DATA_LINES", 17)
    assert read_measured(p).rows == 16            # at the limits: read


# -- item 14: unit declarations ---------------------------------------------------------------


def test_a_unit_declared_twice_is_an_error_naming_both_lines(tmp_path):
    p = _write(tmp_path, _levels((0.02, 0.04), head="# response_unit = strain\n# note\n# response_unit = V\n"))
    with pytest.raises(MeasuredDataError, match=r"s\.csv:3: response_unit is declared twice \(strain on line 1, "
                                                r"V here\)"):
        read_measured(p)
    # the same value twice is no less ambiguous about which line the author edited
    p = _write(tmp_path, _levels((0.02,), head="# drive_unit = V\n# drive_unit: V\n"))
    with pytest.raises(MeasuredDataError, match="drive_unit is declared twice"):
        read_measured(p)


def test_one_level_in_milliamperes_is_named_with_its_lines(tmp_path):
    p = _write(tmp_path, _levels((0.02, 0.04, 60), (0.02, 0.04, 0.06)))
    with pytest.raises(MeasuredDataError) as err:
        read_measured_set([p])
    text = str(err.value)
    # the third level starts after the header (line 1) and 2 x 16 rows
    assert text.startswith(f"{p}:34: column 'current_rms_A': the 6e+04 mA rms level (lines 34–49)")
    assert "current_rms_A = 60 looks like milli-units" in text and "divide this level by 1000" in text


def test_two_levels_that_disagree_are_both_named(tmp_path):
    p = _write(tmp_path, _levels((0.02, 40), (0.02, 0.04)))
    with pytest.raises(MeasuredDataError, match=r"the levels .*20 mA rms and 4e\+04 mA rms disagree|"
                                                r"the levels 4e\+04 mA rms and 20 mA rms disagree"):
        read_measured_set([p])


def test_levels_over_three_decades_of_a_linear_device_are_accepted(tmp_path):
    # the drive changes 1000x, but so does the amplitude: the amplitude per drive agrees
    p = _write(tmp_path, _levels((1e-4, 1e-3, 1e-2, 1e-1)))
    data = read_measured_set([p])
    assert len(data.levels()) == 4


def test_a_band_far_from_the_device_resonance_is_refused(tmp_path):
    p = _write(tmp_path, _levels((0.02, 0.04), f_scale=1e7))
    with pytest.raises(MeasuredDataError, match=r"s\.csv:\d+: column 'frequency_Hz': the sweeps span 2e\+09 \.\. "
                                                r"3\.5e\+09 Hz, but the device's natural frequency .* 267\.1 Hz"):
        read_measured(p, paper_prototype())
    # without a device: read, with a warning naming the column
    f = read_measured(p)
    assert any("every frequency is above 1e+08 Hz" in w for w in f.warnings)
    # the paper's own band is accepted with the device
    assert read_measured(_write(tmp_path, _levels((0.02,)), "ok.csv"), paper_prototype()).rows == 16


# -- item 15: one file twice, numbers too large -------------------------------------------------


def test_the_same_file_twice_is_an_error(tmp_path):
    p = _write(tmp_path, _levels((0.02, 0.04)))
    with pytest.raises(MeasuredDataError, match=r"s\.csv: the same file is given twice; each measurement counts once"):
        read_measured_set([p, p])
    (tmp_path / "link.csv").symlink_to(p)
    with pytest.raises(MeasuredDataError, match=r"link\.csv: the same file is given twice \(as .*s\.csv\)"):
        read_measured_set([p, tmp_path / "link.csv"])
    q = _write(tmp_path, p.read_text(), "copy.csv")
    with pytest.raises(MeasuredDataError, match=r"copy\.csv: the same contents as .*s\.csv \(a copy"):
        read_measured_set([p, q])


def test_numbers_up_to_the_bound_are_read(tmp_path):
    text = "time_s,displacement_m\n" + "".join(f"{1.7e18 + 1024 * i!r},{1e30 * (-1) ** i}\n" for i in range(20))
    assert read_measured(_write(tmp_path, text, "r.csv")).rows == 20


def test_two_different_files_are_both_read(tmp_path):
    p = _write(tmp_path, _levels((0.02,)), "a.csv")
    q = _write(tmp_path, _levels((0.04,)), "b.csv")
    data = read_measured_set([p, q])
    assert [f.path for f in data.files] == [str(p), str(q)] and data.files[0].sha256 != data.files[1].sha256


@pytest.mark.parametrize("cell", ["1e308", "-1e91", "1.7976931348623157e308", "2e30"])
def test_a_huge_number_is_one_error_without_numpy_warnings(tmp_path, cell):
    rows = _levels((0.02,)).splitlines()
    parts = rows[5].split(",")
    parts[2] = cell
    rows[5] = ",".join(parts)
    p = _write(tmp_path, "\n".join(rows) + "\n")
    with warnings.catch_warnings():
        warnings.simplefilter("error")           # a RuntimeWarning would fail here
        with pytest.raises(MeasuredDataError, match=r"s\.csv:6: column 'amplitude_m': expected a number of magnitude "
                                                    r"at most 1e\+30"):
            read_measured(p)


# -- item 19: API misuse ----------------------------------------------------------------------


@pytest.mark.parametrize("paths", ["good.csv", b"good.csv"])
def test_read_measured_set_of_a_single_string_is_a_type_error(paths):
    with pytest.raises(TypeError, match=r"read_measured_set: paths expected a sequence of file paths, got the single"):
        read_measured_set(paths)


def test_read_measured_set_items_must_be_paths():
    with pytest.raises(TypeError, match=r"read_measured_set: paths expected str or Path items, got int 3"):
        read_measured_set([3])
    with pytest.raises(InputError):               # also an InputError: the CLI exits 2 on it
        read_measured_set(7)
