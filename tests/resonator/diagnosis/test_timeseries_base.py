"""Time series beyond the forced spring-mass (issue 19, item 7): base-excited records (base
acceleration in, position relative to the base out), an asymmetric magnetic spring k2·x², short
records, free decays, and a closed-loop stage with Coulomb friction through the CLI.

The harvester records come from :func:`resonator.diagnosis.synthetic.make_base_excited_record`
(solve_ivp of m·x'' + R·x' + k·x + k2·x² = −m·a_base, camera and accelerometer noise); the
generator is checked here against the closed-form steady state of the linear oscillator.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from emfield.errors import InputError
from fwnav.cli import main
from resonator.diagnosis.measured import MeasuredDataError, read_measured
from resonator.diagnosis.synthetic import make_base_excited_record, make_stage_record
from resonator.diagnosis.timeseries import diagnose_timeseries


def _ratio_truth(r) -> float:
    return r.truth["quadratic_stiffness_N_per_m2"] / r.truth["stiffness_N_per_m"]


def test_harvester_generator_is_the_linear_steady_state():
    """k2 = 0 and no noise, after a lead-in long enough for the start transient to vanish
    (e^(−ζω0·t) = e^(−15)): the sum of the tones' steady states −m·A/(k − mω² + iωR)."""
    r = make_base_excited_record(4, quadratic_stiffness_N_per_m2=0.0, position_noise_m=0.0,
                                 acceleration_noise_m_s2=0.0, acceleration_offset_m_s2=0.0, lead_in_s=12.0)
    m, k, c = r.truth["mass_kg"], r.truth["stiffness_N_per_m"], r.truth["damping_N_s_per_m"]
    a, t = r.base_acceleration_m_s2, r.time_s
    # the tones from the acceleration record itself: 6 sines, found by least squares at their frequencies
    rng = np.random.default_rng(4)
    f = np.sort(rng.uniform(1.5, 8.0, 6))
    w = 2 * math.pi * f
    A = np.column_stack([np.sin(w * t[:, None]), np.cos(w * t[:, None])])
    coef, *_ = np.linalg.lstsq(A, a, rcond=None)
    assert np.max(np.abs(A @ coef - a)) < 1e-9 * np.max(np.abs(a))
    H = -m / (k - m * w ** 2 + 1j * w * c)
    z = coef[:6] + 1j * coef[6:]                        # a = Im(z·e^{iωt})
    x = np.imag((H * z)[None, :] * np.exp(1j * w * t[:, None])).sum(axis=1)
    assert np.max(np.abs(r.displacement_m - x)) < 2e-6 * np.max(np.abs(x))


@pytest.mark.parametrize("seed", [1, pytest.param(0, marks=pytest.mark.slow)])
def test_base_excited_asymmetric_spring_is_named(seed):
    """Done-when (a): 60 samples/s, 200 samples, 0.1 mm camera noise, 0.03 m/s² accelerometer noise
    and a 0.05 m/s² offset: quadratic stiffness, positive, k2/k within 5 % of the truth (the mass
    is not in such a record; with the device's mass k2 itself within 5 %)."""
    from resonator.model import Model

    r = make_base_excited_record(seed)
    assert r.time_s.size == 200 and r.time_s[1] == pytest.approx(1 / 60)
    d = diagnose_timeseries(r.time_s, r.base_acceleration_m_s2, r.displacement_m, drive_kind="base_acceleration")
    assert d.selected == ("quadratic_stiffness",), d.cause
    p, s = d.selected_fit.params, d.selected_fit.uncertainty
    ratio = p["quadratic_over_linear_stiffness_per_m"]
    assert ratio > 0.0
    assert abs(ratio / _ratio_truth(r) - 1.0) < 0.05, (ratio, s["quadratic_over_linear_stiffness_per_m"])
    assert "k2/k = " in d.cause and d.gain > 2.0
    assert math.isnan(s["mass_kg"])  # held at an arbitrary value
    dev = Model(mass_kg=r.truth["mass_kg"], stiffness_N_per_m=r.truth["stiffness_N_per_m"],
                damping_N_s_per_m=r.truth["damping_N_s_per_m"])
    dm = diagnose_timeseries(r.time_s, r.base_acceleration_m_s2, r.displacement_m, drive_kind="base_acceleration",
                             initial=dev, candidates=[("quadratic_stiffness",), ("cubic_stiffness",)])
    assert dm.selected == ("quadratic_stiffness",)
    k2 = dm.selected_fit.params["quadratic_stiffness_N_per_m2"]
    assert abs(k2 / r.truth["quadratic_stiffness_N_per_m2"] - 1.0) < 0.05
    assert dm.selected_fit.params["base_gain_kg"] == r.truth["mass_kg"]
    assert dm.selected_fit.uncertainty["mass_kg"] == 0.0 and "the mass is not in" not in dm.cause


@pytest.mark.parametrize("seed", [0, pytest.param(2, marks=pytest.mark.slow), pytest.param(5, marks=pytest.mark.slow)])
def test_base_excited_linear_spring_selects_nothing(seed):
    """Done-when (c): the same generator without the asymmetric spring: no false positive."""
    r = make_base_excited_record(seed, quadratic_stiffness_N_per_m2=0.0)
    d = diagnose_timeseries(r.time_s, r.base_acceleration_m_s2, r.displacement_m, drive_kind="base_acceleration")
    assert d.selected == (), d.cause
    b = d.baseline.params
    assert b["stiffness_N_per_m"] / b["mass_kg"] == pytest.approx(r.truth["stiffness_N_per_m"] / r.truth["mass_kg"],
                                                                  rel=0.02)


def test_absolute_position_names_the_asymmetric_spring():
    """The magnet's position in the room (y = x + y_base; the housing starts at a random place and
    speed, the accelerometer has its 0.05 m/s² offset and 0.03 m/s² noise): the base's displacement
    is integrated and its unknown parabola fitted away in each part; k2/k within 10 % (the
    integrated accelerometer noise, 0.5 mm over the record, makes it less precise than relative)."""
    r = make_base_excited_record(1, position="absolute")
    assert np.ptp(r.displacement_m - r.relative_displacement_m) > 3 * np.ptp(r.relative_displacement_m)
    d = diagnose_timeseries(r.time_s, r.base_acceleration_m_s2, r.displacement_m, drive_kind="base_acceleration",
                            position="absolute")
    assert d.selected == ("quadratic_stiffness",), d.cause
    ratio = d.selected_fit.params["quadratic_over_linear_stiffness_per_m"]
    assert abs(ratio / _ratio_truth(r) - 1.0) < 0.10
    assert d.selected_fit.params["force_offset_N"] == 0.0 and "the displacement is absolute" in d.message
    with pytest.raises(InputError, match="'absolute' needs a base-acceleration drive"):
        diagnose_timeseries(r.time_s, r.base_acceleration_m_s2, r.displacement_m, drive_kind="force",
                            position="absolute")


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 2, 4])
def test_absolute_position_linear_spring_selects_nothing(seed):
    r = make_base_excited_record(seed, quadratic_stiffness_N_per_m2=0.0, position="absolute")
    d = diagnose_timeseries(r.time_s, r.base_acceleration_m_s2, r.displacement_m, drive_kind="base_acceleration",
                            position="absolute")
    assert d.selected == (), d.cause


def test_base_displacement_is_the_exact_double_integral():
    """The housing's displacement of the generator (closed form) from its sampled acceleration."""
    from resonator.diagnosis.timeseries._fit import _base_displacement, _minus_trend, _trend_basis

    r = make_base_excited_record(2, position="absolute", position_noise_m=0.0, acceleration_noise_m_s2=0.0,
                                 acceleration_offset_m_s2=0.0)
    y_base = r.displacement_m - r.relative_displacement_m
    err = y_base - _base_displacement(r.base_acceleration_m_s2, r.time_s[1])
    # what remains is the housing's start position and speed: a line
    err = _minus_trend(_trend_basis(err.size), err, err.size)
    # the band-limited reconstruction is worst at the record's ends (reflection padding)
    assert np.max(np.abs(err)) < 2e-5 * np.ptp(y_base) and np.sqrt(np.mean(err ** 2)) < 2e-6 * np.ptp(y_base)


def test_short_records_from_150_samples():
    r = make_base_excited_record(3, n_samples=150)
    d = diagnose_timeseries(r.time_s, r.base_acceleration_m_s2, r.displacement_m, drive_kind="base_acceleration")
    assert d.selected == ("quadratic_stiffness",) and d.holdout_start_index == 105
    with pytest.raises(InputError, match="at least 150 samples"):
        diagnose_timeseries(r.time_s[:149], r.base_acceleration_m_s2[:149], r.displacement_m[:149],
                            drive_kind="base_acceleration")


def _free_decay_record(n=300):
    """Shaking for 1.2 s, then a free decay (the accelerometer reads only its noise)."""
    m, f0, zeta = 0.01, 4.0, 0.03
    k, c = m * (2 * math.pi * f0) ** 2, 2 * zeta * 2 * math.pi * f0 * m
    rng = np.random.default_rng(3)
    fr, ph = np.array([2.1, 3.3, 4.6, 6.2]), rng.uniform(0, 2 * math.pi, 4)

    def a(tt):
        return (tt < 1.2) * np.sum(np.sin(2 * math.pi * fr[:, None] * np.atleast_1d(tt)[None, :] + ph[:, None]), axis=0)
    t = np.arange(n) / 60.0
    sol = solve_ivp(lambda tt, s: [s[1], -a(tt)[0] - (k * s[0] + c * s[1]) / m], (0, t[-1]), [0, 0], t_eval=t,
                    method="DOP853", rtol=1e-10, atol=1e-14, max_step=0.01)
    return t, a(t) + 0.03 * rng.standard_normal(n), sol.y[0] + 1e-4 * rng.standard_normal(n), k / m, c / m


def test_free_decay_is_a_resonator_and_a_flipped_axis_says_so():
    """The frequency-domain closed form misreads this record (before: Coulomb friction at k/m 277×
    the truth with one sign, 'does not look like a resonator' with the other); the ARX start reads
    the free decay: k/m and R/m of the truth, and with the position axis flipped, a message that
    says so instead of the refusal."""
    t, acc, y, k_m, c_m = _free_decay_record()
    d = diagnose_timeseries(t, acc, y, drive_kind="base_acceleration")
    b = d.baseline.params
    assert d.selected == ()
    assert b["stiffness_N_per_m"] / b["mass_kg"] == pytest.approx(k_m, rel=0.005)
    assert b["damping_N_s_per_m"] / b["mass_kg"] == pytest.approx(c_m, rel=0.1)
    with pytest.raises(InputError, match="damped oscillator .* against the drive's sign convention") as e:
        diagnose_timeseries(t, acc, -y, drive_kind="base_acceleration")
    assert "does not look like a resonator" not in str(e.value)


def test_position_key_of_base_excited_files(tmp_path):
    r = make_base_excited_record(0, outdir=tmp_path)
    f = read_measured(r.path)
    assert f.series.position == "relative" and not any("position" in w for w in f.warnings)
    text = r.path.read_text().replace("# position = relative\n", "")
    bare = tmp_path / "bare.csv"
    bare.write_text(text)
    assert any("read as the position relative to the base" in w for w in read_measured(bare).warnings)
    room = tmp_path / "absolute.csv"
    room.write_text(r.path.read_text().replace("position = relative", "position = Absolute"))
    assert read_measured(room).series.position == "absolute"
    bad = tmp_path / "sideways.csv"
    bad.write_text(r.path.read_text().replace("position = relative", "position = sideways"))
    with pytest.raises(MeasuredDataError, match=r"sideways.csv:2: position: expected one of relative, absolute"):
        read_measured(bad)
    sweep = tmp_path / "sweep.csv"
    sweep.write_text("# position = relative\nfrequency_Hz,base_acceleration_peak_m_s2,amplitude_m\n"
                     + "".join(f"{f},1.0,1e-4\n" for f in (10, 11, 12, 13, 14)))
    with pytest.raises(MeasuredDataError, match="sweep.csv:1: '# position = ...' applies only"):
        read_measured(sweep)


def test_cli_diagnoses_the_harvester_file(tmp_path, capsys):
    r = make_base_excited_record(1, outdir=tmp_path)
    out = tmp_path / "d.json"
    assert main(["diagnose", str(r.path), "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "selected: quadratic stiffness" in text and "k2/k = " in text
    j = json.loads(out.read_text())
    assert j["selected"] == ["quadratic_stiffness"]
    assert "relative to the base" in j["timeseries"][0]["message"]
    # the record does not hold the mass: no uncertainty for it, and the ratio to k in its own unit
    assert j["selected_params"]["mass_kg"]["uncertainty"] is None
    assert j["selected_params"]["quadratic_over_linear_stiffness_per_m"]["unit"] == "1/m"
    assert "the mass is not in a base-acceleration-driven record" in j["cause"]
    bad = tmp_path / "bad.csv"
    bad.write_text(r.path.read_text().replace("position = relative", "position = up"))
    assert main(["diagnose", str(bad)]) == 2
    assert "bad.csv:2: position: expected one of relative, absolute" in capsys.readouterr().err


@pytest.mark.slow
def test_cli_names_coulomb_on_the_closed_loop_stage(tmp_path, capsys):
    """Done-when (b): the PD-controlled carriage of make_stage_record (Fc = 1.5 N, no spring),
    3000 samples, every default candidate, through `fwnav diagnose` (about 40 s on 2 busy cores)."""
    r = make_stage_record(0, n_samples=3000, outdir=tmp_path)
    out = tmp_path / "d.json"
    assert main(["diagnose", str(r.path), "--json", str(out)]) == 0
    assert "selected: coulomb friction" in capsys.readouterr().out
    j = json.loads(out.read_text())
    assert j["selected"] == ["coulomb_friction"]
    assert j["selected_params"]["coulomb_force_N"]["value"] == pytest.approx(1.5, rel=0.02)
