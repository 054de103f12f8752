"""Kernels: closed forms of the magnet's equivalent current sheet, used for Phi and dB_r/dz.

An axially magnetized cylinder (radius a, height h, polarization J) is exactly a surface current
sheet K = J/mu0 on its side. Two quantities Magpylib does not give are closed-form here (pure
numba over float64 arrays, no I/O):

* flux through a coaxial filament circle of radius rho at height z (relative to the magnet centre),
  ``Phi = 2 pi rho A_phi = (J a rho / 2) [G(z + h/2) - G(z - h/2)]`` with
  ``G(zeta) = 4 zeta / sqrt((rho+a)^2 + zeta^2) * [cel(kc,1,0,1) - (1-n) cel(kc,1-n,0,1)]``,
  ``kc^2 = ((rho-a)^2 + zeta^2)/((rho+a)^2 + zeta^2)``, ``n = 4 a rho/(rho+a)^2``
  (A_phi of the sheet, integrated in z' then by parts in phi, reduced to Bulirsch's cel);
* dB_r/dz: since d/dz of the sheet integral is the difference of two current loops at the magnet
  faces, ``dB_r/dz = (J a / pi) sum_{+,-} (+/-) zeta cel(kc,1,1,-kc^2) / (alpha^2 beta)`` with
  ``alpha^2 = (rho-a)^2 + zeta^2``, ``beta^2 = (rho+a)^2 + zeta^2``.

Bulirsch's cel lives with the other special functions in :mod:`emfield._elliptic_kernels`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from emfield._elliptic_kernels import _cel_pair, cel

__all__ = ["sheet_flux_and_dbr_dz", "sheet_flux_filament", "sheet_dbr_dz"]

@njit(cache=True)
def _face_terms(rho, zeta, a):
    """(G(zeta) of the flux, loop term of dB_r/dz) for one face offset zeta; they share kc."""
    rp2 = (rho + a) * (rho + a)
    rm2 = (rho - a) * (rho - a)
    z2 = zeta * zeta
    alpha2 = rm2 + z2
    beta2 = rp2 + z2
    kc2 = alpha2 / beta2
    kc = math.sqrt(kc2)
    one_minus_n = rm2 / rp2
    c_cos, c_sin = _cel_pair(kc, 1.0, 1.0, 0.0, 0.0, 1.0)  # int cos^2/w, int sin^2/w
    c_pi = cel(kc, one_minus_n, 0.0, 1.0)
    beta = math.sqrt(beta2)
    g_flux = 4.0 * zeta / beta * (c_sin - one_minus_n * c_pi)
    loop = zeta * (c_cos - kc2 * c_sin) / (alpha2 * beta)
    return g_flux, loop


@njit(cache=True)
def sheet_flux_and_dbr_dz(rho, z, radius, height, polarization):
    """(flux Wb, dB_r/dz T/m) of the magnet at (rho[j], z[j]) outside it (m, from the magnet centre), one pass."""
    n = rho.shape[0]
    flux = np.empty(n)
    dbr = np.empty(n)
    half = 0.5 * height
    scale_dbr = polarization * radius / math.pi
    for j in range(n):
        r = rho[j]
        gp, lp = _face_terms(r, z[j] + half, radius)
        gm, lm = _face_terms(r, z[j] - half, radius)
        flux[j] = 0.5 * polarization * radius * r * (gp - gm)
        dbr[j] = scale_dbr * (lp - lm)
    return flux, dbr


@njit(cache=True)
def sheet_flux_filament(rho, z, radius, height, polarization):
    """Flux (Wb) of the magnet through coaxial circles of radius rho[j] at heights z[j] (m, from the magnet centre)."""
    return sheet_flux_and_dbr_dz(rho, z, radius, height, polarization)[0]


@njit(cache=True)
def sheet_dbr_dz(rho, z, radius, height, polarization):
    """dB_r/dz (T/m) of the magnet at (rho[j], z[j]) outside the magnet (m, from the magnet centre)."""
    return sheet_flux_and_dbr_dz(rho, z, radius, height, polarization)[1]
