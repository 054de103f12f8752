"""emfield.interp_kernels: cubic Hermite kernel on a uniform grid."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from emfield.interp_kernels import kem_interp, kem_interp_array, kem_interp_slope, kem_interp_slope_array

Z0, DZ, N = -1.0, 0.05, 41


def _grid():
    return Z0 + DZ * np.arange(N)


def _cubic(x):
    return 0.3 * x ** 3 - 1.1 * x ** 2 + 0.7 * x - 0.2


def _dcubic(x):
    return 0.9 * x ** 2 - 2.2 * x + 0.7


@settings(deadline=None, derandomize=True, max_examples=200)
@given(st.floats(min_value=Z0, max_value=Z0 + DZ * (N - 1)))
def test_cubic_reproduced_exactly(s):
    z = _grid()
    kem, dkem = _cubic(z), _dcubic(z)
    assert kem_interp(s, Z0, DZ, kem, dkem) == pytest.approx(_cubic(s), abs=1e-12)
    assert kem_interp_slope(s, Z0, DZ, kem, dkem) == pytest.approx(_dcubic(s), abs=1e-11)


def test_nodes_hit_exactly_and_c1_continuity():
    z = _grid()
    kem, dkem = np.sin(3 * z), 3 * np.cos(3 * z)
    for j in range(1, N - 1):
        s = z[j]
        eps = 1e-9
        assert kem_interp(s, Z0, DZ, kem, dkem) == pytest.approx(kem[j], abs=1e-14)
        left = kem_interp_slope(s - eps, Z0, DZ, kem, dkem)
        right = kem_interp_slope(s + eps, Z0, DZ, kem, dkem)
        assert left == pytest.approx(right, abs=1e-6)
        assert right == pytest.approx(dkem[j], abs=1e-6)


def test_fourth_order_convergence():
    errs = []
    for n in (21, 41, 81):
        z = np.linspace(0.0, 1.0, n)
        dz = z[1] - z[0]
        kem, dkem = np.sin(4 * z), 4 * np.cos(4 * z)
        s = np.linspace(0.0, 1.0, 1001)
        errs.append(np.max(np.abs(kem_interp_array(s, 0.0, dz, kem, dkem) - np.sin(4 * s))))
    rates = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(rates > 3.7), rates


def test_outside_holds_end_value_with_zero_slope():
    z = _grid()
    kem, dkem = _cubic(z), _dcubic(z)
    for s in (Z0 - 1.0, Z0 - 1e-12):
        assert kem_interp(s, Z0, DZ, kem, dkem) == kem[0]
        assert kem_interp_slope(s, Z0, DZ, kem, dkem) == 0.0
    hi = Z0 + DZ * (N - 1)
    assert kem_interp(hi + 0.3, Z0, DZ, kem, dkem) == kem[-1]
    assert kem_interp_slope(hi + 0.3, Z0, DZ, kem, dkem) == 0.0
    assert kem_interp(hi, Z0, DZ, kem, dkem) == pytest.approx(kem[-1], abs=1e-14)


def test_slope_is_derivative_of_value():
    z = _grid()
    kem, dkem = np.tanh(2 * z), 2 / np.cosh(2 * z) ** 2
    s = np.linspace(Z0 + 0.01, Z0 + DZ * (N - 1) - 0.01, 97)
    h = 1e-6
    fd = (kem_interp_array(s + h, Z0, DZ, kem, dkem) - kem_interp_array(s - h, Z0, DZ, kem, dkem)) / (2 * h)
    np.testing.assert_allclose(kem_interp_slope_array(s, Z0, DZ, kem, dkem), fd, atol=1e-7)
