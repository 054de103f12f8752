"""emfield.field: Magpylib B of the magnet against the independent elliptic-integral reference."""

from __future__ import annotations

import magpylib as magpy
import numpy as np

from _elliptic_reference import dipole_field, magnet_field
from emfield import InputError, Magnet, paper_prototype
from emfield.field import magnet_field_rz, magnet_field_xyz


def test_br_bz_match_elliptic_reference():
    m = paper_prototype().magnet
    rng = np.random.default_rng(1)
    rho = 0.8e-3 + 3e-3 * rng.random(400)
    z = -4e-3 + 8e-3 * rng.random(400)
    ref_r, ref_z = magnet_field(m.radius_m, m.height_m, m.polarization_T, rho, z)
    got = magnet_field_rz(m, rho, z)
    scale = np.max(np.hypot(ref_r, ref_z))
    np.testing.assert_allclose(got.br_T, ref_r, rtol=0, atol=1e-11 * scale)
    np.testing.assert_allclose(got.bz_T, ref_z, rtol=0, atol=1e-11 * scale)


def test_far_field_is_dipole():
    m = Magnet(diameter_m=1.5e-3, height_m=0.5e-3, polarization_T=1.4)
    moment = m.polarization_T / (4e-7 * np.pi) * np.pi * m.radius_m ** 2 * m.height_m
    errs = []
    for dist in (10e-3, 20e-3, 40e-3):
        ang = np.linspace(0.2, 1.3, 7)
        rho, z = dist * np.sin(ang), dist * np.cos(ang)
        got = magnet_field_rz(m, rho, z)
        ref_r, ref_z = dipole_field(moment, rho, z)
        scale = np.max(np.hypot(ref_r, ref_z))
        errs.append(max(np.max(np.abs(got.br_T - ref_r)), np.max(np.abs(got.bz_T - ref_z))) / scale)
    errs = np.array(errs)
    assert errs[0] < 0.01
    # Leading correction is the octupole, relative ~ (size/distance)^2: doubling the distance -> /4.
    ratios = errs[:-1] / errs[1:]
    assert np.all((ratios > 3.5) & (ratios < 4.5)), ratios


def test_functional_interface_equals_getB_object():
    m = paper_prototype().magnet
    rng = np.random.default_rng(2)
    pts = rng.normal(scale=2e-3, size=(200, 3)) + np.array([2e-3, 0, 0])
    cyl = magpy.magnet.Cylinder(polarization=(0, 0, m.polarization_T), dimension=(m.diameter_m, m.height_m))
    np.testing.assert_allclose(magnet_field_xyz(m, pts), magpy.getB(cyl, pts), rtol=1e-13, atol=1e-18)


def test_br_odd_in_z():
    m = paper_prototype().magnet
    rho = np.linspace(0.9e-3, 3e-3, 11)
    z = np.linspace(0.05e-3, 3e-3, 11)
    up, down = magnet_field_rz(m, rho, z), magnet_field_rz(m, rho, -z)
    np.testing.assert_allclose(up.br_T, -down.br_T, rtol=1e-13)
    np.testing.assert_allclose(up.bz_T, down.bz_T, rtol=1e-13)


def test_field_result_status_and_non_finite_points():
    mag = paper_prototype().magnet
    res = magnet_field_rz(mag, np.array([1e-3]), np.array([2e-3]))
    assert res.status == "ok" and "1 point" in res.message
    import pytest

    with pytest.raises(InputError, match="r_m, z_m"):
        magnet_field_rz(mag, np.array([float("nan")]), np.array([2e-3]))
