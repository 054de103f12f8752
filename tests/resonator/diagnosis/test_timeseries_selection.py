"""resonator.diagnosis.timeseries._selection: the held-out test's statistics against closed forms and a
seeded Monte Carlo: the effective sample count of a correlated residual and the standard error of the
held-out improvement."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import lfilter

from resonator.diagnosis.timeseries import _selection as selection


def _ar1(phi: float, n: int, rng) -> np.ndarray:
    """x_i = phi x_(i-1) + e_i, started from the stationary distribution."""
    e = rng.standard_normal(n)
    x_before = rng.standard_normal() / np.sqrt(1.0 - phi ** 2)
    return lfilter([1.0], [1.0, -phi], e, zi=[phi * x_before])[0]


@pytest.mark.parametrize("phi", [0.5, 0.8])
def test_effective_samples_of_an_ar1_residual(phi):
    # AR(1): rho_k = phi^k, so n_eff = n / (1 + 2 sum_k phi^k) = n (1 - phi) / (1 + phi). The estimate
    # sums the sample ACF up to its first zero, whose positive noise before that zero makes it a few
    # percent conservative (fewer samples, a wider standard error), never optimistic
    n = 100_000
    x = _ar1(phi, n, np.random.default_rng(7))
    closed = n * (1 - phi) / (1 + phi)
    assert 0.92 * closed <= selection._effective_samples(x) <= 1.01 * closed


def test_white_noise_counts_every_sample():
    n = 20_000
    x = np.random.default_rng(11).standard_normal(n)
    assert 0.92 * n <= selection._effective_samples(x) <= n


def test_improvement_standard_error_matches_the_spread_over_noise_draws():
    # e_b = noise, e_a = e_b + a fixed misfit delta: the mean of e_a² − e_b² scatters over noise draws
    # with 2·rms(delta)·sigma/sqrt(n) (white noise), which is what _improvement reports
    rng = np.random.default_rng(5)
    n, sigma = 2000, 1e-6
    delta = 0.3e-6 * np.sin(np.linspace(0.0, 40.0 * np.pi, n))
    means, ses = [], []
    for _ in range(400):
        e_b = sigma * rng.standard_normal(n)
        mean, se = selection._improvement(e_b + delta, e_b)
        means.append(mean)
        ses.append(se)
    assert np.mean(means) == pytest.approx(np.mean(delta ** 2), rel=0.05)
    assert np.std(means) == pytest.approx(np.median(ses), rel=0.1)
