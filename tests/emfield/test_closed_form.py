"""emfield.loop_kernels: closed-form k_em (coaxial-loop mutual inductances) against Magpylib and scipy."""

from __future__ import annotations

import numpy as np
import pytest
from _elliptic_reference import loop_mutual_maxwell, maxwell_rounding
from hypothesis import given, settings
from hypothesis import strategies as st

import emfield
from emfield._elliptic_kernels import _mutual_map, agm_steps, loop_mutual_per_mu0
from emfield.loop_kernels import (shared_lattice, winding_kem,
                           winding_kem_grid)
from emfield.geometry import cross_section_rule


def _winding_args(device, quadrature):
    m, c = device.magnet, device.coil
    rule = cross_section_rule(quadrature)
    return (m.radius_m, m.height_m, m.polarization_T, c.first_turn_radius_m, c.pitch_m, c.turns_per_layer, c.layers,
            c.wire_radius_m, rule.dx, rule.dy, rule.weight)


def _closed_form(device, s, quadrature):
    return winding_kem(np.asarray(s, dtype=float), *_winding_args(device, quadrature))


def _multilayer():
    return emfield.Device(
        magnet=emfield.Magnet(diameter_m=1.2e-3, height_m=0.9e-3, polarization_T=1.3),
        coil=emfield.Coil(inner_radius_m=0.9e-3, wire_radius_m=35e-6, turns=36, layers=3, insulation_m=4e-6),
    )


def _commensurate():
    # pitch 60 um, height 0.5 mm and the table's 10 um step share a 10 um lattice
    return emfield.Device(
        magnet=emfield.Magnet(diameter_m=1.5e-3, height_m=0.5e-3, polarization_T=1.4),
        coil=emfield.Coil(inner_radius_m=1e-3, wire_radius_m=30e-6, turns=24, layers=2),
    )


def _close_to_the_rim():
    # inner radius 2 um outside the magnet: k_c ~ 1.7e-3, four square-root steps (the bundled space takes 2)
    return emfield.Device(
        magnet=emfield.Magnet(diameter_m=1.5e-3, height_m=0.5e-3, polarization_T=1.4),
        coil=emfield.Coil(inner_radius_m=0.752e-3, wire_radius_m=0.5e-6, turns=6, layers=1),
    )


@pytest.mark.parametrize("make", [emfield.paper_prototype, _multilayer, _commensurate])
@pytest.mark.parametrize("quadrature", [1, 3])
def test_closed_form_equals_magpylib_per_turn_table(make, quadrature):
    device = make()
    table = emfield.build_table(device, "per_turn", quadrature, (-3e-3, 3e-3), 601)
    step = float(table.z_m[1] - table.z_m[0])
    ref = table.kem_N_per_A
    away = np.abs(ref) > 1e-3 * np.abs(ref).max()  # away from the zero of k_em (s = 0 and far out)
    assert away.sum() > 400
    for kem in (_closed_form(device, table.z_m, quadrature),
                winding_kem_grid(table.z_m, step, *_winding_args(device, quadrature))):
        assert np.max(np.abs(kem[away] / ref[away] - 1.0)) <= 1e-9
        assert np.max(np.abs(kem - ref)) <= 1e-12 * np.abs(ref).max()


@pytest.mark.parametrize("quadrature", [1, 2])
def test_rim_coil_takes_more_agm_steps(quadrature):
    device = _close_to_the_rim()
    m, c = device.magnet, device.coil
    assert agm_steps((c.first_turn_radius_m - m.radius_m) / (c.first_turn_radius_m + m.radius_m)) == 4
    s = np.linspace(0.05e-3, 0.6e-3, 23)
    ref = emfield.compute_coupling(device, s, "per_turn", quadrature).kem_N_per_A
    assert np.max(np.abs(_closed_form(device, s, quadrature) / ref - 1.0)) <= 1e-9


def test_shared_distances_apply_and_change_nothing():
    device = _commensurate()
    s = 0.55e-3 + 100e-6 * np.linspace(-1.0, 1.0, 21)
    step = 10e-6
    assert shared_lattice(step, device.coil.pitch_m, device.magnet.height_m) == (1, 6, 50)
    assert shared_lattice(step * 0.7071, device.coil.pitch_m, device.magnet.height_m) == (0, 0, 0)
    for q in (1, 2):
        direct = _closed_form(device, s, q)
        shared = winding_kem_grid(s, step, *_winding_args(device, q))
        assert np.max(np.abs(shared - direct)) <= 1e-13 * np.abs(direct).max()


@pytest.mark.parametrize("a,r,d", [(0.75e-3, 1.06e-3, 0.0), (0.75e-3, 1.06e-3, 0.3e-3), (0.5e-3, 2e-3, 1.5e-3),
                                   (1e-3, 1.001e-3, 1e-6), (0.75e-3, 0.9e-3, -0.8e-3)])
def test_loop_mutual_is_maxwells_formula(a, r, d):
    assert loop_mutual_per_mu0(a, r, d) == pytest.approx(float(loop_mutual_maxwell(a, r, d)), rel=1e-13)


@settings(max_examples=60, deadline=None)
@given(a=st.floats(0.1e-3, 3e-3), ratio=st.floats(0.2, 5.0), d=st.floats(-6e-3, 6e-3))
def test_vectorised_mutual_is_maxwells_formula(a, ratio, d):
    # the winding kernel's fixed-step branch (steps from k_c at d = 0) against scipy's K, E
    r = a * ratio
    if abs(r - a) < 1e-4 * a:
        r = a * 1.0001
    d2 = np.array([d * d, 0.0, (0.1 * d) ** 2, (3 * d) ** 2])
    out = np.empty(4)
    _mutual_map(a * r, (a + r) ** 2, (a - r) ** 2, agm_steps(abs(a - r) / (a + r)), d2, out, 4)
    dist = np.sqrt(d2)
    ref = loop_mutual_maxwell(a, r, dist)
    assert np.all(np.abs(out / ref - 1.0) <= 1e-13 + maxwell_rounding(a, r, dist))


@pytest.mark.parametrize("kc", [0.99, 0.9, 0.5, 0.2, 0.05, 1e-2, 1e-3, 1e-5, 1e-7, 1e-10])
def test_agm_steps_are_enough(kc):
    # three more steps than chosen (the scalar branch) change M by rounding only
    a, d2 = 1e-3, np.array([0.0, 1e-8, 1e-6])
    r = a * (1 - kc) / (1 + kc)  # |a - r| / (a + r) = kc
    n = agm_steps(kc)
    out = np.empty((2, 3))
    for row, steps in enumerate((n, n + 3)):
        _mutual_map(a * r, (a + r) ** 2, (a - r) ** 2, steps, d2, out[row], 3)
    assert np.max(np.abs(out[0] / out[1] - 1.0)) <= 1e-15  # a few ulp


@settings(max_examples=30, deadline=None)
@given(s=st.floats(0.0, 2.5e-3), q=st.sampled_from([1, 2]))
def test_winding_kem_is_odd_in_s(s, q):
    # a winding centred on the coil centre: k_em(-s) = -k_em(s)
    device = _multilayer()
    k = _closed_form(device, [s, -s], q)
    # near s = 0 k_em is a cancellation of terms of the peak size (~5 mN/A): tolerance scaled to those
    assert k[1] == pytest.approx(-k[0], rel=1e-12, abs=1e-12 * 5e-3)


def test_grid_route_checks_its_grid():
    # offsets that are not the uniform grid they claim fall back to the direct route
    device = _commensurate()
    s = 0.55e-3 + 100e-6 * np.linspace(-1.0, 1.0, 21) ** 3
    assert np.array_equal(winding_kem_grid(s, 10e-6, *_winding_args(device, 1)), _closed_form(device, s, 1))
