"""resonator.model.Model: validation, construction from a device, packing."""

import math

import numpy as np
import pytest

from emfield.device import paper_prototype
from emfield.errors import InputError
from resonator import layout as K
from resonator.model import Model
from _resonator_helpers import analytic_kem, analytic_table, paper_mechanics


def test_pack_layout_constant():
    m = Model(**paper_mechanics(cubic_stiffness_N_per_m3=126e6, quadratic_stiffness_N_per_m2=5.0,
                                quadratic_damping_N_s2_per_m2=1e-3, coulomb_force_N=2e-5,
                                coulomb_smoothing_m_per_s=3e-4, inductance_H=1.4e-7, rest_offset_m=5e-4))
    p = m.pack()
    assert p.dtype == np.float64 and p.shape == (K.P_FIXED_SIZE,)
    expect = {K.P_MASS: 6.78e-6, K.P_DAMP: 0.00085, K.P_K: 19.1, K.P_KNL: 126e6, K.P_K2: 5.0,
              K.P_C2: 1e-3, K.P_FC: 2e-5, K.P_VSMOOTH: 3e-4, K.P_COUPLING: 0.0, K.P_KEM0: 0.01,
              K.P_ZREST: 5e-4, K.P_RB: 0.075, K.P_L: 1.4e-7, K.P_TAB_N: 0.0}
    for i, v in expect.items():
        assert p[i] == v


def test_pack_layout_table():
    tab = analytic_table(points=101)
    m = Model(**paper_mechanics(coupling="table", table=tab, rest_offset_m=0.5e-3))
    p = m.pack()
    n = 101
    assert p.shape == (K.P_FIXED_SIZE + 2 * n,)
    assert p[K.P_COUPLING] == 1.0 and p[K.P_TAB_N] == n
    assert p[K.P_TAB_Z0] == tab.z0_m and p[K.P_TAB_DZ] == pytest.approx(tab.dz_m)
    assert np.array_equal(p[K.P_TAB:K.P_TAB + n], tab.kem_N_per_A)
    assert np.array_equal(p[K.P_TAB + n:], tab.dkem_dz_N_per_A_m)
    assert m.table_z_range_m == pytest.approx((-3.5e-3, 2.5e-3))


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
