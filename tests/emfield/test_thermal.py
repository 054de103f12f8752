"""emfield.thermal: the coil's current density and steady temperature rise, by hand."""

from __future__ import annotations

import math

import pytest

from emfield import Coil
from emfield.thermal import CONVECTION_W_PER_M2_K, current_density_A_per_m2, temperature_rise_K


def test_density_and_rise_of_a_two_layer_coil():
    coil = Coil(inner_radius_m=1.0e-3, wire_radius_m=50e-6, turns=16, layers=2, insulation_m=5e-6)
    # 8 turns a layer at pitch 110 um: 0.88 mm high; outer radius 1.0 + 2 x 0.11 = 1.22 mm
    surface_m2 = 2 * math.pi * 1.22e-3 * 0.88e-3
    assert current_density_A_per_m2(coil, -0.05) == pytest.approx(0.05 / (math.pi * 50e-6 ** 2), rel=1e-14)
    assert temperature_rise_K(coil, 0.2, 0.05) == pytest.approx(
        0.2 * 0.05 ** 2 / (CONVECTION_W_PER_M2_K * surface_m2), rel=1e-12)
