"""emfield.geometry: turn centres and the wire cross-section rule."""

from __future__ import annotations

import math

import numpy as np
import pytest

from emfield.device import Coil
from emfield.errors import InputError
from emfield.geometry import cross_section_rule, turn_centres


def test_turn_centres_paper_coil():
    c = Coil(inner_radius_m=1.0e-3, wire_radius_m=60e-6, turns=8, layers=1)
    t = turn_centres(c)
    np.testing.assert_allclose(t.r_m, np.full(8, 1.06e-3), rtol=1e-15)
    np.testing.assert_allclose(t.z_m, (np.arange(8) - 3.5) * 120e-6, rtol=0, atol=1e-18)


def test_turn_centres_layers_and_insulation():
    c = Coil(inner_radius_m=1.0e-3, wire_radius_m=50e-6, turns=6, layers=2, insulation_m=5e-6)
    t = turn_centres(c)
    pitch = 2 * 55e-6
    np.testing.assert_allclose(np.unique(t.r_m), [1.055e-3, 1.055e-3 + pitch], rtol=1e-14)
    np.testing.assert_allclose(np.unique(t.z_m), [-pitch, 0.0, pitch], atol=1e-18)
    assert c.height_m == pytest.approx(3 * pitch)


@pytest.mark.parametrize("order", [2, 3, 4, 6])
def test_rule_exact_for_polynomials(order):
    rule = cross_section_rule(order)
    assert rule.weight.sum() == pytest.approx(1.0, abs=1e-15)
    # Mean of x^p y^q over the unit disc: 0 unless both even; then known closed form.
    for p in range(0, 2 * order):
        for q in range(0, 2 * order - p):
            num = np.sum(rule.weight * rule.dx ** p * rule.dy ** q)
            if p % 2 or q % 2:
                exact = 0.0
            else:
                # (1/pi) * int r^(p+q+1) dr * int cos^p sin^q dtheta
                exact = (2 * math.gamma((p + 1) / 2) * math.gamma((q + 1) / 2) / math.gamma((p + q + 2) / 2)
                         / (p + q + 2)) / math.pi
            assert num == pytest.approx(exact, abs=1e-14), (p, q)


def test_order_one_is_the_filament():
    rule = cross_section_rule(1)
    assert rule.dx.tolist() == [0.0] and rule.dy.tolist() == [0.0] and rule.weight.tolist() == [1.0]


@pytest.mark.parametrize("bad", [0, -1, 99, 2.0, True])
def test_bad_order(bad):
    with pytest.raises(InputError, match="quadrature"):
        cross_section_rule(bad)
