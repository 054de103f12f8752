"""emfield.coupling: k_em against the independent reference, invariants, reciprocity, resistance."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from _elliptic_reference import dipole_field, magnet_field
from emfield import Coil, Device, Magnet, build_table, paper_prototype
from emfield.coupling import (
    coil_resistance_ohm,
    compare_methods,
    compute_coupling,
    effective_resistance_ohm,
    table1_comparison,
    wire_length_m,
)
from emfield.errors import InputError


def _reference_kem_per_turn(dev, s, order):
    """Independent k_em: reference B_r at independently constructed wire nodes (order 1 or the disc rule)."""
    c, m = dev.coil, dev.magnet
    pitch = 2 * (c.wire_radius_m + c.insulation_m)
    n_ax = c.turns // c.layers
    from emfield.geometry import cross_section_rule  # rule itself is tested in test_geometry

    rule = cross_section_rule(order)
    total = np.zeros_like(s)
    for layer in range(c.layers):
        r_i = c.inner_radius_m + c.wire_radius_m + c.insulation_m + layer * pitch
        for j in range(n_ax):
            z_i = (j - (n_ax - 1) / 2) * pitch
            for dx, dy, w in zip(rule.dx, rule.dy, rule.weight):
                r = r_i + c.wire_radius_m * dx
                br, _ = magnet_field(m.radius_m, m.height_m, m.polarization_T, np.full_like(s, r), z_i + c.wire_radius_m * dy - s)
                total += w * 2 * math.pi * r * br
    return total


@pytest.mark.parametrize("order", [1, pytest.param(3, marks=pytest.mark.slow)])
def test_per_turn_table_matches_elliptic_reference(order):
    dev = paper_prototype()
    tab = build_table(dev, "per_turn", order, (-3e-3, 3e-3), 241)
    ref = _reference_kem_per_turn(dev, tab.z_m, order)
    mask = np.abs(ref) > 1e-3 * np.max(np.abs(ref))
    rel = np.abs(tab.kem_N_per_A[mask] - ref[mask]) / np.abs(ref[mask])
    assert rel.max() <= 1e-9, rel.max()


def test_sliding_average_matches_reference_mean():
    dev = paper_prototype()
    s = np.linspace(-2e-3, 2e-3, 81)
    got = compute_coupling(dev, s, "sliding_average", 6, "inner").kem_N_per_A
    c, m = dev.coil, dev.magnet
    x, w = np.polynomial.legendre.leggauss(200)
    zq = 0.5 * c.height_m * x
    br, _ = magnet_field(m.radius_m, m.height_m, m.polarization_T, np.full((s.size, zq.size), c.inner_radius_m),
                         zq[None, :] - s[:, None])
    ref = 2 * math.pi * c.inner_radius_m * c.turns * (br @ (0.5 * w))
    mask = np.abs(ref) > 1e-3 * np.abs(ref).max()
    assert np.max(np.abs(got[mask] / ref[mask] - 1)) < 1e-9


def test_paper_sliding_average_is_far_from_per_turn():
    dev = paper_prototype()
    cmp = compare_methods(dev, [dev.mechanics.rest_offset_m], 3)
    # The paper's choice (B_r at the inner radius, R = inner) overestimates k_em by >10 %.
    assert cmp.relative_difference[0] > 0.10


def test_far_field_coupling_is_dipole():
    m = Magnet(1.5e-3, 0.5e-3, 1.4)
    moment = m.polarization_T / (4e-7 * np.pi) * np.pi * m.radius_m ** 2 * m.height_m
    dev = Device(magnet=m, coil=Coil(inner_radius_m=10e-3, wire_radius_m=50e-6, turns=1, layers=1))
    s = np.array([-40e-3, -20e-3, 20e-3, 40e-3])
    got = compute_coupling(dev, s, "per_turn", 1).kem_N_per_A
    r = 10.05e-3
    br, _ = dipole_field(moment, r, -s)
    ref = 2 * math.pi * r * br
    assert np.max(np.abs(got / ref - 1)) < 2e-3


@settings(deadline=None, derandomize=True, max_examples=12)
@given(turns_per_layer=st.integers(1, 6), layers=st.integers(1, 3), gap_factor=st.floats(1.1, 3.0))
def test_centred_coil_gives_odd_kem(turns_per_layer, layers, gap_factor):
    m = Magnet(1.5e-3, 0.5e-3, 1.4)
    coil = Coil(inner_radius_m=gap_factor * m.radius_m, wire_radius_m=50e-6, turns=turns_per_layer * layers,
                layers=layers)
    s = np.linspace(-2e-3, 2e-3, 41)  # symmetric, contains 0
    res = compute_coupling(Device(magnet=m, coil=coil), s, "per_turn", 2)
    k = res.kem_N_per_A
    scale = np.abs(k).max()
    assert abs(k[20]) <= 1e-12 * scale
    np.testing.assert_allclose(k, -k[::-1], rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(res.flux_Wb, res.flux_Wb[::-1], rtol=1e-12)


@settings(deadline=None, derandomize=True, max_examples=10)
@given(scale=st.floats(0.2, 5.0))
def test_scaling_all_lengths_scales_kem(scale):
    base = paper_prototype()
    m, c = base.magnet, base.coil
    scaled = Device(
        magnet=Magnet(m.diameter_m * scale, m.height_m * scale, m.polarization_T),
        coil=Coil(c.inner_radius_m * scale, c.wire_radius_m * scale, c.turns, c.layers),
    )
    s = np.linspace(-2e-3, 2e-3, 17)
    a = compute_coupling(base, s, "per_turn", 2)
    b = compute_coupling(scaled, s * scale, "per_turn", 2)
    k_scale = np.abs(a.kem_N_per_A).max()
    np.testing.assert_allclose(b.kem_N_per_A, scale * a.kem_N_per_A, rtol=0, atol=1e-11 * scale * k_scale)
    np.testing.assert_allclose(b.flux_Wb, scale ** 2 * a.flux_Wb, rtol=1e-11)
    np.testing.assert_allclose(b.dkem_ds_N_per_A_m, a.dkem_ds_N_per_A_m, rtol=0,
                               atol=1e-11 * np.abs(a.dkem_ds_N_per_A_m).max())


def _fd4(f, s, h):
    return (f(s - 2 * h) - 8 * f(s - h) + 8 * f(s + h) - f(s + 2 * h)) / (12 * h)


@pytest.mark.parametrize("method,layers", [("per_turn", 1), ("per_turn", 2), ("sliding_average", 1)])
def test_reciprocity_kem_is_dphi_ds(method, layers):
    m = Magnet(1.5e-3, 0.5e-3, 1.4)
    dev = Device(magnet=m, coil=Coil(1.0e-3, 60e-6, 8, layers))
    s = np.linspace(-2.5e-3, 2.5e-3, 51)
    h = 1e-6

    def run(x):
        return compute_coupling(dev, x, method, 3)

    res = run(s)
    dphi = _fd4(lambda x: run(x).flux_Wb, s, h)
    scale = np.abs(res.kem_N_per_A).max()
    assert np.max(np.abs(dphi - res.kem_N_per_A)) <= 1e-6 * scale
    # dk_em/ds (closed form) against differences of the Magpylib k_em.
    dk = _fd4(lambda x: run(x).kem_N_per_A, s, h)
    assert np.max(np.abs(dk - res.dkem_ds_N_per_A_m)) <= 1e-6 * np.abs(res.dkem_ds_N_per_A_m).max()


def test_bad_arguments():
    dev = paper_prototype()
    with pytest.raises(InputError, match="method"):
        compute_coupling(dev, [0.0], "nope")
    with pytest.raises(InputError, match="sliding radius"):
        compute_coupling(dev, [0.0], "sliding_average", 3, "outer")
    with pytest.raises(InputError, match="finite"):
        compute_coupling(dev, [np.nan])
    with pytest.raises(InputError, match=r"needs section\(s\) \[coil\]"):
        compute_coupling(Device(magnet=dev.magnet), [0.0])


def test_table1_resistances():
    # The paper's theoretical column: length 8*2*pi*1.0 mm, rho = 1.7e-8 reproduces 435/170/75 mOhm.
    cmp = table1_comparison(1.7e-8)
    for row in cmp.rows:
        assert row.ours_inner_radius_ohm == pytest.approx(row.paper_theoretical_ohm, rel=0.01)
        expected = 1.7e-8 * 8 * 2 * math.pi * 1.0e-3 / (math.pi * row.wire_radius_m ** 2)
        assert row.ours_inner_radius_ohm == pytest.approx(expected, rel=1e-12)
        # True turn radius 1.0 mm + wire radius: a few % (2.5/4/6 %) higher.
        ratio = row.ours_true_radius_ohm / row.ours_inner_radius_ohm
        assert ratio == pytest.approx(1 + row.wire_radius_m / 1.0e-3, rel=1e-12)
        assert 1.02 < ratio < 1.07
    # The default copper resistivity 1.68e-8 lands within 1.5 % of the paper's column.
    for row in table1_comparison().rows:
        assert row.ours_inner_radius_ohm == pytest.approx(row.paper_theoretical_ohm, rel=0.015)
    assert "435" in table1_comparison().to_text()


def test_wire_length_and_effective_resistance():
    c = paper_prototype().coil
    assert wire_length_m(c, "inner") == pytest.approx(8 * 2 * math.pi * 1.0e-3, rel=1e-14)
    assert wire_length_m(c, "centre") == pytest.approx(8 * 2 * math.pi * 1.06e-3, rel=1e-14)
    assert effective_resistance_ohm(c) == 0.075
    c2 = Coil(1.0e-3, 60e-6, 4, 2)
    # Two layers: radii 1.06 and 1.18 mm, two turns each.
    assert wire_length_m(c2) == pytest.approx(2 * 2 * math.pi * (1.06e-3 + 1.18e-3), rel=1e-14)
    assert effective_resistance_ohm(c2) == pytest.approx(coil_resistance_ohm(c2))
    with pytest.raises(InputError):
        wire_length_m(c, "outer")


def test_chunked_evaluation_equals_single_call(monkeypatch):
    import emfield.coupling as coupling

    dev = paper_prototype()
    s = np.linspace(-3e-3, 3e-3, 97)
    one = compute_coupling(dev, s, "per_turn", 2)
    monkeypatch.setattr(coupling, "MAX_FIELD_POINTS_PER_CALL", 500)  # 15 offsets per call
    many = compute_coupling(dev, s, "per_turn", 2)
    np.testing.assert_allclose(many.kem_N_per_A, one.kem_N_per_A, rtol=1e-14, atol=1e-20)
    np.testing.assert_allclose(many.flux_Wb, one.flux_Wb, rtol=1e-14)
    assert many.field_points == one.field_points == 97 * 8 * 8
