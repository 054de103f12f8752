"""emfield._elliptic_kernels.cel (Bulirsch) and emfield._sheet_kernels: the current-sheet closed forms against independent computations."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import special

from _elliptic_reference import magnet_field
from emfield._elliptic_kernels import cel
from emfield._sheet_kernels import sheet_dbr_dz, sheet_flux_and_dbr_dz, sheet_flux_filament

A, H, J = 0.75e-3, 0.5e-3, 1.4


@pytest.mark.parametrize("m", [1e-6, 0.1, 0.5, 0.9, 0.999, 0.999999])
def test_cel_is_legendre_k_e_pi(m):
    kc = np.sqrt(1 - m)
    assert cel(kc, 1.0, 1.0, 1.0) == pytest.approx(special.ellipk(m), rel=1e-14)
    assert cel(kc, 1.0, 1.0, kc * kc) == pytest.approx(special.ellipe(m), rel=1e-14)
    for n in (0.2, 0.7, 0.97):
        # Pi(n|m) = R_F(0, 1-m, 1) + n/3 R_J(0, 1-m, 1, 1-n)
        pi_nm = special.elliprf(0, 1 - m, 1) + n / 3 * special.elliprj(0, 1 - m, 1, 1 - n)
        assert cel(kc, 1.0 - n, 1.0, 1.0) == pytest.approx(pi_nm, rel=1e-13)


def _composite_gauss(lo, hi, segments=150, nodes=16):
    x, w = np.polynomial.legendre.leggauss(nodes)
    edges = np.linspace(lo, hi, segments + 1)
    half = 0.5 * np.diff(edges)
    mid = 0.5 * (edges[1:] + edges[:-1])
    return (mid[:, None] + half[:, None] * x).ravel(), (half[:, None] * w).ravel()


def test_flux_equals_radial_integral_of_reference_bz():
    for rho, z in ((1.06e-3, 0.0), (1.0e-3, 0.3e-3), (1.5e-3, -0.8e-3), (2.0e-3, 2.0e-3)):
        # B_z jumps at the magnet radius inside its height: integrate the two pieces separately.
        ref = 0.0
        for lo, hi in ((0.0, A), (A, rho)):
            x, w = _composite_gauss(lo, hi)
            bz = magnet_field(A, H, J, x, np.full_like(x, z))[1]
            ref += np.sum(w * 2 * np.pi * x * bz)
        got = sheet_flux_filament(np.array([rho]), np.array([z]), A, H, J)[0]
        assert got == pytest.approx(ref, rel=1e-9)


def test_dbr_dz_equals_derivative_of_reference_br():
    rng = np.random.default_rng(3)
    rho = 0.9e-3 + 2e-3 * rng.random(50)
    z = -3e-3 + 6e-3 * rng.random(50)
    h = 1e-7
    fd = (magnet_field(A, H, J, rho, z + h)[0] - magnet_field(A, H, J, rho, z - h)[0]) / (2 * h)
    got = sheet_dbr_dz(rho, z, A, H, J)
    np.testing.assert_allclose(got, fd, rtol=0, atol=1e-7 * np.abs(fd).max())
    flux, dbr = sheet_flux_and_dbr_dz(rho, z, A, H, J)
    np.testing.assert_array_equal(dbr, got)
    np.testing.assert_array_equal(flux, sheet_flux_filament(rho, z, A, H, J))
