"""Ring-down faults of issue 23 item 11, against the closed form of the damped oscillator: a pure
exponential is not amplitude-dependent damping, flat tops are left out, a gap in time is bridged,
a time column in milliseconds is named, and adequacy follows ADEQUACY_RATIO."""

import math

import numpy as np
import pytest

from emfield.errors import InputError
from resonator.diagnosis.common._noise import decay_extremum_sd
from resonator.diagnosis.common.parameters import ADEQUACY_RATIO
from resonator.diagnosis.diagnose import _adequacy_text, _check_ringdown_frequency
from resonator.diagnosis.measured.plausibility import _series_flags
from resonator.diagnosis.sweeps import _features as F
from resonator.diagnosis.sweeps._extrema import ringdown_extrema
from resonator.diagnosis.sweeps._model import RingDownBlock

# the linear paper prototype: m, k, R
WN = math.sqrt(19.1 / 6.78e-6)
ZETA = 0.00085 / (2 * 6.78e-6 * WN)
WD = WN * math.sqrt(1 - ZETA ** 2)
A0 = 50e-6


def _decay(rate_Hz, noise_rel, seed, duration_s=0.1):
    rng = np.random.default_rng(seed)
    t = np.arange(int(duration_s * rate_Hz)) / rate_Hz
    x = A0 * np.exp(-ZETA * WN * t) * np.cos(WD * t + 0.3) + noise_rel * A0 * rng.standard_normal(t.size)
    return t, x


def _curvature_sigma(ex):
    e = np.abs(ex.extrema_m)
    sd = decay_extremum_sd([(e / e[0], ex.index)])
    return F.ringdown(ex.t_s - ex.t_s[0], ex.extrema_m, sd)[0]


@pytest.mark.parametrize("rate_Hz", [5e3, 2e4])
@pytest.mark.parametrize("noise_rel", [0.002, 0.005, 0.01, 0.02])
def test_a_pure_exponential_is_not_amplitude_dependent_damping(rate_Hz, noise_rel):
    # before: the largest noisy sample of each peak biased the tail 20-30 % upwards (up to 25 σ)
    for seed in range(6):
        t, x = _decay(rate_Hz, noise_rel, seed)
        ex = ringdown_extrema(t, x, np.ones(t.size, dtype=bool))
        env = A0 * np.exp(-ZETA * WN * ex.t_s)
        assert abs(np.mean(np.abs(ex.extrema_m[-5:]) / env[-5:] - 1)) < 0.08, seed
        f = _curvature_sigma(ex)
        assert not f["significant"], (seed, f["text"])


def test_flat_tops_of_a_clipped_decay_are_left_out():
    t, x = _decay(2e4, 0.005, 1)
    x = np.clip(x, -30e-6, 30e-6)
    ex = ringdown_extrema(t, x, np.ones(t.size, dtype=bool))
    # the envelope 50 µm·e^{-ζωt} stays above 30 µm for ln(5/3)/(ζω) = 8.1 ms: four half cycles
    assert ex.clip_levels_m == pytest.approx((-30e-6, 30e-6))
    assert ex.clipped_half_cycles == 4
    assert np.max(np.abs(ex.extrema_m)) < 30e-6
    env = A0 * np.exp(-ZETA * WN * ex.t_s)
    assert np.max(np.abs(np.abs(ex.extrema_m[:8]) / env[:8] - 1)) < 0.02
    assert not _curvature_sigma(ex)["significant"]
    # the same decay unclipped has no flat top
    t, x = _decay(2e4, 0.005, 1)
    assert ringdown_extrema(t, x, np.ones(t.size, dtype=bool)).clipped_half_cycles == 0


def test_a_gap_in_time_is_bridged_and_no_sample_after_it_is_an_outlier():
    t, x = _decay(2e4, 0.005, 2)
    keep = ~((t > 0.02) & (t < 0.03))
    t, x = t[keep], x[keep]
    drop, outl = _series_flags(x, t)
    assert outl.size == 0 and drop.size == 0
    ex = ringdown_extrema(t, x, np.ones(t.size, dtype=bool))
    assert len(ex.gaps_s) == 1 and ex.gaps_s[0][0] == pytest.approx(0.02, abs=1e-4)
    assert ex.t_s[-1] > 0.03                        # fitted across the gap
    # the half-cycle numbers follow the closed-form half period through the gap
    half = math.pi / WD
    assert np.all(ex.index == np.rint((ex.t_s - ex.t_s[0]) / half))
    assert np.any(np.diff(ex.index) > 1)


def test_time_in_milliseconds_is_named():
    t, x = _decay(2e4, 0.005, 3)
    ex = ringdown_extrema(t * 1e3, x, np.ones(t.size, dtype=bool))
    block = RingDownBlock(ex.t_s - ex.t_s[0], ex.extrema_m, "rd.csv", ex.index)
    with pytest.raises(InputError, match=r"rd.csv: time_s looks like milliseconds: ring-down at 0.26\d+ Hz, "
                                         r"sweeps at 267 Hz"):
        _check_ringdown_frequency([block], 267.0, None)
    ex = ringdown_extrema(t, x, np.ones(t.size, dtype=bool))
    _check_ringdown_frequency([RingDownBlock(ex.t_s - ex.t_s[0], ex.extrema_m, "rd.csv", ex.index)], 267.0, None)


def test_a_model_above_the_noise_is_not_said_to_fit_it():
    ad = {"heldout_residual_rel": 0.0209, "noise_rel": 0.0092, "ratio": 0.0209 / 0.0092, "remaining": "",
          "adequate": True}
    text = _adequacy_text(ad, "the selected model")
    assert "fits to the data's own noise" not in text and f"stays within {ADEQUACY_RATIO:g} times" in text
    assert "2.27 times the noise" in text
    ad.update(ratio=0.9, heldout_residual_rel=0.0083)
    assert "fits to the data's own noise" in _adequacy_text(ad, "the selected model")
