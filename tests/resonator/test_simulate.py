"""Transient simulation against an independent scipy solve_ivp (DOP853, rtol 1e-11) reference."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from emfield.errors import InputError
from resonator.drive import (CurrentMultisine, CurrentSine, CurrentWaveform, VoltageSine,
                             VoltageWaveform)
from resonator.model import Model
from resonator.simulate import simulate
from _resonator_helpers import analytic_kem, analytic_table, paper_mechanics

REF_RTOL = 1e-11


def _force(model, z, v):
    """Internal force written out independently of the kernels."""
    f = (model.stiffness_N_per_m * z + model.cubic_stiffness_N_per_m3 * z ** 3
         + model.quadratic_stiffness_N_per_m2 * z ** 2 + model.damping_N_s_per_m * v
         + model.quadratic_damping_N_s2_per_m2 * v * abs(v))
    if model.coulomb_force_N:
        f += model.coulomb_force_N * math.tanh(v / model.coulomb_smoothing_m_per_s)
    return f


def _kem(model, z):
    if model.coupling == "table":
        return float(analytic_kem(model.rest_offset_m + z))
    return model.kem_rest_N_per_A


def _reference_current(model, current, t_eval):
    """z(t) under an imposed current(t), plain-Python right-hand side."""
    def f(t, y):
        z, v = y
        return [v, (_kem(model, z) * current(t) - _force(model, z, v)) / model.mass_kg]
    sol = solve_ivp(f, (0.0, t_eval[-1]), [0.0, 0.0], method="DOP853", rtol=REF_RTOL, atol=1e-16,
                    t_eval=t_eval)
    return sol.y[0]


def _reference_voltage(model, voltage, t_eval):
    def f(t, y):
        z, v, i = y
        g = _kem(model, z)
        return [v, (g * i - _force(model, z, v)) / model.mass_kg,
                (voltage(t) - model.resistance_ohm * i - g * v) / model.inductance_H]
    sol = solve_ivp(f, (0.0, t_eval[-1]), [0.0, 0.0, 0.0], method="DOP853", rtol=REF_RTOL,
                    atol=[1e-16, 1e-13, 1e-14], t_eval=t_eval)
    return sol.y[0], sol.y[2]


def _rel(a, b):
    return np.max(np.abs(a - b)) / np.max(np.abs(b))


FULL = dict(cubic_stiffness_N_per_m3=126e6, quadratic_stiffness_N_per_m2=4e3,
            quadratic_damping_N_s2_per_m2=2e-3, coulomb_force_N=2e-5, coulomb_smoothing_m_per_s=2e-2)


@pytest.mark.parametrize("coupling", ["constant", "table"])
@pytest.mark.parametrize("method", ["rk4", "dopri5"])
def test_current_drive_matches_solve_ivp(coupling, method):
    kw = dict(coupling=coupling, rest_offset_m=0.55e-3, kem_rest_N_per_A=0.02, **FULL)
    if coupling == "table":
        kw["table"] = analytic_table()
    model = Model(**paper_mechanics(**kw))
    drive = CurrentSine(0.06, 280.0, phase_rad=0.3)
    if method == "rk4":
        res = simulate(model, drive, 0.02, method="rk4", steps_per_period=512)
    else:
        res = simulate(model, drive, 0.02, method="dopri5", rtol=1e-11, atol_m=1e-16)
    ref = _reference_current(model, lambda t: math.sqrt(2) * 0.06 * math.sin(2 * math.pi * 280 * t + 0.3),
                             res.time_s)
    assert np.max(np.abs(res.displacement_m)) > 1e-5  # a real motion was compared
    assert _rel(res.displacement_m, ref) < 2e-8
    # coil voltage U = R_b i + k_em z' (L = 0 here)
    u = model.resistance_ohm * res.current_A + res.kem_N_per_A * res.velocity_m_per_s
    assert np.allclose(res.voltage_V, u, rtol=1e-12, atol=1e-15)


def test_multisine_and_waveform_drives():
    model = Model(**paper_mechanics(cubic_stiffness_N_per_m3=126e6))
    ms = CurrentMultisine([0.05, 0.03], [250.0, 410.0], [0.0, 1.0], offset_A=0.01)
    res = simulate(model, ms, 0.015, method="dopri5", rtol=1e-11, atol_m=1e-16)
    ref = _reference_current(model, lambda t: 0.01 + 0.05 * math.sin(2 * math.pi * 250 * t)
                             + 0.03 * math.sin(2 * math.pi * 410 * t + 1.0), res.time_s)
    assert _rel(res.displacement_m, ref) < 1e-8
    # a sampled waveform of the same signal (fine grid): linear interpolation error only
    ts = np.linspace(0.0, 0.015, 30001)
    wave = CurrentWaveform(ts, 0.01 + 0.05 * np.sin(2 * np.pi * 250 * ts) + 0.03 * np.sin(2 * np.pi * 410 * ts + 1.0))
    res_w = simulate(model, wave, 0.015, method="rk4", step_s=ts[1] - ts[0], sample_interval_s=1e-4)
    ref_w = _reference_current(model, lambda t: 0.01 + 0.05 * math.sin(2 * math.pi * 250 * t)
                               + 0.03 * math.sin(2 * math.pi * 410 * t + 1.0), res_w.time_s)
    assert _rel(res_w.displacement_m, ref_w) < 1e-5


@pytest.mark.parametrize("method", ["rk4", "dopri5"])
def test_voltage_drive_with_inductance(method):
    # L = 0.1 mH makes L/R_b = 1.3 ms comparable to the period: the current lags visibly
    model = Model(**paper_mechanics(kem_rest_N_per_A=0.02, inductance_H=1e-4, **FULL))
    drive = VoltageSine(0.005, 270.0)
    kw = dict(steps_per_period=512) if method == "rk4" else dict(rtol=1e-11, atol_m=1e-16)
    res = simulate(model, drive, 0.02, method=method, **kw)
    z, i = _reference_voltage(model, lambda t: math.sqrt(2) * 0.005 * math.sin(2 * math.pi * 270 * t), res.time_s)
    assert _rel(res.displacement_m, z) < 2e-8
    assert _rel(res.current_A, i) < 2e-8
    assert res.drive_mode == "voltage"


def test_voltage_drive_algebraic_current():
    model = Model(**paper_mechanics(kem_rest_N_per_A=0.02))
    ts = np.linspace(0.0, 0.02, 2001)
    wave = VoltageWaveform(ts, np.where(ts > 0.001, 0.004, 0.0))  # a battery switched on at 1 ms

    def f(t, y):
        z, v = y
        volt = float(np.interp(t, ts, wave.voltage_V))
        i = (volt - 0.02 * v) / model.resistance_ohm
        return [v, (0.02 * i - _force(model, z, v)) / model.mass_kg]

    res = simulate(model, wave, 0.02, method="rk4", step_s=1e-5, sample_interval_s=1e-4)
    ref = solve_ivp(f, (0, 0.02), [0, 0], method="DOP853", rtol=REF_RTOL, atol=1e-16,
                    t_eval=res.time_s, max_step=1e-5).y[0]
    assert res.drive_mode == "voltage_algebraic"
    assert _rel(res.displacement_m, ref) < 1e-6
    assert np.allclose(res.current_A, (res.voltage_V - 0.02 * res.velocity_m_per_s) / 0.075)


def test_coulomb_smoothing_effect():
    """Fc·tanh(v/v_s) tends to ideal Coulomb friction as v_s -> 0: the free decay loses 4 Fc/k of
    amplitude per cycle (linear envelope). Larger v_s makes it partly viscous (less loss at low speed)."""
    base = Model(**paper_mechanics(damping_N_s_per_m=0.0, coulomb_force_N=1e-4))
    ideal = 4 * 1e-4 / 19.1
    errors = []
    for vs in (3e-2, 3e-3, 1e-4):
        res = simulate(base.replace(coulomb_smoothing_m_per_s=vs), CurrentSine(0.0, 267.0), 0.008,
                       method="dopri5", rtol=1e-10, sample_interval_s=2e-6, initial_displacement_m=1e-4)
        z = res.displacement_m
        peaks = z[1:-1][(z[1:-1] > z[:-2]) & (z[1:-1] >= z[2:])]
        drop = -np.diff(peaks)
        errors.append(abs(drop[0] / ideal - 1.0))
    assert errors[0] > errors[1] > errors[2]
    assert errors[2] < 0.02


def test_divergence_is_a_clear_error():
    soft = Model(**paper_mechanics(kem_rest_N_per_A=0.02, cubic_stiffness_N_per_m3=-2e8))
    with pytest.raises(InputError, match="softening escape"):
        simulate(soft, CurrentSine(0.2, 250.0), 0.05)
    tab = Model(**paper_mechanics(coupling="table", table=analytic_table(-1e-3, 1e-3, 201),
                                  rest_offset_m=0.55e-3, kem_rest_N_per_A=0.01))
    with pytest.raises(InputError, match="left the k_em table"):
        simulate(tab, CurrentSine(1.0, 267.0), 0.05, method="dopri5")


def test_bad_arguments():
    model = Model(**paper_mechanics())
    with pytest.raises(InputError, match="duration_s"):
        simulate(model, CurrentSine(0.01, 267.0), -1.0)
    with pytest.raises(InputError, match="method"):
        simulate(model, CurrentSine(0.01, 267.0), 0.01, method="euler")
    with pytest.raises(InputError, match="frequency_Hz"):
        CurrentSine(0.01, 0.0)
    with pytest.raises(InputError, match="uniformly spaced"):
        CurrentWaveform([0.0, 1.0, 3.0], [0.0, 1.0, 2.0])
    with pytest.raises(InputError, match="resistance"):
        simulate(model.replace(resistance_ohm=0.0), VoltageSine(0.01, 267.0), 0.01)


def test_csv_schema(tmp_path):
    model = Model(**paper_mechanics())
    res = simulate(model, CurrentSine(0.06, 267.0), 0.004)
    path = res.to_csv(tmp_path / "sim.csv")
    header = path.read_text().splitlines()[0]
    assert header == "time_s,current_A,voltage_V,displacement_m"
    data = np.loadtxt(path, delimiter=",", skiprows=1)
    assert data.shape == (res.time_s.size, 4)
    assert np.allclose(data[:, 3], res.displacement_m, rtol=1e-9, atol=1e-18)


def test_drive_kernels_match_their_formulas():
    from resonator import _integrator_kernels as integrators
    from resonator.drive import VoltageMultisine

    t = np.linspace(-0.001, 0.012, 257)
    cases = [
        (CurrentSine(0.05, 270.0, phase_rad=0.4, offset_A=0.002),
         lambda x: 0.002 + math.sqrt(2) * 0.05 * np.sin(2 * np.pi * 270 * x + 0.4)),
        (VoltageMultisine([0.01, 0.003], [100.0, 700.0], [0.0, -1.0], offset_V=0.5),
         lambda x: 0.5 + 0.01 * np.sin(2 * np.pi * 100 * x) + 0.003 * np.sin(2 * np.pi * 700 * x - 1.0)),
        (VoltageWaveform([0.0, 0.004, 0.008], [1.0, 3.0, -1.0]),
         lambda x: np.interp(x, [0.0, 0.004, 0.008], [1.0, 3.0, -1.0])),
    ]
    for drive, ref in cases:
        d = drive.pack()
        val = np.array([integrators.drive_value(x, d) for x in t])
        assert np.allclose(val, ref(t), rtol=1e-12, atol=1e-12)
        hstep = 1e-8
        slope = np.array([integrators.drive_slope(x, d) for x in t])
        fd = (ref(t + hstep) - ref(t - hstep)) / (2 * hstep)
        smooth = np.abs(np.abs(t[:, None] - np.array([0.0, 0.004, 0.008])).min(axis=1)) > 1e-6
        assert np.allclose(slope[smooth], fd[smooth], rtol=1e-5, atol=1e-6 * np.max(np.abs(fd)))


@pytest.mark.slow
def test_plots_are_png(tmp_path):
    from resonator.power import power_ledger
    from resonator.steady import sweep

    model = Model(**paper_mechanics(cubic_stiffness_N_per_m3=126e6))
    from matplotlib.figure import Figure

    results = {"sim.png": simulate(model, CurrentSine(0.06, 267.0), 0.005),
               "sw.png": sweep(model, np.linspace(250, 300, 11), [0.02, 0.08]),
               "led.png": power_ledger(model, 0.06, 267.0, cycles=1)}
    for name, res in results.items():
        assert isinstance(res.plot(), Figure) and not list(tmp_path.iterdir())   # no path: no file written
        assert isinstance(res.plot(tmp_path / name), Figure)                     # the Figure, and the file
        assert (tmp_path / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        (tmp_path / name).unlink()


def test_drive_mixins_validate_and_pack_both_quantities():
    """Current and voltage drives share one implementation: same packing, own field names in errors."""
    from resonator.drive import VoltageMultisine

    assert np.array_equal(CurrentSine(0.1, 200.0, 0.3, 0.01).pack(), VoltageSine(0.1, 200.0, 0.3, 0.01).pack())
    assert VoltageSine(1.0, 250.0).period_s == pytest.approx(1 / 250.0) and VoltageSine(1.0, 250.0).peak == math.sqrt(2)
    assert np.array_equal(CurrentMultisine([1.0, 2.0], [10.0, 20.0]).pack(),
                          VoltageMultisine([1.0, 2.0], [10.0, 20.0]).pack())
    assert np.array_equal(CurrentWaveform([0.0, 1.0], [0.0, 2.0]).pack(), VoltageWaveform([0.0, 1.0], [0.0, 2.0]).pack())
    with pytest.raises(InputError, match="VoltageSine: voltage_rms_V expected >= 0"):
        VoltageSine(-1.0, 100.0)
    with pytest.raises(InputError, match="CurrentMultisine: current_peak_A expected a 1-D sequence"):
        CurrentMultisine(["a"], [1.0])
    with pytest.raises(InputError, match="VoltageWaveform: voltage_V contains NaN"):
        VoltageWaveform([0.0, 1.0], [0.0, float("nan")])


def test_default_rk4_step_follows_the_stiffened_spring():
    """k_nl = 1e20 N/m³ makes the spring ~100x stiffer at the amplitude reached; the default RK4
    step is re-sized from that period, so RK4 agrees with a tight DOPRI5 run."""
    m = Model(**paper_mechanics(kem_rest_N_per_A=-0.0042, cubic_stiffness_N_per_m3=1e20, damping_N_s_per_m=5e-3))
    d = CurrentSine(frequency_Hz=267.0, current_rms_A=0.06)
    a = simulate(m, d, 0.02)
    b = simulate(m, d, 0.02, method="dopri5", rtol=1e-10, sample_interval_s=float(a.time_s[1] - a.time_s[0]))
    n = min(a.time_s.size, b.time_s.size) - 1  # DOPRI5 adds the end point
    assert np.allclose(a.time_s[:n], b.time_s[:n], rtol=0, atol=1e-12)
    scale = np.max(np.abs(b.displacement_m))
    assert np.max(np.abs(a.displacement_m[:n] - b.displacement_m[:n])) / scale < 1e-3


def test_rk4_step_follows_the_stiffened_spring_at_the_paper_damping():
    """k_nl = 1e20 N/m³ at 20 mA: 3 k_nl z² is ~3000 k at the 14 nm reached, so the tangent period is
    ~55x shorter than the natural one. Compared with an independent DOP853 run (rtol 1e-10) over the
    first 10 ms: later, this strongly driven Duffing motion is chaotic (two references at rtol 1e-12
    and 1e-13 part by 1e-9 m at 50 ms), so no integrator's trajectory is a reference there."""
    m = Model(**paper_mechanics(kem_rest_N_per_A=-0.0042, cubic_stiffness_N_per_m3=1e20))
    f, i_rms, duration = 268.0, 0.02, 0.01
    res = simulate(m, CurrentSine(current_rms_A=i_rms, frequency_Hz=f), duration)
    force = -0.0042 * math.sqrt(2) * i_rms

    def rhs(t, y):
        z, v = y
        return [v, (force * math.sin(2 * math.pi * f * t) - 0.00085 * v - 19.1 * z - 1e20 * z ** 3) / 6.78e-6]

    ref = solve_ivp(rhs, (0.0, res.time_s[-1]), [0.0, 0.0], method="DOP853", rtol=1e-10, atol=1e-22,
                    t_eval=res.time_s).y[0]
    tail = res.time_s >= 0.9 * duration
    assert np.ptp(res.displacement_m[tail]) == pytest.approx(np.ptp(ref[tail]), rel=1e-3)
    assert _rel(res.displacement_m, ref) < 1e-3
    assert np.max(np.abs(ref)) > 1e-8  # the stiffened regime was reached: 3 k_nl z² > 1000 k


def test_default_dopri5_samples_follow_the_stiffened_spring():
    """The default DOPRI5 output spacing (1/64 of the natural period here) would alias the ~55x faster
    stiffened oscillation; it is re-sized like the RK4 step, so the sampled extremes match RK4's."""
    m = Model(**paper_mechanics(kem_rest_N_per_A=-0.0042, cubic_stiffness_N_per_m3=1e20))
    d = CurrentSine(current_rms_A=0.02, frequency_Hz=268.0)
    a = simulate(m, d, 0.01)
    b = simulate(m, d, 0.01, method="dopri5", rtol=1e-10)
    assert np.diff(b.time_s[:-1]).max() < 1e-2 / 268.0  # far finer than the drive or natural period / 64
    ta, tb = a.time_s >= 0.009, b.time_s >= 0.009
    # 64 samples per tangent period: extremes within (π/64)²/2 ~ 1e-3 (aliased before: 6 %)
    assert np.ptp(b.displacement_m[tb]) == pytest.approx(np.ptp(a.displacement_m[ta]), rel=5e-3)


def test_absurd_sizes_are_refused_with_the_estimate():
    m = Model(**paper_mechanics())
    with pytest.raises(InputError, match=r"GiB .*shorten the duration"):
        simulate(m, CurrentSine(frequency_Hz=267.0, current_rms_A=0.06), 1e5)
    with pytest.raises(InputError, match=r"GiB"):
        simulate(m, CurrentSine(frequency_Hz=1e9, current_rms_A=0.06), 1.0, method="dopri5")


@pytest.mark.slow
def test_result_plots_follow_the_extension_and_the_shared_style(tmp_path):
    from resonator.plotting import DPI

    model = Model(**paper_mechanics(kem_rest_N_per_A=-0.0042))
    res = simulate(model, CurrentSine(0.06, 267.0), 0.002)
    res.plot(tmp_path / "s.svg")
    res.plot(tmp_path / "s.pdf")
    res.plot(tmp_path / "s.png")
    assert (tmp_path / "s.svg").read_text().lstrip().startswith("<?xml")
    assert (tmp_path / "s.pdf").read_bytes()[:4] == b"%PDF"
    png = (tmp_path / "s.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    width = int.from_bytes(png[16:20], "big")
    assert width == round(7.6 * DPI)
    with pytest.raises(InputError, match="ending in .png"):
        res.plot(tmp_path / "s.txt")


@pytest.mark.parametrize("name, value", [("duration_s", True), ("duration_s", "0.1"), ("initial_displacement_m", False),
                                         ("t_start_s", None)])
def test_non_numbers_are_a_type_error_naming_the_argument(name, value):
    # True is an int to Python: it used to run for 1 s (issue 23 item 19)
    kw = {"duration_s": 0.01, name: value}
    with pytest.raises(TypeError, match=rf"^simulate: {name} expected a number, got {value!r}"):
        simulate(Model(**paper_mechanics()), CurrentSine(0.02, 268.0), **kw)


@pytest.mark.parametrize("duration_s", [0.05, 0.2])
def test_default_dopri5_series_ends_at_the_requested_duration(duration_s):
    """Issue #20: the default DOPRI5 output grid was sized from the step estimate, not the samples,
    and ran to ~3x the duration (0.05 s -> 0.147 s). It ends at the duration and agrees with RK4."""
    m = Model(**paper_mechanics(kem_rest_N_per_A=-0.0042, cubic_stiffness_N_per_m3=126e6))
    d = CurrentSine(current_rms_A=0.06, frequency_Hz=267.0)
    b = simulate(m, d, duration_s, method="dopri5", rtol=1e-10)
    assert b.time_s[-1] == pytest.approx(duration_s, rel=1e-12)
    assert b.time_s[0] == 0.0 and np.all(np.diff(b.time_s) > 0.0)
    assert f"over {duration_s:g} s" in b.message and f"{b.time_s.size} samples" in b.message
    a = simulate(m, d, duration_s, steps_per_period=512)
    assert a.time_s[-1] == pytest.approx(duration_s, rel=1e-12)
    scale = np.max(np.abs(a.displacement_m))
    assert scale > 1e-5  # a real motion was compared
    assert abs(b.displacement_m[-1] - a.displacement_m[-1]) / scale < 1e-6
