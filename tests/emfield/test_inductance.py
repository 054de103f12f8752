"""Coil inductance against independent computations: Neumann integral and Magpylib Circle fields."""

import math

import magpylib as magpy
import numpy as np
import pytest
from scipy.integrate import quad
from scipy.special import roots_legendre

from emfield.device import Coil, paper_prototype
from emfield.errors import InputError
from emfield.inductance import (MU0_H_PER_M, coil_inductance_H, inductance_report, loop_self_inductance_H,
                                mutual_inductance_H, turn_positions_m)


def _neumann(a, b, d):
    """M = mu0 a b / 2 ∫ cos φ / R dφ, R² = a² + b² − 2ab cos φ + d² (Neumann's double line integral).

    cos φ / R0 (R0² = a² + b² + d²) integrates to zero and is subtracted, which leaves the positive
    integrand 2ab cos² φ / (R R0 (R + R0)): quad then sees no cancellation, even for distant loops.
    """
    r0 = math.sqrt(a * a + b * b + d * d)

    def integrand(p):
        r = math.sqrt(a * a + b * b - 2 * a * b * math.cos(p) + d * d)
        return 2 * a * b * math.cos(p) ** 2 / (r * r0 * (r + r0))

    val, _ = quad(integrand, 0.0, 2 * math.pi, epsabs=0, epsrel=1e-13, limit=200)
    return MU0_H_PER_M * a * b / 2.0 * val


# the last case is a distant pair, where Maxwell's bracket with scipy's K, E loses ~7 digits
@pytest.mark.parametrize("a,b,d", [(1e-3, 1e-3, 1.2e-4), (1.06e-3, 1.18e-3, 0.0), (1e-3, 2e-3, 3e-3),
                                   (1e-3, 1.2e-3, 5e-2)])
def test_mutual_matches_neumann_integral(a, b, d):
    assert float(mutual_inductance_H(a, b, d)) == pytest.approx(_neumann(a, b, d), rel=1e-10)


def _flux_magpylib(src_r, src_z, disk_r, disk_z):
    """Flux of a 1 A Magpylib Circle through a coaxial disk, by Gauss–Legendre in r (graded to the edge)."""
    loop = magpy.current.Circle(current=1.0, diameter=2 * src_r, position=(0, 0, src_z))
    x, w = roots_legendre(64)
    edges = [0.0]
    gap = abs(src_r - disk_r) + abs(src_z - disk_z)
    for k in range(12, -1, -1):  # cells shrink geometrically towards the disk edge
        edges.append(disk_r - gap * 2.0 ** k if disk_r - gap * 2.0 ** k > edges[-1] else edges[-1])
    edges.append(disk_r)
    edges = np.unique(edges)
    total = 0.0
    for lo, hi in zip(edges[:-1], edges[1:]):
        r = 0.5 * (hi - lo) * x + 0.5 * (hi + lo)
        pts = np.column_stack([r, np.zeros_like(r), np.full_like(r, disk_z)])
        bz = loop.getB(pts)[:, 2]
        total += 0.5 * (hi - lo) * np.sum(w * bz * 2 * np.pi * r)
    return total


def test_coil_inductance_against_magpylib_flux():
    """L = Σ_ij Φ_ij with Φ_ij the Magpylib flux of turn i through turn j; the self flux is that of the
    turn's filament moved axially by the geometric mean distance a·e^(-1/4) of the round wire's cross
    section (uniform current) — Maxwell's GMD construction, independent of the log formula."""
    coil = paper_prototype().coil
    r, z = turn_positions_m(coil)
    a = coil.wire_radius_m
    total = 0.0
    for i in range(r.size):
        for j in range(r.size):
            if i == j:
                total += _flux_magpylib(r[i], z[i] + a * math.exp(-0.25), r[i], z[i])
            else:
                total += _flux_magpylib(r[i], z[i], r[j], z[j])
    ours = coil_inductance_H(coil)
    # the GMD route and the log formula differ at O((a/r)^2) in the self terms only
    assert ours == pytest.approx(total, rel=1e-3)
    mutual = sum(_flux_magpylib(r[i], z[i], r[j], z[j]) for i in range(r.size) for j in range(r.size) if i != j)
    self_terms = sum(loop_self_inductance_H(float(x), a) for x in r)
    assert ours - self_terms == pytest.approx(mutual, rel=1e-7)


def test_single_loop_and_scaling():
    assert loop_self_inductance_H(1e-3, 1e-5) == pytest.approx(MU0_H_PER_M * 1e-3 * (math.log(800) - 1.75))
    c1 = Coil(inner_radius_m=1e-3, wire_radius_m=60e-6, turns=8, layers=2)
    c2 = Coil(inner_radius_m=2e-3, wire_radius_m=120e-6, turns=8, layers=2)
    assert coil_inductance_H(c2) == pytest.approx(2 * coil_inductance_H(c1), rel=1e-12)  # L ∝ length
    with pytest.raises(InputError):
        loop_self_inductance_H(1e-5, 1e-3)


def test_report_omega_l_over_r_at_resonance():
    dev = paper_prototype()
    f1 = math.sqrt(19.1 / 6.78e-6) / (2 * math.pi)
    rep = inductance_report(dev.coil, 0.075, f1)
    assert 1e-7 < rep.inductance_H < 2e-7
    assert rep.omega_L_over_R == pytest.approx(2 * math.pi * f1 * rep.inductance_H / 0.075)
    assert rep.omega_L_over_R < 1e-2  # the paper may neglect L: omega L / R_b ~ 3e-3
    assert "ω·L" in rep.summary() and "mΩ" in rep.summary()  # 75 mΩ, prefixed


@pytest.mark.parametrize("turns,layers", [(1, 1), (8, 1), (12, 3), (10, 5)])
def test_coil_inductance_equals_the_all_pairs_sum(turns, layers):
    """The layers x offsets sum is the plain sum over every ordered pair of turns (written out here)."""
    coil = Coil(inner_radius_m=1e-3, wire_radius_m=40e-6, turns=turns, layers=layers, insulation_m=3e-6)
    r, z = turn_positions_m(coil)
    brute = sum(loop_self_inductance_H(float(x), coil.wire_radius_m) for x in r)
    for i in range(r.size):
        for j in range(r.size):
            if i != j:
                brute += float(mutual_inductance_H(r[i], r[j], z[i] - z[j]))
    assert coil_inductance_H(coil) == pytest.approx(brute, rel=1e-12)


def test_coil_inductance_of_many_turns_is_fast_enough_to_compute():
    coil = Coil(inner_radius_m=1e-3, wire_radius_m=10e-6, turns=20_000, layers=10)  # 4e8 pairs, 4e4 terms
    value = coil_inductance_H(coil)
    assert math.isfinite(value) and value > 0
