"""emfield.winding: the one winding geometry, for a Coil and for arrays of designs alike."""

from __future__ import annotations

import math

import numpy as np
import pytest

from emfield import Coil
from emfield.coupling import coil_resistance_ohm, wire_length_m
from emfield.geometry import turn_centres
from emfield.winding import (first_turn_radius_m, winding_pitch_m, winding_wire_length_m, wire_mass_kg,
                             wire_resistance_ohm)

COILS = [Coil(inner_radius_m=1.0e-3, wire_radius_m=50e-6, turns=8, layers=1),
         Coil(inner_radius_m=0.9e-3, wire_radius_m=40e-6, turns=24, layers=3, insulation_m=3e-6),
         Coil(inner_radius_m=1.2e-3, wire_radius_m=25e-6, turns=60, layers=5, resistivity_ohm_m=2.65e-8)]


@pytest.mark.parametrize("coil", COILS, ids=["1 layer", "3 layers", "5 layers"])
def test_closed_form_wire_length_is_the_sum_over_the_turn_centres(coil):
    # the explicit turn-by-turn sum, written out here from the winding convention
    radii = [coil.inner_radius_m + coil.wire_radius_m + coil.insulation_m
             + 2.0 * (coil.wire_radius_m + coil.insulation_m) * layer
             for layer in range(coil.layers) for _ in range(coil.turns // coil.layers)]
    explicit = math.fsum(2.0 * math.pi * r for r in radii)
    assert wire_length_m(coil) == pytest.approx(explicit, rel=1e-14)
    assert float(np.sum(2.0 * math.pi * turn_centres(coil).r_m)) == pytest.approx(explicit, rel=1e-14)
    area = math.pi * coil.wire_radius_m ** 2
    assert coil_resistance_ohm(coil) == pytest.approx(coil.resistivity_ohm_m * explicit / area, rel=1e-14)


def test_arrays_of_designs_give_each_coils_values():
    a = np.array([c.wire_radius_m for c in COILS])
    ins = np.array([c.insulation_m for c in COILS])
    inner = np.array([c.inner_radius_m for c in COILS])
    tpl = np.array([c.turns_per_layer for c in COILS])
    layers = np.array([c.layers for c in COILS])
    rho = np.array([c.resistivity_ohm_m for c in COILS])
    pitch = winding_pitch_m(a, ins)
    length = winding_wire_length_m(first_turn_radius_m(inner, a, ins), pitch, tpl, layers)
    np.testing.assert_array_equal(pitch, [c.pitch_m for c in COILS])
    np.testing.assert_array_equal(length, [wire_length_m(c) for c in COILS])
    np.testing.assert_array_equal(wire_resistance_ohm(rho, length, a), [coil_resistance_ohm(c) for c in COILS])
    # copper, 8.96 g/cm³: the conductor's volume times its density
    np.testing.assert_allclose(wire_mass_kg(8960.0, length, a), 8960.0 * math.pi * a ** 2 * length, rtol=1e-15)
