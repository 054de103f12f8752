"""resonator.model.Model: validation, construction from a device, packing."""

import math

import numpy as np
import pytest

from emfield.device import paper_prototype
from emfield.errors import InputError
from resonator.model import Model
from _resonator_helpers import analytic_kem, analytic_table, paper_mechanics


# The packed layout is tested against its documentation in test_documented_layout.py.


@pytest.mark.parametrize("field,value", [("mass_kg", 0.0), ("stiffness_N_per_m", -1.0),
                                         ("damping_N_s_per_m", -1e-3), ("coulomb_force_N", -1.0),
                                         ("coulomb_smoothing_m_per_s", 0.0), ("mass_kg", math.nan),
                                         ("resistance_ohm", -0.1), ("mass_kg", "6e-6")])
def test_bad_values_raise_input_error(field, value):
    with pytest.raises(InputError, match=field):
        Model(**paper_mechanics(**{field: value}))


def test_coupling_checks():
    with pytest.raises(InputError, match="coupling"):
        Model(**paper_mechanics(coupling="tabel"))
    with pytest.raises(InputError, match="needs a k_em table"):
        Model(**paper_mechanics(coupling="table"))
    with pytest.raises(InputError, match="outside the k_em table"):
        Model(**paper_mechanics(coupling="table", table=analytic_table(), rest_offset_m=5e-3))


def test_replace_validates_and_suggests():
    m = Model(**paper_mechanics())
    m2 = m.replace(cubic_stiffness_N_per_m3=126e6)
    assert m2.cubic_stiffness_N_per_m3 == 126e6 and m.cubic_stiffness_N_per_m3 == 0.0
    with pytest.raises(InputError, match="did you mean 'cubic_stiffness_N_per_m3'"):
        m.replace(cubic_stiffnes_N_per_m3=1.0)
    with pytest.raises(InputError, match="mass_kg"):
        m.replace(mass_kg=-1.0)


def test_from_device_with_table():
    dev = paper_prototype()
    tab = analytic_table()
    m = Model.from_device(dev, table=tab)
    assert m.mass_kg == 6.78e-6 and m.stiffness_N_per_m == 19.1 and m.damping_N_s_per_m == 0.00085
    assert m.rest_offset_m == 0.55e-3 and m.resistance_ohm == 0.075 and m.coupling == "table"
    assert m.kem_rest_N_per_A == pytest.approx(float(analytic_kem(0.55e-3)), rel=1e-9)
    assert 1e-7 < m.inductance_H < 2e-7  # computed from the 8-turn winding
    assert m.natural_frequency_Hz == pytest.approx(267.13, abs=0.01)  # Table 2 -> 267 Hz
    mc = Model.from_device(dev, table=tab, coupling="constant", cubic_stiffness_N_per_m3=126e6)
    assert mc.coupling == "constant" and mc.cubic_stiffness_N_per_m3 == 126e6
    assert mc.kem_rest_N_per_A == m.kem_rest_N_per_A
    with pytest.raises(InputError, match="did you mean"):
        Model.from_device(dev, table=tab, dampign_N_s_per_m=1.0)


def test_escape_displacement():
    m = Model(**paper_mechanics())
    assert m.escape_displacement_m() == math.inf
    soft = m.replace(cubic_stiffness_N_per_m3=-19.1e6)
    assert soft.escape_displacement_m() == pytest.approx(1e-3)
    quad = m.replace(quadratic_stiffness_N_per_m2=19.1e3)
    assert quad.escape_displacement_m() == pytest.approx(1e-3)
    assert m.replace(cubic_stiffness_N_per_m3=126e6).escape_displacement_m() == math.inf
