"""The model-free third-difference noise: σ of white noise on any locally quadratic curve."""

import numpy as np
from hypothesis import given, settings, strategies as st

from resonator.diagnosis.common._noise import third_difference_sd


def test_recovers_white_noise_sigma_on_a_curve():
    rng = np.random.default_rng(3)
    x = np.linspace(0.0, 1.0, 200_000)
    sigma = 2.5e-3
    y = 0.3 + 2.0 * x - 1.5 * x**2 + sigma * rng.standard_normal(x.size)
    est = third_difference_sd([y])
    # the median of |Δ³ε| on 2e5 samples has a relative sd of about 0.3 %
    assert abs(est / sigma - 1.0) < 0.02


@settings(max_examples=30, deadline=None)
@given(a=st.floats(-1e3, 1e3), b=st.floats(-1e3, 1e3), c=st.floats(-1e3, 1e3))
def test_blind_to_any_quadratic(a, b, c):
    rng = np.random.default_rng(5)
    x = np.linspace(-1.0, 1.0, 4001)
    noise = 1e-2 * rng.standard_normal(x.size)
    base = third_difference_sd([noise])
    est = third_difference_sd([noise + a + b * x + c * x**2])
    assert abs(est - base) <= 1e-9 * (1.0 + abs(a) + abs(b) + abs(c))


def test_short_series_are_left_out_and_none_when_nothing_is_long_enough():
    assert third_difference_sd([np.arange(4.0)]) is None
    assert third_difference_sd([np.arange(4.0)], min_points=3) == 0.0
    rng = np.random.default_rng(1)
    long = rng.standard_normal(1000)
    assert third_difference_sd([long, np.array([1e9, -1e9, 1e9, -1e9])]) == third_difference_sd([long])
