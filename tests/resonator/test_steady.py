"""Time-domain steady-state sweeps: closed form, hysteresis, parallel = serial, errors, CSV."""

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from emfield.errors import InputError
from resonator.model import Model
from resonator.steady import SWEEP_CSV_COLUMNS, sweep
from _resonator_helpers import analytic_table, paper_mechanics

KEM = -0.0042  # ~ the paper prototype's k_em at the 0.55 mm rest offset, N/A


def _closed_form(m, f, i_rms):
    w = 2 * np.pi * f
    den = (m.stiffness_N_per_m - m.mass_kg * w ** 2) + 1j * m.damping_N_s_per_m * w
    return m.kem_rest_N_per_A * math.sqrt(2) * i_rms / den  # complex amplitude vs sin(ωt)


def test_linear_steady_state_matches_closed_form():
    m = Model(**paper_mechanics(kem_rest_N_per_A=KEM))
    f = np.array([200.0, 250.0, 262.0, 267.0, 272.0, 300.0, 350.0])
    res = sweep(m, f, [0.02, 0.06], "both", steps_per_period=256, tol=1e-10)
    assert res.status == "ok" and res.converged.all()
    for a, i_rms in enumerate([0.02, 0.06]):
        zc = _closed_form(m, f, i_rms)
        for d in range(2):
            assert np.max(np.abs(res.amplitude_m[a, d] / np.abs(zc) - 1)) <= 1e-6
            ph = np.angle(zc)  # z = |Z| sin(ωt + arg Z)
            assert np.max(np.abs(np.angle(np.exp(1j * (res.phase_rad[a, d] - ph))))) <= 1e-6
            assert np.max(np.abs(res.offset_m[a, d])) <= 1e-9 * np.abs(zc).max()
            assert np.max(res.harmonic_amplitude_m[a, d, :, 1:]) <= 1e-7 * np.abs(zc).max()
            w = 2 * np.pi * f
            p_damp = 0.5 * m.damping_N_s_per_m * (w * np.abs(zc)) ** 2
            assert np.allclose(res.power_W["damping"][a, d], p_damp, rtol=1e-6)
            assert np.allclose(res.power_W["mgy"][a, d], p_damp, rtol=1e-5)
            assert np.allclose(res.power_W["joule"][a, d], 0.075 * i_rms ** 2, rtol=1e-12)


def test_default_accuracy_is_better_than_1e_4():
    m = Model(**paper_mechanics(kem_rest_N_per_A=KEM))
    f = np.linspace(200.0, 350.0, 61)
    res = sweep(m, f, [0.06], "up")
    assert np.max(np.abs(res.amplitude_m[0, 0] / np.abs(_closed_form(m, f, 0.06)) - 1)) < 1e-4


def test_hysteresis_duffing_present_linear_absent():
    f = np.linspace(200.0, 350.0, 76)
    lin = Model(**paper_mechanics(kem_rest_N_per_A=KEM))
    duf = lin.replace(cubic_stiffness_N_per_m3=126e6)
    r_lin = sweep(lin, f, [0.08], "both")
    r_duf = sweep(duf, f, [0.08], "both")
    assert r_lin.hysteresis()[0] < 1e-4 and not r_lin.jumps()
    assert r_duf.hysteresis()[0] > 0.3
    jumps = {j.sweep: j for j in r_duf.jumps()}
    assert set(jumps) == {"up", "down"}
    # hardening: the up sweep jumps down at a higher frequency than the down sweep jumps up
    assert jumps["up"].frequency_from_Hz > jumps["down"].frequency_from_Hz + 5.0
    assert jumps["up"].amplitude_to_m < jumps["up"].amplitude_from_m
    assert jumps["down"].amplitude_to_m > jumps["down"].amplitude_from_m
    # the resonance moved up with amplitude (backbone of a hardening spring)
    assert r_duf.peak_frequency_Hz()[0, 0] > r_lin.peak_frequency_Hz()[0, 0] + 20.0


def test_parallel_equals_serial_and_table_mode():
    f = np.linspace(240.0, 300.0, 25)
    tab = analytic_table()
    m = Model(**paper_mechanics(coupling="table", table=tab, rest_offset_m=0.3e-3,
                                cubic_stiffness_N_per_m3=126e6, kem_rest_N_per_A=0.02))
    r_par = sweep(m, f, [0.02, 0.05], "both", parallel=True)
    r_ser = sweep(m, f, [0.02, 0.05], "both", parallel=False)
    assert np.array_equal(r_par.amplitude_m, r_ser.amplitude_m)
    assert np.array_equal(r_par.power_W["source"], r_ser.power_W["source"])
    # k_em varies with z: a DC offset and even harmonics appear that constant coupling lacks
    const = sweep(m.replace(coupling="constant", table=None, kem_rest_N_per_A=float(tab.kem_at(0.3e-3)[0])),
                  f, [0.05], "up")
    assert np.max(np.abs(r_par.offset_m[1, 0])) > 100 * np.max(np.abs(const.offset_m[0, 0])) + 1e-12
    assert np.max(r_par.harmonic_amplitude_m[1, 0, :, 1]) > 1e-4 * np.max(r_par.amplitude_m[1, 0])


def test_power_balance_per_point():
    m = Model(**paper_mechanics(kem_rest_N_per_A=KEM, cubic_stiffness_N_per_m3=126e6,
                                quadratic_damping_N_s2_per_m2=1e-3))
    res = sweep(m, np.linspace(250.0, 300.0, 11), [0.06], "up", tol=1e-9, steps_per_period=128)
    pw = res.power_W
    # all mechanical input power is dissipated in steady state
    diss = pw["damping"] + pw["quadratic_damping"] + pw["friction"]
    assert np.allclose(pw["mgy"], diss, rtol=1e-5)
    assert np.allclose(pw["source"], pw["joule"] + pw["mgy"], rtol=1e-12)


def test_divergence_and_bad_input():
    soft = Model(**paper_mechanics(kem_rest_N_per_A=0.02, cubic_stiffness_N_per_m3=-2e8))
    with pytest.raises(InputError, match="softening escape"):
        sweep(soft, np.linspace(200.0, 300.0, 20), [0.3], "down")
    m = Model(**paper_mechanics())
    with pytest.raises(InputError, match="direction"):
        sweep(m, [260.0], [0.01], "sideways")
    with pytest.raises(InputError, match="frequency_Hz"):
        sweep(m, [0.0, 260.0], [0.01])
    with pytest.raises(InputError, match="steps_per_period"):
        sweep(m, [260.0], [0.01], steps_per_period=15)


def test_not_converged_is_reported():
    m = Model(**paper_mechanics(kem_rest_N_per_A=KEM))
    res = sweep(m, [267.0], [0.06], "up", max_cycles=3, tol=1e-12)
    assert res.status == "not_converged" and not res.converged.any()
    assert "did not converge" in res.message
    # the last period of an unconverged point is not a steady state: no number is presented as one
    assert np.all(np.isnan(res.amplitude_m)) and np.all(np.isnan(res.power_W["source"]))
    assert res.jumps() == []


def test_unconverged_rows_round_trip_as_ignored_points(tmp_path):
    from resonator.diagnosis.measured import read_measured

    m = Model(**paper_mechanics(kem_rest_N_per_A=KEM))
    f = np.linspace(250.0, 290.0, 8)
    res = sweep(m, f, [0.02], "up")
    conv = res.converged.copy()
    conv[0, 0, 3] = False
    amp = res.amplitude_m.copy()
    amp[0, 0, 3] = np.nan
    broken = type(res)(**{**res.__dict__, "converged": conv, "amplitude_m": amp})
    text = broken.to_csv(tmp_path / "s.csv").read_text().splitlines()
    assert text[4].split(",")[2] == "nan" and text[4].endswith(",0")
    back = read_measured(tmp_path / "s.csv")
    sw = back.sweeps[0]
    assert sw.valid.tolist() == [True, True, True, False, True, True, True, True]
    assert any("unconverged" in w for w in back.warnings)


@pytest.mark.parametrize("method", ["time", "hb"])
def test_one_sweep_call_for_both_methods(method):
    """Same drive meaning, default direction, shapes and converged flags from both engines."""
    m = Model(**paper_mechanics(kem_rest_N_per_A=KEM, cubic_stiffness_N_per_m3=126e6))
    f = np.linspace(250.0, 300.0, 11)
    res = sweep(m, f, [0.02, 0.06], method=method)
    assert res.method == method and res.directions == ("up", "down")
    assert res.amplitude_m.shape == res.phase_rad.shape == res.converged.shape == (2, 2, 11)
    assert res.harmonic_amplitude_m.shape[:3] == (2, 2, 11)
    assert res.converged.all() and np.all(np.isfinite(res.amplitude_m))
    lin = m.replace(cubic_stiffness_N_per_m3=0.0)
    zc = np.abs(_closed_form(lin, f, 0.06))
    got = sweep(lin, f, 0.06, method=method).amplitude_m[0]
    assert np.max(np.abs(got / zc - 1)) < 1e-4  # rms drive, the same meaning in both engines


def test_methods_agree_and_reject_the_other_methods_options():
    m = Model(**paper_mechanics(kem_rest_N_per_A=KEM, cubic_stiffness_N_per_m3=126e6))
    f = np.linspace(250.0, 330.0, 41)
    td = sweep(m, f, 0.08, method="time", tol=1e-8, steps_per_period=256)
    hb = sweep(m, f, 0.08, method="hb", harmonics=9)
    assert np.max(np.abs(td.amplitude_m / hb.amplitude_m - 1)) < 1e-4
    with pytest.raises(InputError, match="steps_per_period.*method='time' only"):
        sweep(m, f, 0.08, method="hb", steps_per_period=128)
    with pytest.raises(InputError, match="not a sweep option"):
        sweep(m, f, 0.08, method="time", rtol=1e-3)
    with pytest.raises(InputError, match="method expected"):
        sweep(m, f, 0.08, method="bdf")


@pytest.mark.parametrize("method", ["time", "hb"])
def test_no_jump_without_evidence_on_a_coarse_grid(method):
    """Three points across a linear resonance change by far more than the jump threshold; without
    hysteresis or a fold that is a steep curve, not a jump."""
    m = Model(**paper_mechanics(kem_rest_N_per_A=KEM))
    res = sweep(m, [200.0, 267.0, 350.0], [0.06], method=method)
    assert res.jumps() == []
    duf = Model(**paper_mechanics(kem_rest_N_per_A=KEM, cubic_stiffness_N_per_m3=126e6))
    jumps = sweep(duf, np.linspace(250.0, 340.0, 46), [0.08], method=method).jumps()
    assert {j.sweep for j in jumps} == {"up", "down"}


def test_csv_rows_in_sweep_order(tmp_path):
    m = Model(**paper_mechanics(kem_rest_N_per_A=KEM))
    res = sweep(m, [250.0, 260.0, 270.0], [0.01, 0.02], "both")
    lines = res.to_csv(tmp_path / "s.csv").read_text().splitlines()
    assert lines[0] == ",".join(SWEEP_CSV_COLUMNS)
    rows = [ln.split(",") for ln in lines[1:]]
    assert len(rows) == 12
    assert [r[3] for r in rows[:6]] == ["up"] * 3 + ["down"] * 3
    assert [float(r[0]) for r in rows[:6]] == [250, 260, 270, 270, 260, 250]
    assert float(rows[0][2]) == pytest.approx(res.amplitude_m[0, 0, 0], rel=1e-9)


def test_extrapolation_changes_speed_not_results():
    """The secant acceleration of transients gives the same steady states, jumps and hysteresis."""
    f = np.linspace(240.0, 340.0, 51)
    m = Model(**paper_mechanics(kem_rest_N_per_A=KEM, cubic_stiffness_N_per_m3=126e6))
    fast = sweep(m, f, [0.03, 0.08], "both", tol=1e-7)
    slow = sweep(m, f, [0.03, 0.08], "both", tol=1e-7, accelerate=False)
    assert np.max(np.abs(fast.amplitude_m / slow.amplitude_m - 1)) < 1e-5
    assert [(j.sweep, j.frequency_from_Hz) for j in fast.jumps()] == [(j.sweep, j.frequency_from_Hz) for j in slow.jumps()]
    assert fast.cycles.sum() < 0.5 * slow.cycles.sum()


def test_step_follows_the_natural_period_far_below_resonance():
    """64 steps of a 5 Hz drive period are ~1 step per natural period (unstable RK4); the step is
    sized from the fastest time scale instead, so the quasi-static amplitude is right."""
    m = Model(**paper_mechanics(kem_rest_N_per_A=KEM))
    f = np.array([1.0, 5.0, 20.0])
    res = sweep(m, f, [0.06], "up", tol=1e-8)
    assert res.converged.all()
    zc = np.abs(_closed_form(m, f, 0.06))
    assert np.max(np.abs(res.amplitude_m[0, 0] / zc - 1)) < 1e-4


def test_step_follows_the_stiffened_spring():
    """k_nl = 1e18 N/m³ stiffens the spring ~15x at the response amplitude: 64 steps per drive
    period then damp the spring's free oscillation numerically. With the step sized from the
    stiffened period the quasi-static response matches the static balance k z + k_nl z³ = F."""
    from scipy.optimize import brentq

    m = Model(**paper_mechanics(kem_rest_N_per_A=KEM, cubic_stiffness_N_per_m3=1e18, damping_N_s_per_m=5e-3))
    f = np.array([20.0])
    res = sweep(m, f, [0.06], "up", tol=1e-8)
    assert res.converged.all()
    force = abs(KEM) * math.sqrt(2) * 0.06
    z_static = brentq(lambda z: m.stiffness_N_per_m * z + 1e18 * z ** 3 - force, 0.0, 1e-3, xtol=1e-18)
    assert res.amplitude_m[0, 0, 0] == pytest.approx(z_static, rel=2e-3)  # inertia/damping at 20 Hz: < 0.1 %


@pytest.mark.parametrize("override, words", [
    ({"mass_kg": 1e-300}, "natural frequency"), ({"stiffness_N_per_m": 1e300}, "natural frequency"),
    ({"damping_N_s_per_m": 1e300}, "damping rate"), ({"cubic_stiffness_N_per_m3": 1e300}, "stays unstable"),
])
def test_absurd_time_scales_are_one_clear_error(override, words):
    """Unit slips by hundreds of decades: an InputError naming the cause, never an overflow or a
    misleading 'left the table'."""
    m = Model(**paper_mechanics(kem_rest_N_per_A=KEM, **override))
    with pytest.raises(InputError, match=words):
        sweep(m, [267.0], [0.06], "up")


@pytest.mark.parametrize("method", ["time", "hb"])
def test_a_repeated_frequency_is_solved_twice_not_left_unsolved(method):
    """A re-measured frequency (a repeat in the grid) gets both its rows, equal, and every row is a
    converged point: a sweep that reports "ok" has no NaN. (The time engine re-integrates the repeat
    from the carried state, so its two rows agree to its tolerance.)"""
    m = Model(**paper_mechanics(kem_rest_N_per_A=KEM, cubic_stiffness_N_per_m3=126e6))
    f = np.array([250.0, 260.0, 260.0, 270.0, 300.0])
    res = sweep(m, f, [0.05], "both", method=method)
    assert res.status == "ok" and res.converged.all() and np.isfinite(res.amplitude_m).all()
    tol = 1e-4 if method == "time" else 1e-8    # each engine's convergence tolerance on the amplitude
    for d in range(2):
        assert res.amplitude_m[0, d, 1] == pytest.approx(res.amplitude_m[0, d, 2], rel=tol)


def test_hb_sweep_of_levels_equals_the_kernel_sweep_of_each_level():
    """sweep(method='hb') solves all levels into one buffer; each level and direction is what one
    kernel sweep (hb._sweep_one: hb_sweep on that level's frequencies in sweep order) gives, bit for
    bit, mapped onto ascending frequency; unreached rows are NaN and not converged; the final state
    is the Fourier series of the last row at the sin drive's phase 0."""
    from resonator import hb

    m = Model(**paper_mechanics(kem_rest_N_per_A=KEM, cubic_stiffness_N_per_m3=126e6))
    f = np.linspace(240.0, 340.0, 41)
    levels = [0.01, 0.05, 0.08]
    p = m.pack()
    H, N = hb._check_harmonics(hb.DEFAULT_HARMONICS, None, p)
    for direction in ("both", "up", "down"):
        res = sweep(m, f, levels, direction, method="hb")
        for a, level in enumerate(levels):
            for d, name in enumerate(res.directions):
                order = f if name == "up" else f[::-1].copy()
                x, zmax, zmin, jump, status, done, _, _ = hb._sweep_one(p, math.sqrt(2) * level, order, H, N,
                                                                       hb.DEFAULT_TOL)
                assert status == 0 and done == f.size
                back = slice(None) if name == "up" else slice(None, None, -1)
                assert np.array_equal(res.amplitude_m[a, d], (0.5 * (zmax - zmin))[back])
                assert np.array_equal(res.offset_m[a, d], x[:, 0][back])
                assert np.array_equal(res.phase_rad[a, d], hb._fundamental_phase(x)[back])
                assert np.array_equal(res.fold_passed[a, d], jump[back])
                c, w = x[-1], 2 * np.pi * order[-1]
                t = -0.5 * np.pi / w     # sin(ωt') = cos(ωt' − π/2): the cos-drive time of sin phase 0
                h = np.arange(1, (c.size - 1) // 2 + 1)
                z = c[0] + np.sum(c[1::2] * np.cos(h * w * t) + c[2::2] * np.sin(h * w * t))
                v = np.sum(h * w * (c[2::2] * np.cos(h * w * t) - c[1::2] * np.sin(h * w * t)))
                assert res.final_state[a, d] == pytest.approx([z, v], rel=1e-12, abs=1e-12 * abs(v))


def test_hb_sweeps_that_stop_early_hold_nan_and_an_escape_is_an_error_in_both_engines():
    """A softening spring driven hard: the up sweep escapes, the down sweep then stops without a
    solution; both engines raise the same escape error (level, direction, frequency), whichever
    direction failed last."""
    from resonator import hb

    m = Model(mass_kg=6.78e-6, stiffness_N_per_m=19.1, damping_N_s_per_m=0.00085, kem_rest_N_per_A=0.004,
              cubic_stiffness_N_per_m3=-2e8)
    f = np.linspace(150.0, 400.0, 50)
    big = float(np.geomspace(0.01, 2.0, 12)[6]) / math.sqrt(2)
    errors = []
    for method in ("hb", "time"):
        with pytest.raises(InputError, match="escape") as exc:
            sweep(m, f, [big], "both", method=method)
        errors.append(str(exc.value))
    assert errors[0] == errors[1] and "up sweep" in errors[0]
    assert hb.sweep_packed(m.pack(), big * math.sqrt(2), f, "both").status == "escaped"
    # sweeps that stop without escaping (a numerical blow-up of a unit-slip k_nl): nothing is data,
    # and the message names each level's failure
    stiff = Model(mass_kg=6.78e-6, stiffness_N_per_m=19.1, damping_N_s_per_m=0.00085, kem_rest_N_per_A=0.004,
                  cubic_stiffness_N_per_m3=1e20)
    res = sweep(stiff, np.linspace(250.0, 290.0, 9), [0.01, 0.08], "both", method="hb")
    assert res.status == "not_converged" and not res.converged.any() and np.isnan(res.amplitude_m).all()
    assert "10 mA rms: up sweep" in res.message and "80 mA rms: up sweep" in res.message
    assert "blew up numerically" in res.message and "escape" not in res.message.replace("no escape barrier", "")


def _jumps_reference(res, threshold):
    """SweepResult.jumps written per (level, direction) in sweep order, the plain way."""
    out = []
    for a, level in enumerate(res.current_rms_A):
        for d, name in enumerate(res.directions):
            idx = np.arange(res.frequency_Hz.size)[::1 if name == "up" else -1]
            amp, ok = res.amplitude_m[a, d, idx], res.converged[a, d, idx]
            for k in range(idx.size - 1):
                a0, a1 = amp[k], amp[k + 1]
                if not (ok[k] and ok[k + 1] and abs(a1 - a0) > threshold * max(a0, a1, 1e-300)):
                    continue
                evidence = bool(res.fold_passed[a, d, idx[k + 1]])
                if len(res.directions) == 2:
                    other = res.amplitude_m[a, 1 - d, idx]
                    oko = res.converged[a, 1 - d, idx]
                    evidence |= any(oko[q] and abs(amp[q] - other[q]) > 0.5 * threshold * max(amp[q], other[q])
                                    for q in (k, k + 1))
                if evidence:
                    out.append((float(level), name, float(res.frequency_Hz[idx[k]]),
                                float(res.frequency_Hz[idx[k + 1]]), float(a0), float(a1)))
    return out


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2 ** 31 - 1), nf=st.integers(2, 9), na=st.integers(1, 3),
       dirs=st.sampled_from([("up", "down"), ("up",), ("down",), ("down", "up")]))
def test_jumps_match_a_plain_loop(seed, nf, na, dirs):
    """The vectorised jump finder against the per-point loop above, on random amplitudes with steps,
    unconverged points and fold flags."""
    from resonator.steady import SweepResult

    rng = np.random.default_rng(seed)
    shape = (na, len(dirs), nf)
    amp = rng.choice([1e-6, 1.1e-6, 3e-6, 5e-6], size=shape) * rng.uniform(0.95, 1.05, size=shape)
    res = SweepResult(frequency_Hz=np.sort(rng.uniform(100, 400, nf)), current_rms_A=np.arange(1, na + 1) * 0.01,
                      directions=dirs, amplitude_m=amp, offset_m=np.zeros(shape), phase_rad=np.zeros(shape),
                      power_W={}, cycles=np.zeros(shape, int), converged=rng.random(shape) < 0.85,
                      error_estimate=np.zeros(shape), final_state=np.zeros(shape[:2] + (2,)), method="time",
                      status="ok", message="", fold_passed=rng.random(shape) < 0.2)
    got = [(j.current_rms_A, j.sweep, j.frequency_from_Hz, j.frequency_to_Hz, j.amplitude_from_m, j.amplitude_to_m)
           for j in res.jumps(0.25)]
    assert got == _jumps_reference(res, 0.25)
