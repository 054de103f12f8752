"""fwnav.design.recheck.effective_coupling: the sin²-weighted k_em over the stroke, against closed forms
of polynomial couplings and scipy's adaptive quadrature of a smooth one."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad

from _resonator_helpers import analytic_kem
from fwnav.design.recheck import effective_coupling


class _Polynomial:
    """A table whose k_em(s) is a polynomial (only kem_at is read)."""

    def __init__(self, *coef):
        self.coef = coef

    def kem_at(self, s):
        return np.polyval(self.coef[::-1], np.asarray(s, dtype=float))


class _Smooth:
    """k_em(s) = the closed-form coupling of the test helpers (a magnet-in-coil shape, odd in s)."""

    def kem_at(self, s):
        return analytic_kem(s)


@pytest.mark.parametrize("rest,amp", [(0.0, 1e-4), (4e-4, 2.5e-4), (-3e-4, 5e-4)])
def test_polynomial_couplings_give_their_closed_forms(rest, amp):
    # (2/pi) int_0^pi (c0 + c1 s + c2 s²) sin²t dt with s = rest - A cos t:
    # = c0 + c1 rest + c2 (rest² + A²/4)   (the odd powers of cos t integrate to zero)
    c0, c1, c2 = 0.012, -3.0, 2e4
    expect = c0 + c1 * rest + c2 * (rest ** 2 + amp ** 2 / 4.0)
    assert effective_coupling(_Polynomial(c0, c1, c2), rest, amp) == pytest.approx(expect, rel=1e-13)
    assert effective_coupling(_Polynomial(c0), rest, amp) == pytest.approx(c0, rel=1e-14)


def test_a_smooth_coupling_matches_adaptive_quadrature():
    table = _Smooth()
    rest, amp = 5e-4, 8e-4
    ref, _ = quad(lambda t: float(analytic_kem(rest - amp * math.cos(t))) * math.sin(t) ** 2, 0.0, math.pi,
                  epsabs=0.0, epsrel=1e-13)
    # the midpoint rule on 256 nodes is spectral for this periodic integrand
    assert effective_coupling(table, rest, amp) == pytest.approx(2.0 / math.pi * ref, rel=1e-12)
