"""Shared force kernels of resonator.force_kernels against their closed forms."""

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from resonator import force_kernels
from resonator import layout
from resonator.model import Model
from _resonator_helpers import analytic_dkem, analytic_kem, analytic_table, paper_mechanics

finite = st.floats(-1e3, 1e3, allow_nan=False)


def _p(**kw):
    return Model(**paper_mechanics(**kw)).pack()


def test_indices_are_the_documented_layout():
    names = ["P_MASS", "P_DAMP", "P_K", "P_KNL", "P_K2", "P_C2", "P_FC", "P_VSMOOTH", "P_COUPLING",
             "P_KEM0", "P_ZREST", "P_RB", "P_L", "P_TAB_N", "P_TAB_Z0", "P_TAB_DZ"]
    assert [getattr(layout, n) for n in names] == list(range(16))
    assert layout.P_TAB == layout.P_FIXED_SIZE == 16


@settings(deadline=None, derandomize=True, max_examples=60)
@given(z=st.floats(-1e-3, 1e-3), v=st.floats(-1.0, 1.0), knl=finite, k2=finite,
       c2=st.floats(0, 1e-2), fc=st.floats(0, 1e-3))
def test_internal_force_closed_form(z, v, knl, k2, c2, fc):
    p = _p(cubic_stiffness_N_per_m3=knl * 1e6, quadratic_stiffness_N_per_m2=k2 * 1e3,
           quadratic_damping_N_s2_per_m2=c2, coulomb_force_N=fc, coulomb_smoothing_m_per_s=1e-3)
    ref = (19.1 * z + knl * 1e6 * z ** 3 + k2 * 1e3 * z ** 2 + 0.00085 * v + c2 * v * abs(v)
           + fc * math.tanh(v / 1e-3))
    scale = 19.1 * abs(z) + abs(knl) * 1e6 * abs(z) ** 3 + abs(k2) * 1e3 * z * z + 1e-3 * abs(v) + fc + 1e-300
    assert abs(force_kernels.internal_force(z, v, p) - ref) <= 1e-13 * scale


@settings(deadline=None, derandomize=True, max_examples=40)
@given(z=st.floats(-1e-3, 1e-3), v=st.floats(-0.5, 0.5))
def test_tangents_match_finite_differences(z, v):
    p = _p(cubic_stiffness_N_per_m3=126e6, quadratic_stiffness_N_per_m2=2e3,
           quadratic_damping_N_s2_per_m2=3e-3, coulomb_force_N=1e-4, coulomb_smoothing_m_per_s=1e-2)
    hz, hv = 1e-7, 1e-5
    dz = (force_kernels.internal_force(z + hz, v, p) - force_kernels.internal_force(z - hz, v, p)) / (2 * hz)
    dv = (force_kernels.internal_force(z, v + hv, p) - force_kernels.internal_force(z, v - hv, p)) / (2 * hv)
    assert force_kernels.internal_force_dz(z, v, p) == pytest.approx(dz, rel=1e-6, abs=1e-9)
    assert force_kernels.internal_force_dv(z, v, p) == pytest.approx(dv, rel=1e-5, abs=1e-9)


def test_potential_energy_is_the_integral_of_the_spring_force():
    p = _p(cubic_stiffness_N_per_m3=126e6, quadratic_stiffness_N_per_m2=-4e3)
    z = np.linspace(-4e-4, 4e-4, 4001)
    spring = np.array([force_kernels.internal_force(x, 0.0, p) for x in z])
    # trapezoid integral of the force from 0 to z equals the stored energy
    e = np.array([force_kernels.potential_energy(x, p) for x in z])
    mid = 2000
    cum = np.concatenate([[0.0], np.cumsum(0.5 * (spring[1:] + spring[:-1]) * np.diff(z))])
    assert np.allclose(e - e[mid], cum - cum[mid], rtol=1e-6, atol=1e-6 * e.max())


def test_constant_gain():
    p = _p(kem_rest_N_per_A=0.0123)
    assert force_kernels.gain(3e-4, p) == 0.0123
    assert force_kernels.gain_slope(3e-4, p) == 0.0
    assert force_kernels.table_range(p) == (-math.inf, math.inf)


def test_table_gain_follows_the_table_at_rest_offset_plus_z():
    tab = analytic_table()
    m = Model(**paper_mechanics(coupling="table", table=tab, rest_offset_m=0.55e-3,
                                kem_rest_N_per_A=float(analytic_kem(0.55e-3))))
    p = m.pack()
    for z in np.linspace(-1e-3, 1e-3, 17):
        assert force_kernels.gain(z, p) == pytest.approx(float(analytic_kem(0.55e-3 + z)), rel=1e-8, abs=1e-12)
        assert force_kernels.gain_slope(z, p) == pytest.approx(float(analytic_dkem(0.55e-3 + z)), rel=1e-5, abs=1e-7)
    lo, hi = force_kernels.table_range(p)
    assert lo == pytest.approx(-3e-3 - 0.55e-3) and hi == pytest.approx(3e-3 - 0.55e-3)
