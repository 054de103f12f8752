"""emfield._loop: closed-form k_em (coaxial-loop mutual inductances) against Magpylib and scipy."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import special

import emfield
from emfield._loop import loop_mutual_per_mu0, winding_kem
from emfield.geometry import cross_section_rule


def _closed_form(device, s, quadrature):
    m, c = device.magnet, device.coil
    rule = cross_section_rule(quadrature)
    return winding_kem(np.asarray(s, dtype=float), m.radius_m, m.height_m, m.polarization_T, c.first_turn_radius_m,
                       c.pitch_m, c.turns_per_layer, c.layers, c.wire_radius_m, rule.dx, rule.dy, rule.weight)


def _multilayer():
    return emfield.Device(
        magnet=emfield.Magnet(diameter_m=1.2e-3, height_m=0.9e-3, polarization_T=1.3),
        coil=emfield.Coil(inner_radius_m=0.9e-3, wire_radius_m=35e-6, turns=36, layers=3, insulation_m=4e-6),
    )


@pytest.mark.parametrize("make", [emfield.paper_prototype, _multilayer])
@pytest.mark.parametrize("quadrature", [1, 3])
def test_closed_form_equals_magpylib_per_turn_table(make, quadrature):
    device = make()
    table = emfield.build_table(device, "per_turn", quadrature, (-3e-3, 3e-3), 601)
    kem = _closed_form(device, table.z_m, quadrature)
    ref = table.kem_N_per_A
    away = np.abs(ref) > 1e-3 * np.abs(ref).max()  # away from the zero of k_em (s = 0 and far out)
    assert away.sum() > 400
    assert np.max(np.abs(kem[away] / ref[away] - 1.0)) <= 1e-9
    assert np.max(np.abs(kem - ref)) <= 1e-12 * np.abs(ref).max()


def _mutual_legendre(a, r, d):
    # Maxwell's formula with scipy's Legendre K, E (parameter m = k^2)
    m = 4 * a * r / ((a + r) ** 2 + d ** 2)
    k = math.sqrt(m)
    return math.sqrt(a * r) * ((2 / k - k) * special.ellipk(m) - 2 / k * special.ellipe(m))


@pytest.mark.parametrize("a,r,d", [(0.75e-3, 1.06e-3, 0.0), (0.75e-3, 1.06e-3, 0.3e-3), (0.5e-3, 2e-3, 1.5e-3),
                                   (1e-3, 1.001e-3, 1e-6), (0.75e-3, 0.9e-3, -0.8e-3)])
def test_loop_mutual_is_maxwells_formula(a, r, d):
    assert loop_mutual_per_mu0(a, r, d) == pytest.approx(_mutual_legendre(a, r, d), rel=1e-12)


@settings(max_examples=30, deadline=None)
@given(s=st.floats(0.0, 2.5e-3), q=st.sampled_from([1, 2]))
def test_winding_kem_is_odd_in_s(s, q):
    # a winding centred on the coil centre: k_em(-s) = -k_em(s)
    device = _multilayer()
    k = _closed_form(device, [s, -s], q)
    # near s = 0 k_em is a cancellation of terms of the peak size (~5 mN/A): tolerance scaled to those
    assert k[1] == pytest.approx(-k[0], rel=1e-12, abs=1e-12 * 5e-3)
