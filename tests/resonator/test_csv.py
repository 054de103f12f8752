"""The one CSV writer: exact numbers, the csv module's quoting, comments, and no half-written file."""

import csv
import io
import math
import os
import stat

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from resonator.csvwriter import TIME_SERIES_COLUMNS, Indexed, csv_text, write_csv

_TEXT = st.text(alphabet=st.characters(blacklist_categories=("Cs",), blacklist_characters="\r"), max_size=8)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.floats(allow_nan=False), st.integers(-2**62, 2**62), _TEXT), max_size=12))
def test_cells_read_back_exactly_as_the_csv_module_writes_them(rows):
    columns = {"x_m": np.array([r[0] for r in rows], dtype=float), "n": np.array([r[1] for r in rows], dtype=np.int64),
               "label": np.array([r[2] for r in rows], dtype=object)}
    text = csv_text(columns)
    ref = io.StringIO()
    w = csv.writer(ref, lineterminator="\n")
    w.writerow(columns)
    w.writerows([(repr(a), str(b), c) for a, b, c in rows])
    assert text == ref.getvalue()
    back = list(csv.reader(io.StringIO(text, newline="")))[1:]
    assert [float(r[0]) for r in back] == [r[0] for r in rows]
    assert all(math.copysign(1.0, float(b[0])) == math.copysign(1.0, r[0]) for b, r in zip(back, rows))
    assert [(int(b[1]), b[2]) for b in back] == [(r[1], r[2]) for r in rows]


# Cells the vectorised formatter must get exactly right: zeros of both signs, NaN, infinities,
# subnormal and extreme magnitudes, decimal ties and near-ties, powers of ten and their neighbours.
_POWERS = 10.0 ** np.arange(-300, 301, 7)
_HARD = np.concatenate([[0.0, -0.0, np.nan, np.inf, -np.inf, 5e-324, 2.2250738585072014e-308, 1.7976931348623157e308,
                         -1e-300, 0.5, 1.5, 2.5, -2.5, 0.125, 9.99999999995, 9.9999999995, 99999999995.0, 1e22, 1e23,
                         1e-5, 9.999999999949999e-5, 0.00005, 4.9999999999e-11, 2.0 ** 40, 123456.789, -0.0275],
                        _POWERS, np.nextafter(_POWERS, 0.0), np.nextafter(_POWERS, np.inf)])
_FLOAT_FORMATS = ("%.10e", "%.10f", "%.10g", "%.3e", "%.0e", "%.0f", "%.2f", "%.6g", "%.0g", "%.11e", "%.12g", "%.15f")


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(), max_size=40), st.sampled_from(_FLOAT_FORMATS), st.booleans())
def test_vectorised_cells_are_the_printf_text(xs, fmt, repeated):
    """Cells built by array arithmetic equal Python's %-format of each value, byte for byte
    (also for a column given as Indexed(values, rows), formatted once per value)."""
    x = np.concatenate([np.array(xs, dtype=float), _HARD])
    column = x
    if repeated:
        rows = np.tile(np.arange(x.size), 3)[::-1]
        column, x = Indexed(x, rows), x[rows]
    k = np.arange(x.size) - 7
    side = np.array(["up", "down"])[np.arange(x.size) % 2]
    text = csv_text({"x": column, "k": k, "s": side}, {"x": fmt})
    assert text == "x,k,s\n" + "".join(f"{fmt % v},{i},{t}\n" for v, i, t in zip(x.tolist(), k.tolist(), side.tolist()))
    assert csv_text({"x": column}, {"x": fmt}, nan="") == "x\n" + "".join(
        ("" if v != v else fmt % v) + "\n" for v in x.tolist())


def test_formats_nan_text_comments_and_empty_tables():
    cols = {"f_Hz": np.array([250.0, np.nan]), "ok": np.array([True, False]), "name": np.array(["up", "down"])}
    assert csv_text(cols, {"f_Hz": "%.3e"}, comments=("first", "two\nlines")) == (
        "# first\n# two\n# lines\nf_Hz,ok,name\n2.500e+02,1,up\nnan,0,down\n")
    assert csv_text(cols, nan="").splitlines()[2] == ",0,down"
    assert csv_text(cols, "%s") .splitlines()[1] == "250.0,True,up"
    assert csv_text({"a_s": np.empty(0), "b_m": np.empty(0)}) == "a_s,b_m\n"
    assert csv_text({"a_s": Indexed(np.array([0.1, 2.0]), np.array([1, 0, 1])), "t": ["x", "y,z", "w"]}) == (
        'a_s,t\n2.0,x\n0.1,"y,z"\n2.0,w\n')        # %r and quoted text: the per-cell path
    assert csv_text({"t": ["a\rb"]}) == 't\n"a\rb"\n'     # a bare CR would end the row for a reader
    with pytest.raises(ValueError, match="different lengths"):
        csv_text({"a_s": np.zeros(2), "b_m": np.zeros(3)})
    with pytest.raises(ValueError, match="one-dimensional"):
        csv_text({"a_s": np.zeros((2, 2))})


def test_write_is_atomic_with_the_usual_permissions(tmp_path, monkeypatch):
    path = tmp_path / "t.csv"
    write_csv(path, {"time_s": np.arange(3.0)})
    assert path.read_text() == "time_s\n0.0\n1.0\n2.0\n"
    mask = os.umask(0)
    os.umask(mask)
    assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~mask

    class Boom(Exception):
        pass

    def fail(fd, mode):                     # a partial file, then the disk "fails"
        os.write(fd, b"time_")
        os.close(fd)
        raise Boom()

    import resonator.csvwriter as csv_module
    monkeypatch.setattr(csv_module, "open", fail, raising=False)   # the module's open of the temporary
    with pytest.raises(Boom):
        write_csv(path, {"time_s": np.arange(5.0)})
    assert path.read_text() == "time_s\n0.0\n1.0\n2.0\n"   # the old file, whole
    assert sorted(p.name for p in tmp_path.iterdir()) == ["t.csv"]


def test_simulated_time_series_is_read_as_measured_data(tmp_path):
    from resonator.diagnosis.measured import read_measured
    from resonator.simulate import SimulationResult

    t = np.linspace(0.0, 1e-2, 50)
    z = 1e-5 * np.sin(2 * np.pi * 267.0 * t)
    res = SimulationResult(time_s=t, displacement_m=z, velocity_m_per_s=z, current_A=0.06 * np.cos(2 * np.pi * 267.0 * t),
                           voltage_V=0.1 * np.ones_like(t), kem_N_per_A=z, force_N=z, energy_J={}, drive_mode="current",
                           method="rk4", steps=49, rejected_steps=0, status="ok", message="", model=None)
    path = res.to_csv(tmp_path / "sim.csv")
    assert path.read_text().splitlines()[0] == ",".join(TIME_SERIES_COLUMNS)
    series = read_measured(path).series
    assert np.allclose(series.displacement_m, z, rtol=1e-9, atol=0.0)
    assert series.voltage_V is not None and series.drive_column == "current_A"
