"""fwnav.design.materials: the conductor table and the figure of merit 1/(rho_e rho_m), by hand."""

from __future__ import annotations

import pytest

from emfield.errors import InputError
from fwnav.design.materials import BUILTIN_MATERIALS, Material, conductance_per_mass


def test_conductance_per_mass_is_the_ratio_of_a_wires_conductance_to_its_mass():
    # a 1 m wire of 0.01 mm² section: G = A/(rho_e L), m = rho_m A L, so G/m = 1/(rho_e rho_m L²)
    area, length = 1e-8, 1.0
    for mat in BUILTIN_MATERIALS.values():
        g = area / (mat.resistivity_ohm_m * length)
        m = mat.density_kg_per_m3 * area * length
        assert conductance_per_mass(mat) == pytest.approx(g / m * length ** 2, rel=1e-12)
    # handbook values at 20 °C: aluminium carries the most current per kilogram, silver the least
    ranked = sorted(BUILTIN_MATERIALS, key=lambda n: conductance_per_mass(BUILTIN_MATERIALS[n]), reverse=True)
    assert ranked == ["aluminium", "copper", "silver"]
    assert conductance_per_mass(BUILTIN_MATERIALS["copper"]) == pytest.approx(1.0 / (1.68e-8 * 8960.0), rel=1e-12)


@pytest.mark.parametrize("key,value", [("resistivity_ohm_m", 0.0), ("resistivity_ohm_m", float("nan")),
                                       ("density_kg_per_m3", -1.0), ("density_kg_per_m3", True)])
def test_a_material_refuses_a_value_that_is_not_a_positive_number(key, value):
    good = {"resistivity_ohm_m": 1.7e-8, "density_kg_per_m3": 8900.0}
    with pytest.raises(InputError, match=rf"material 'brass': {key} expected a finite number > 0"):
        Material("brass", **{**good, key: value})
