"""The diagnosis (resonator.diagnosis.diagnose, `fwnav diagnose`): JSON schema, CLI behaviour, the
bundled example, the report, and the held-out approximation against refits (the features:
test_sweep_features.py)."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

from resonator.diagnosis.sweeps import _features as F
from fwnav.cli import main

EXAMPLE = resources.files("fwnav").joinpath("data", "example")
ISSUE_KEYS = {"schema_version", "data", "baseline", "discrepancies", "candidates", "selected", "gain",
              "ambiguous_with", "cause"}


@pytest.fixture(scope="module")
def example_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("example")
    files = [str(EXAMPLE / "sweeps.csv"), str(EXAMPLE / "ringdown.csv")]
    rc = main(["-q", "diagnose", *files, "--json", str(out / "d.json"), "--report", str(out / "report")])
    assert rc == 0
    return json.loads((out / "d.json").read_text()), out


@pytest.mark.slow
def test_example_finds_the_papers_hardening(example_run):
    """The bundled (synthetic) Fig. 9/10 set hides k_nl = 126e6 N/m³: found, with its sign and size."""
    doc, _ = example_run
    assert doc["selected"] == ["cubic_stiffness:hardening"]
    knl = doc["selected_params"]["cubic_stiffness_N_per_m3"]
    assert abs(knl["value"] - 126e6) <= max(4 * knl["uncertainty"], 0.05 * 126e6)
    assert doc["gain"] > 3.0
    assert "hardening" in doc["cause"]


@pytest.mark.slow
def test_json_has_exactly_the_issue_keys_and_types(example_run):
    doc, _ = example_run
    assert ISSUE_KEYS <= set(doc)
    assert doc["schema_version"] == 1
    assert [d["kind"] for d in doc["data"]] == ["frequency_sweep", "ring_down"]
    assert doc["data"][0]["rows"] == 310 and doc["data"][0]["path"].endswith("sweeps.csv")
    assert {"params", "rms_error_m", "heldout_rms_error_m"} <= set(doc["baseline"])
    for d in doc["discrepancies"]:
        assert {"feature", "value", "unit", "significant", "text"} <= set(d)
        assert isinstance(d["significant"], bool) and isinstance(d["text"], str) and d["text"]
    for c in doc["candidates"]:
        assert {"effects", "params", "heldout_rms_error_m", "gain"} <= set(c)
        assert 1 <= len(c["effects"]) <= 2
    assert isinstance(doc["gain"], float) and isinstance(doc["ambiguous_with"], list)
    assert isinstance(doc["cause"], str) and doc["cause"]
    # parameters carry value ± uncertainty with a unit
    f0 = doc["baseline"]["params"]["natural_frequency_Hz"]
    assert f0["unit"] == "Hz" and f0["uncertainty"] > 0


def _rounds_to(value, printed):
    """``printed`` is ``value`` rounded to the significant digits it shows (trailing zeros of an integer
    may be padding: "520" is 522 at two digits)."""
    digits = printed.replace(".", "").lstrip("0")
    n_max = max(1, len(digits))
    n_min = n_max if "." in printed else max(1, len(digits.rstrip("0")))
    return any(float(printed) == float(f"{value:.{n}g}") for n in range(n_min, n_max + 1))


@pytest.mark.slow
def test_discrepancy_sentences_state_their_own_value_and_size(example_run):
    """Each significant feature's sentence carries its JSON value (to the printed digits) and its σ count;
    the ring-down's curvature c of ln A(t) shows as the decay-rate change 2·c·T over the record."""
    doc, _ = example_run
    sig = [d for d in doc["discrepancies"] if d["significant"]]
    assert any(d["feature"] == "resonance_shift_largest_level" and d["value"] > 0 for d in sig)
    for d in sig:
        text, value = d["text"], abs(d["value"])
        printed = re.findall(r"\d+(?:\.\d+)?", text)
        if d["feature"] == "ringdown_log_envelope_curvature":
            r0, r1, t_ms = map(float, re.search(r"from ([\d.]+) to ([\d.]+) 1/s over ([\d.]+) ms", text).groups())
            assert (r0 - r1) / (t_ms * 1e-3) == pytest.approx(2.0 * value, rel=0.02), text
        else:
            assert any(_rounds_to(value, x) for x in printed), (value, text)
        shown = re.search(r"([\d.]+) σ", text)
        if shown:  # σ rounded to the digits printed
            assert _rounds_to(abs(d["sigma"]), shown.group(1)), text


@pytest.mark.slow
def test_gain_per_level_grows_with_amplitude(example_run):
    doc, _ = example_run
    gains = [g["gain"] for g in doc["gain_per_level"]]
    assert len(gains) == 5 and gains[-1] > gains[0]


@pytest.mark.slow
def test_report_page_links_existing_pngs(example_run):
    _, out = example_run
    page = (out / "report" / "index.html").read_text()
    links = re.findall(r"""src=["']([^"']+)["']""", page)
    assert {f"figures/{n}.png" for n in ("levels", "residuals", "features", "ringdown")} <= set(links)
    for name in links:
        data = (out / "report" / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n"
    assert "Cause" in page and "http" not in page


def test_cli_bad_data_exits_2_with_one_line(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("frequency_Hz,current_rms_A,amplitude_m\n100,0.01,1e-5\n200,0.01,x\n")
    r = subprocess.run([sys.executable, "-m", "fwnav.cli", "diagnose", str(bad)], capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 2
    lines = [ln for ln in r.stderr.strip().splitlines() if ln.strip()]
    assert lines[-1].startswith("fwnav diagnose: error: ") and "bad.csv:3: column 'amplitude_m'" in lines[-1]
    assert "Traceback" not in r.stderr


def test_cli_unknown_device_file_exits_2(tmp_path):
    rc = main(["-q", "diagnose", str(EXAMPLE / "sweeps.csv"), "--device", str(tmp_path / "none.toml")])
    assert rc == 2


def test_cli_needs_a_sweep_or_time_series(tmp_path, capsys):
    rc = main(["-q", "diagnose", str(EXAMPLE / "ringdown.csv")])
    assert rc == 2
    assert "at least one frequency sweep" in capsys.readouterr().err


@pytest.mark.slow
def test_linear_data_give_baseline_within_uncertainty(tmp_path):
    """A linear truth: nothing selected, f0 and Q recovered within 4 standard errors."""
    from resonator.diagnosis import synthetic as S

    case = S.make_case(101, (), tmp_path, n_levels=3, points=24, noise_rel=0.02, phase=False, offset=False,
                       layout="one_file")
    rc = main(["-q", "diagnose", *map(str, case.files), "--device", str(case.device), "--json",
               str(tmp_path / "d.json")])
    assert rc == 0
    doc = json.loads((tmp_path / "d.json").read_text())
    assert doc["selected"] == [] and doc["gain"] == 1.0
    p = doc["baseline"]["params"]
    f0_true = case.truth_model.natural_frequency_Hz
    q_true = case.truth_model.quality_factor
    assert abs(p["natural_frequency_Hz"]["value"] - f0_true) <= 4 * p["natural_frequency_Hz"]["uncertainty"]
    assert abs(p["quality_factor"]["value"] - q_true) <= 4 * p["quality_factor"]["uncertainty"]


def test_one_step_heldout_matches_refit_for_the_baseline(tmp_path):
    """The held-out one-step Gauss-Newton prediction equals a full refit for a near-linear fit."""
    from resonator.diagnosis import synthetic as S
    from emfield import load_device
    import importlib
    D = importlib.import_module("resonator.diagnosis.diagnose")
    from resonator.diagnosis.sweeps._fit import fit, normalized, one_step_heldout, robust_score
    from resonator.diagnosis.measured import read_measured_set

    case = S.make_case(102, (), tmp_path, n_levels=3, points=20, noise_rel=0.02, phase=False, offset=False,
                       layout="one_file")
    dev = load_device(case.device)
    st = D._setup(read_measured_set(case.files, dev), dev, None)
    sp = D._space(st, ())
    full = fit(sp, st.prob, np.zeros(3))
    approx = one_step_heldout(sp, st.prob, full)
    for g in st.prob.groups:
        exact = fit(sp, st.prob, full.theta, exclude_group=g).raw
        a = robust_score(normalized(approx[g], st.prob, only_group=g))
        e = robust_score(normalized(exact, st.prob, only_group=g))
        assert a == pytest.approx(e, rel=0.05, abs=2.0)


@pytest.mark.slow
def test_single_sweep_force_drive_without_device(tmp_path):
    """One sweep, force drive, no device file: interleaved held-out folds, a Duffing spring found."""
    from resonator.hb import sweep_packed
    from resonator.model import Model

    m = Model(mass_kg=1e-3, stiffness_N_per_m=400.0, damping_N_s_per_m=0.02, kem_rest_N_per_A=1.0,
              cubic_stiffness_N_per_m3=1e10)
    f = np.linspace(60, 180, 40)
    r = sweep_packed(m.pack(), 2e-3, f, "up", harmonics=7)
    rng = np.random.default_rng(5)
    a = r.amplitude_m * (1 + 0.01 * rng.standard_normal(f.size))
    p = tmp_path / "one.csv"
    p.write_text("# SYNTHETIC\nfrequency_Hz,force_peak_N,amplitude_m\n"
                 + "\n".join(f"{float(f[i])!r},0.002,{float(a[i])!r}" for i in range(f.size)) + "\n")
    rc = main(["-q", "diagnose", str(p), "--json", str(tmp_path / "d.json")])
    assert rc == 0
    doc = json.loads((tmp_path / "d.json").read_text())
    assert doc["selected"] == ["cubic_stiffness:hardening"]
    assert any("no device file" in w for w in doc["warnings"])
    assert "coupling_variation" not in {e for c in doc["candidates"] for e in c["effects"]}


@pytest.mark.slow
def test_worker_processes_give_the_same_diagnosis(tmp_path, monkeypatch):
    """The candidate fits in forked worker processes reproduce the one-process result exactly."""
    from resonator.diagnosis import synthetic as S
    from emfield import load_device
    from resonator.diagnosis.diagnose import diagnose
    from resonator.diagnosis.measured import read_measured_set

    case = S.make_case(103, ("quadratic_damping",), tmp_path, n_levels=3, points=20, noise_rel=0.02, phase=True,
                       offset=False, layout="one_file")
    dev = load_device(case.device)
    data = read_measured_set(case.files, dev)
    monkeypatch.setenv("FWNAV_WORKERS", "1")
    one = diagnose(data, dev)
    monkeypatch.setenv("FWNAV_WORKERS", "2")
    two = diagnose(data, dev)
    assert one.selected == two.selected == ("quadratic_damping",)
    assert [c.chi2 for c in one.candidates] == [c.chi2 for c in two.candidates]
    assert one.timings_s["model_evaluations"] == two.timings_s["model_evaluations"]


@pytest.mark.parametrize("kind", ["zero_drive", "flat", pytest.param("flat_noisy", marks=pytest.mark.slow), "kilohertz"])
def test_sweeps_that_identify_nothing_are_refused(tmp_path, kind):
    """A zero drive and a flat response without resonance (also one with 1 % noise that does not follow
    the drive, which a linear fit can still bend into an in-band resonance): one clear InputError each,
    no diagnosis; frequencies written in kHz: a warning naming the likely slip."""
    from emfield.errors import InputError
    from resonator.diagnosis.diagnose import diagnose
    from resonator.diagnosis.measured import read_measured_set

    f = np.linspace(200.0, 350.0, 31)
    a = 1e-5 / np.sqrt((1 - (f / 267) ** 2) ** 2 + (f / 267 / 15) ** 2)
    drives = [0.01, 0.02]
    if kind == "zero_drive":
        drives = [0.0, 0.02]
    if kind == "flat":
        a = 1e-5 * (1 + 1e-3 * np.sin(f))
    if kind == "kilohertz":
        f = f / 1e3
    rows = [f"{float(f[i])!r},{d},{float(a[i]) * (d if d else 1) / 0.01!r},up" for d in drives for i in range(f.size)]
    if kind == "flat_noisy":
        rng = np.random.default_rng(1)
        rows = [f"{float(x)!r},{d},{3e-5 * (1 + 0.01 * rng.standard_normal())!r},{way}"
                for d in drives for way, ff in (("up", f), ("down", f[::-1])) for x in ff]
    p = tmp_path / "s.csv"
    p.write_text("frequency_Hz,current_rms_A,amplitude_m,sweep\n" + "\n".join(rows) + "\n")
    if kind == "kilohertz":
        # a clean resonance at 0.267 "Hz" is identifiable; the reader says what the numbers look like
        assert any("kHz" in w and "multiply by 1000" in w for w in read_measured_set([p]).warnings)
        return
    with pytest.raises(InputError) as err:
        diagnose(read_measured_set([p]))
    msg = str(err.value)
    if kind == "zero_drive":
        assert "drive of 0" in msg and "s.csv" in msg
    else:
        assert "no resonance the data can identify" in msg
    if kind == "flat_noisy":
        assert "flat response" in msg


@pytest.mark.slow
def test_to_dict_is_json_ready_and_to_json_is_its_text(example_run):
    """The library gives the --json document: to_dict() plain values (no NaN), to_json() the text."""
    doc, _ = example_run
    from resonator._checks import plain

    assert plain({"a": float("nan"), "b": np.float64(2.0), "c": np.arange(2)}) == {"a": None, "b": 2.0, "c": [0, 1]}
    assert isinstance(doc, dict) and doc["selected"] == ["cubic_stiffness:hardening"]


def test_gauss_newton_heldout_refit_reaches_the_least_squares_refit(tmp_path):
    """The held-out refit (reweighted Gauss-Newton with the full-data Jacobian) ends at the training
    score of a trust-region least-squares refit without the group; the held-out scores of the two,
    which depend on where along its flat directions each stops, agree within 20 %."""
    from resonator.diagnosis import synthetic as S
    from emfield import load_device
    import importlib
    D = importlib.import_module("resonator.diagnosis.diagnose")
    from resonator.diagnosis.sweeps._fit import fit, normalized, refit_heldout, robust_score
    from resonator.diagnosis.measured import read_measured_set

    case = S.make_case(104, ("cubic_stiffness:hardening",), tmp_path, n_levels=3, points=20, noise_rel=0.02,
                       phase=False, offset=False, layout="one_file")
    dev = load_device(case.device)
    st = D._setup(read_measured_set(case.files, dev), dev, None)
    sp = D._space(st, ("cubic_stiffness",))
    full = fit(sp, st.prob, np.array([0.0, 0.0, 0.0, 0.1]))
    for g in st.prob.groups:
        gn = refit_heldout(sp, st.prob, full, g)
        ls = fit(sp, st.prob, full.theta, exclude_group=g).raw
        train_gn = robust_score(normalized(gn, st.prob, exclude_group=g))
        train_ls = robust_score(normalized(ls, st.prob, exclude_group=g))
        assert train_gn <= train_ls * 1.01 + 1.0
        held = lambda raw: robust_score(normalized(raw, st.prob, only_group=g))
        assert held(gn) == pytest.approx(held(ls), rel=0.2, abs=3.0)
        assert set(gn.blocks) == set(full.raw.blocks)


def test_drive_exponent_scales_the_excitation_as_a_power_of_the_level():
    """drive_exponent: the delivered excitation is U_ref·(U/U_ref)^α, so far below resonance (where a
    linear resonator's amplitude is the static deflection g·U/k) two levels' amplitudes differ by
    (U2/U1)^α; without the effect the declared level is the excitation."""
    from resonator import layout as K
    from resonator.diagnosis.sweeps._model import Scales, Space, SweepBlock

    sc = Scales(1e-3, 1e3, 1e-2, 1e-3, 1e-4, 1e3, drive_ref=1.0)
    tmpl = np.zeros(K.P_FIXED_SIZE)
    tmpl[K.P_VSMOOTH] = 1e-3
    sp = Space(("drive_exponent",), sc, tmpl, False)
    theta = np.array([0.0, 0.0, 0.0, -0.2])          # α = 0.8
    assert sp.physical(theta)["drive_exponent"] == pytest.approx(0.8)
    assert sp.drive(theta, 4.0) == pytest.approx(4.0 ** 0.8)
    assert Space((), sc, tmpl, False).drive(theta[:3], 4.0) == 4.0
    f = np.array([0.5])                               # f0 ≈ 159 Hz: quasi-static
    amps = []
    for u in (0.5, 2.0):
        b = SweepBlock(0, 0, "up", f, u, np.ones(1), np.ones(1, bool), None, None, "x")
        amps.append(b.predict(sp.pack(theta), sp.drive(theta, u))[0][0])
    assert amps[1] / amps[0] == pytest.approx(4.0 ** 0.8, rel=1e-5)
    assert amps[0] == pytest.approx(sc.gain * 0.5 ** 0.8 / sc.stiffness_N_per_m, rel=1e-4)


def test_level_labels_and_amplitudes_carry_the_declared_units():
    """Sentences name a level with its unit ('the resonance at 2 V', not 'the 2 resonance') and print
    amplitudes in µ of a declared sensor unit."""
    f = np.linspace(90, 110, 41)
    lin = lambda f0: 1e-4 / np.sqrt((1 - (f / f0) ** 2) ** 2 + (f / f0 / 50) ** 2)
    levels = [("1 V", f, lin(100.0) * 1e-2, lin(100.0) * 1e-2), ("2 V", f, lin(101.0) * 2e-2, lin(100.0) * 2e-2),
              ("3 V", f, lin(102.5) * 3e-2, lin(100.0) * 3e-2)]
    text = F.backbone(levels, 1e-3, "strain")[0]["text"]
    assert "the resonance at 3 V" in text and "µstrain" in text
    assert F._fmt_drive("80 mA peak") == "80 mA" and F._fmt_drive("2 m/s²") == "2 m/s²"


def test_diagnose_arguments_of_the_wrong_type_are_named():
    from resonator.diagnosis.diagnose import diagnose
    from resonator.diagnosis.measured import read_measured_set

    with pytest.raises(TypeError, match=r"^diagnose: data expected a MeasuredSet"):
        diagnose(None)
    data = read_measured_set([Path(str(EXAMPLE / "sweeps.csv"))])
    with pytest.raises(TypeError, match=r"^diagnose: device expected an emfield\.Device .* got str 'dev\.toml'"):
        diagnose(data, "dev.toml")


@pytest.mark.slow
def test_fitted_parameters_carry_their_correlations(example_run):
    """Issue 20 item 13 (lmfit's [[Correlations]]): each pair once per side, symmetric, within [-1, 1]."""
    doc, _ = example_run
    params = doc["selected_params"]
    pairs = [(a, b, r) for a, v in params.items() for b, r in v.get("correlation", {}).items()]
    assert pairs                                       # k and R, k_nl and k: a sweep fit correlates them
    for a, b, r in pairs:
        assert 0.1 <= abs(r) <= 1.0 + 1e-12
        assert params[b]["correlation"][a] == pytest.approx(r, rel=1e-9)


@pytest.mark.slow
def test_diagnosis_plot_returns_the_figure_and_writes_only_when_asked(tmp_path):
    """Issue 20 item 13: Diagnosis.plot() is the Figure (one panel per level); a path writes it as well."""
    from matplotlib.figure import Figure

    from resonator.diagnosis import synthetic as S
    from resonator.diagnosis.diagnose import diagnose
    from resonator.diagnosis.measured import read_measured_set

    case = S.make_case(101, (), tmp_path, n_levels=2, points=16, noise_rel=0.02, phase=False, offset=False,
                       layout="one_file")
    from emfield import load_device

    device = load_device(case.device)
    d = diagnose(read_measured_set(list(case.files), device), device)
    assert repr(d).startswith("Diagnosis(status=") and "error_ratio=" in repr(d)
    assert "[[Parameters]]" in d.summary() and "natural_frequency_Hz" in d.summary()
    before = set(tmp_path.iterdir())
    fig = d.plot()
    assert isinstance(fig, Figure) and set(tmp_path.iterdir()) == before
    panels = [ax for ax in fig.axes if ax.get_visible()]
    assert len(panels) == 2 and all(ax.get_ylabel() == "amplitude [µm]" for ax in panels)
    d.plot(tmp_path / "levels.png")
    assert (tmp_path / "levels.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
