"""Issue 20, results that read well: one warning line on every command, figures, pages at 420 px, result objects."""

from __future__ import annotations

import warnings

import pytest

from fwnav import cli
from fwnav.cli import main

COMMANDS = {
    "simulate": ["simulate", "--current-rms", "0.02", "--frequency", "267", "--duration", "0.01"],
    "sweep": ["sweep", "--current-rms", "0.02", "--f-start", "250", "--f-stop", "290", "--points", "3"],
    "efficiency": ["efficiency", "--current-rms", "0.02"],
    "reproduce": ["reproduce"],
    "diagnose": ["diagnose", "x.csv"],
    "table": ["table", "list"],
}


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_a_library_warning_is_one_warning_line_on_every_command(name, monkeypatch, capsys):
    """Item 9: a warning raised by the library inside any command is one `warning: ...` line on stderr,
    never Python's raw form with the source file, line number and the source line."""
    import importlib

    from emfield.errors import TableWarning

    module = importlib.import_module(f"fwnav.commands.{name}")

    def run(args):
        warnings.warn("near the edge of the table", TableWarning, stacklevel=1)
        warnings.warn("overflow in the fit", RuntimeWarning, stacklevel=1)   # numpy-style, not fwnav's own
        return 0

    monkeypatch.setattr(module, "run", run)
    argv = COMMANDS[name]
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 0, err
    assert err.splitlines() == ["warning: near the edge of the table", "warning: overflow in the fit"], err
    assert ".py:" not in err and "Warning:" not in err
    assert warnings.showwarning is not cli._show_warning


def test_kem_plot_of_one_table_has_its_x_axis():
    """Item 11: `table build --plot` (one curve) shows the x axis with tick labels on a visible axes."""
    import numpy as np

    from fwnav._figures import plot_kem

    s = np.linspace(-3e-3, 3e-3, 61)
    fig = plot_kem(s, {"per turn": -4e-3 * np.exp(-(s / 1e-3) ** 2)}, "per turn", 5.5e-4)
    fig.canvas.draw()
    visible = [ax for ax in fig.axes if ax.get_visible()]
    assert len(visible) == 1
    ax = visible[0]
    assert ax.get_xlabel().endswith("[mm]")
    ticks = [t.get_text() for t in ax.get_xticklabels() if t.get_visible() and t.get_text()]
    assert len(ticks) >= 3


def test_ringdown_models_are_drawn_as_envelopes(tmp_path, monkeypatch):
    """Item 11: each model is two smooth envelopes (maxima, minima), not one saw-tooth through all |extrema|.

    Half-cycle extrema of a decaying cosine with an offset alternate between e^{-t/τ} + c and
    −(e^{-t/τ} − c): one line through their magnitudes zigzags; each envelope decays monotonically."""
    from types import SimpleNamespace

    import numpy as np

    from fwnav.diagnosis_report import _fig_ringdown

    n = np.arange(40)
    t = n * 0.5 / 40.0
    ext = np.where(n % 2 == 0, 1.0, -1.0) * 1e-4 * np.exp(-t / 0.3) + 2e-6
    rd = SimpleNamespace(t_s=t, extrema_m=ext)
    model = SimpleNamespace(effects=("cubic_stiffness",),
                            fit=SimpleNamespace(raw=SimpleNamespace(blocks={("rd", 0): np.full(40, 0.01)})))
    d = SimpleNamespace(data=(), response_unit="m", plot_data={"setup": SimpleNamespace(prob=SimpleNamespace(ringdowns=[rd])),
                                   "baseline": model, "selected": model})
    captured = {}

    def keep(fig, out, name, caption, subdir="figures"):
        captured["fig"] = fig
        return name

    monkeypatch.setattr("fwnav.diagnosis_report.save_figure", keep)
    _fig_ringdown(d, tmp_path)
    lines = [ln for ln in captured["fig"].axes[0].get_lines() if ln.get_linestyle() in ("-", "--")]
    assert len(lines) == 4                               # two models × two envelopes
    for ln in lines:
        y = np.asarray(ln.get_ydata())
        assert len(y) == 20 and np.all(np.diff(y) < 0)   # each envelope decays: no saw-tooth


# --- item 5: diagnose in declared sensor units -------------------------------------------------------

def _sweep_csv(tmp_path, comments: str):
    rows = "".join(f"{30 + 0.5 * i},0.5,{1e-5 * (1 + i)},up\n" for i in range(8))
    p = tmp_path / "s.csv"
    p.write_text(comments + "frequency_Hz,base_acceleration_peak_m_s2,amplitude_m,sweep\n" + rows, encoding="utf-8")
    return p


def test_a_not_metres_comment_without_a_declaration_is_a_warning(tmp_path):
    from resonator.diagnosis.measured import read_measured

    p = _sweep_csv(tmp_path, "# rig notes\n# !! amplitude_m = peak STRAIN of the gauge, NOT metres\n")
    warned = [w for w in read_measured(p).warnings if "not in its SI unit" in w]
    assert len(warned) == 1 and "line 2" in warned[0] and "amplitude_m" in warned[0]
    assert "# response_unit = strain" in warned[0]
    declared = _sweep_csv(tmp_path, "# response_unit = strain\n# amplitude_m = strain, NOT metres\n")
    assert not [w for w in read_measured(declared).warnings if "not in its SI unit" in w]   # declared: no doubt
    plain = _sweep_csv(tmp_path, "# a clean SI file\n")
    assert not [w for w in read_measured(plain).warnings if "not in its SI unit" in w]


def test_units_derived_from_the_declared_response_unit():
    from resonator.diagnosis.common.parameters import gain_per_mass_unit, in_sensor_units, per_mass

    assert in_sensor_units("1/m²", "strain") == "1/strain²"
    assert in_sensor_units("N·s/m", "strain") == "N·s/strain" and in_sensor_units("mN/A", "strain") == "mN/A"
    # k_nl/m: N/m³ per kg is 1/(s²·m²); in strain, 1/(s²·strain²); the value is k_nl / m
    sym, value, unc, unit = per_mass("cubic_stiffness_N_per_m3", 3.8e6, 2.6e4, 6.78e-6, "strain")
    assert (sym, unit) == ("k_nl/m", "1/(s²·strain²)")
    assert value == pytest.approx(3.8e6 / 6.78e-6) and unc == pytest.approx(2.6e4 / 6.78e-6)
    assert gain_per_mass_unit("kg", "base_acceleration_peak_m_s2", "strain", "V") == "strain/(s²·V)"
    assert gain_per_mass_unit("kg", "base_acceleration_peak_m_s2") == "1"


def test_backbone_sentence_in_declared_units_and_two_digit_sigma():
    """A cubic spring's backbone f_pk = f_lin·(1 + c·A²): per strain² in strain, per mm² in metres."""
    import numpy as np

    from resonator.diagnosis.sweeps import _features as F

    f = np.linspace(30.0, 50.0, 401)
    levels = []
    for k, a0 in enumerate((5e-5, 1e-4, 1.5e-4, 2e-4)):
        shift = 5e7 * a0 ** 2        # Hz per strain² times the peak² (the data's own backbone)
        meas = a0 / (1 + ((f - 38.0 - shift) / 0.2) ** 2)
        base = a0 / (1 + ((f - 38.0) / 0.2) ** 2)
        levels.append((f"{0.5 * (k + 1):g} V", f, meas, base))
    strain = {d["feature"]: d for d in F.backbone(levels, 1e-7, "strain")}
    metre = {d["feature"]: d for d in F.backbone(levels, 1e-7, "m")}
    b = strain["backbone_shift_per_amplitude_squared"]
    assert b["unit"] == "Hz/strain²" and "Hz/strain²" in b["text"] and "mm²" not in b["text"]
    assert b["value"] == pytest.approx(5e7, rel=0.05)                     # the shift per amplitude² put in
    assert metre["backbone_shift_per_amplitude_squared"]["value"] == pytest.approx(5e7 * 1e-6, rel=0.05)
    top = strain["resonance_shift_largest_level"]["text"]
    assert "µstrain" in top and "^" not in top
    import re

    from emfield.units import parse_number

    sigma = parse_number(re.search(r"; (\S+) σ\)", top).group(1))
    assert sigma > 100 and float(f"{sigma:.2g}") == pytest.approx(sigma, rel=1e-12)   # 2 significant digits


def test_the_page_shows_sensor_units_per_mass_and_no_mass_unit():
    """The parameter table in declared units: k/m, R/m, k_nl/m per unit mass; no "mg" gain, no nominal mass."""
    from types import SimpleNamespace

    from fwnav.diagnosis_report import _param_rows

    params = {"stiffness_N_per_m": {"value": 0.386, "uncertainty": 1.9e-4, "unit": "N/strain"},
              "damping_N_s_per_m": {"value": 9.6e-6, "uncertainty": 1e-8, "unit": "N·s/strain"},
              "gain": {"value": 5.29e-7, "uncertainty": 2.5e-9, "unit": "kg·strain/(s²·V)"},
              "mass_kg": {"value": 6.78e-6, "uncertainty": 0.0, "unit": "kg", "fixed": True},
              "cubic_stiffness_N_per_m3": {"value": 3.75e6, "uncertainty": 3.0e4, "unit": "N/strain³"},
              "gain_per_mass": {"value": 0.078, "uncertainty": 3.6e-4, "unit": "strain/(s²·V)"},
              "cubic_over_linear_stiffness_per_m2": {"value": 9.71e6, "uncertainty": 8.1e4, "unit": "1/strain²"}}
    d = SimpleNamespace(data=({"units": {"response_unit": "strain", "drive_unit": "V"}},), response_unit="strain",
                        selected_candidate=SimpleNamespace(params=params))
    rows = {r["label"]: r for r in _param_rows(d)}
    text = " ".join(f"{r['label']} {r['value']} {r['unit']} {r['uncertainty']}" for r in rows.values())
    for bad in ("mg", "kg", "N/m", "1/m²", "Hz/mm²", "µm"):
        assert bad not in text, bad
    knl = next(r for label, r in rows.items() if "k_nl/m" in label)
    assert knl["unit"] == "1/(s²·strain²)" and knl["value"] == "5.53×10¹¹"     # 3.75e6 / 6.78e-6
    assert rows["gain per mass"]["unit"] == "strain/(s²·V)"


# --- item 13: results with a short repr, to_dict/to_json, summary() -----------------------------------

def _diagnosis():
    from resonator.diagnosis.diagnose import Candidate, Diagnosis

    p = {"stiffness_N_per_m": {"value": 19.1, "uncertainty": 0.02, "unit": "N/m",
                               "correlation": {"cubic_stiffness_N_per_m3": 0.62}},
         "cubic_stiffness_N_per_m3": {"value": 1.26e8, "uncertainty": 2.1e6, "unit": "N/m³",
                                      "correlation": {"stiffness_N_per_m": 0.62}},
         "mass_kg": {"value": 6.78e-6, "uncertainty": 0.0, "unit": "kg", "fixed": True}}
    base = Candidate((), (), {k: v for k, v in p.items() if k != "cubic_stiffness_N_per_m3"}, 900.0, 920.0, 950.0,
                     4e-6, (4e-6,), 3.9e-6, 3)
    sel = Candidate(("cubic_stiffness",), ("cubic_stiffness:hardening",), p, 120.0, 140.0, 130.0, 1e-6, (1e-6,),
                    1e-6, 4, decision={"code": "selected"})
    return Diagnosis(({"path": "s.csv", "kind": "frequency_sweep", "rows": 310, "warnings": [], "units": {}},),
                     base, (), (sel,), sel.labels, sel, 4.0, (4.0,), ("60 mA rms",), (), "", "cause", {}, (), {},
                     "ok", "1 candidate set fitted")


def test_diagnosis_repr_summary_and_json():
    import json

    import numpy as np

    d = _diagnosis()
    r = repr(d)
    assert r.startswith("Diagnosis(status='ok'") and "error_ratio=4" in r and "cubic_stiffness:hardening" in r
    assert len(r) < 300 and "array" not in r
    text = d.summary()
    assert "[[Parameters]]" in text and "[[Correlations]]" in text
    assert "C(cubic_stiffness_N_per_m3, stiffness_N_per_m) = +0.620" in text    # each pair once
    assert "cubic_stiffness_N_per_m3" in text and "+/- 2.1×10⁶" in text and "(1.7 %)" in text  # 2.1e6 / 1.26e8
    assert "mass_kg" in text and "(fixed)" in text
    assert d.success and json.loads(d.to_json())["selected"] == ["cubic_stiffness:hardening"]
    assert np.isclose(d.to_dict()["gain"], 4.0)


def test_design_result_repr_summary_and_json():
    import json

    import numpy as np

    from fwnav.design.evaluate import DesignTable
    from fwnav.design.search import SearchResult

    cols = {"design_id": np.array([0, 1, 2]), "feasible": np.array([True, True, False]),
            "eta_e": np.array([0.21, 0.316, 0.5]), "actuator_mass_kg": np.array([9e-6, 11e-6, 13e-6]),
            "input_power_W": np.array([4.2e-4, 3.686e-2, 1e-3]), "material": np.array(["copper", "aluminium", "copper"]),
            "turns": np.array([8, 8, 16]), "layers": np.array([1, 1, 2]), "wire_radius_m": np.array([4e-5, 4e-5, 6e-5])}
    res = SearchResult(DesignTable(cols), np.array([0, 1]), "grid", 0, 3, 0.0, 0, "in-process",
                       message="3 designs")
    r = repr(res)
    assert r.startswith("SearchResult(status='ok'") and "front=2" in r and "best_eta_e=0.316" in r
    d = json.loads(res.to_json())
    assert d["front_design_ids"] == [0, 1] and d["best"]["design_id"] == 1 and d["feasible"] == 2 and d["success"]
    text = res.summary()
    assert "36.9 mW" in text and "11 mg" in text and "80.0 µm wire" in text   # scaled, not 3.686e+04 uW
    assert "nan" not in text and "designs/s" not in text                          # a resumed run: no rate
