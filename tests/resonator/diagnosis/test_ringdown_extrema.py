"""Half-cycle extrema of measured free decays: a record sampled far faster than it oscillates,
with noise at the zero crossings, against the closed form of the damped oscillator."""

import math

import numpy as np
import pytest

from resonator.diagnosis.sweeps._extrema import half_cycle_extrema

F_N_HZ = 230.0
ZETA = 0.03
SNR = 600.0          # initial amplitude over the noise sigma


def _record(rate_Hz, duration_s, seed=0, snr=SNR):
    rng = np.random.default_rng(seed)
    t = np.arange(int(duration_s * rate_Hz)) / rate_Hz
    wn = 2 * math.pi * F_N_HZ
    wd = wn * math.sqrt(1 - ZETA ** 2)
    amp = 50e-6
    x = amp * np.exp(-ZETA * wn * t) * np.cos(wd * t + 0.3)
    return t, x + amp / snr * rng.standard_normal(t.size)


def _frequency_and_damping(tt, ee):
    """f_d from the extrema spacing, ζ from the log decrement (straight line fits)."""
    k = np.arange(tt.size)
    half = np.polyfit(k, tt, 1)[0]
    slope = np.polyfit(tt, np.log(np.abs(ee)), 1)[0]
    fd = 1.0 / (2.0 * half)
    wd = 2 * math.pi * fd
    # envelope e^{-ζ ω_n t}, ω_d = ω_n √(1-ζ²): ζ = s/√(s² + ω_d²) with s = -slope
    s = -slope
    return fd, s / math.sqrt(s * s + wd * wd)


def test_1MHz_ringdown_with_noise_at_the_crossings_gives_f_and_damping():
    t, x = _record(1e6, 0.12)
    tt, ee = half_cycle_extrema(t, x, np.ones(t.size, dtype=bool))
    # the record decays e^{-ζ ω t} to 0.6 % of its start in 0.12 s: above 10 noise sigmas for ≈ 46 half cycles
    assert ee.size >= 40
    assert np.all(np.sign(ee[1:]) == -np.sign(ee[:-1]))
    fd, zeta = _frequency_and_damping(tt, ee)
    assert fd == pytest.approx(F_N_HZ * math.sqrt(1 - ZETA ** 2), rel=1e-4)
    assert zeta == pytest.approx(ZETA, rel=0.01)


def test_coarse_ringdown_extrema_on_the_envelope():
    # 25 samples per cycle and little noise: every extremum within 1 % of the envelope (five-sample parabola)
    t, x = _record(25 * F_N_HZ, 0.12, snr=1e4)
    tt, ee = half_cycle_extrema(t, x, np.ones(t.size, dtype=bool))
    wn = 2 * math.pi * F_N_HZ
    env = 50e-6 * np.exp(-ZETA * wn * tt)
    assert ee.size >= 40
    assert np.max(np.abs(np.abs(ee) / env - 1)) < 0.01
    fd, zeta = _frequency_and_damping(tt, ee)
    assert fd == pytest.approx(F_N_HZ * math.sqrt(1 - ZETA ** 2), rel=1e-3)
    assert zeta == pytest.approx(ZETA, rel=0.02)
