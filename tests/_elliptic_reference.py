"""Independent reference for the magnet's field (not Magpylib, not emfield._sheet_kernels).

The uniformly magnetized cylinder (radius a, height h, polarization J along +z) is an equivalent
surface current sheet K = J/mu0 on its side. B of one circular loop (radius a, current I) at
cylindrical (rho, z) is the classic closed form with complete elliptic integrals K(m), E(m)
(e.g. Simpson et al., NASA TM 2001):

    alpha^2 = a^2 + rho^2 + z^2 - 2 a rho,  beta^2 = a^2 + rho^2 + z^2 + 2 a rho,  m = 1 - alpha^2/beta^2
    B_rho = mu0 I z / (2 pi alpha^2 beta rho) [(a^2 + rho^2 + z^2) E(m) - alpha^2 K(m)]
    B_z   = mu0 I / (2 pi alpha^2 beta) [(a^2 - rho^2 - z^2) E(m) + alpha^2 K(m)]

The sheet is integrated over its height by composite Gauss-Legendre quadrature (points outside the
magnet: the integrand is analytic on the sheet, so this converges exponentially).
"""

from __future__ import annotations

import numpy as np
from scipy.special import ellipe, ellipk, ellipkm1

SEGMENTS = 8
NODES_PER_SEGMENT = 24


def loop_field(a, rho, z):
    """(B_rho, B_z) per unit mu0*I of a loop of radius a at the origin, at (rho, z); rho > 0."""
    a2 = a * a
    r2 = rho * rho + z * z
    alpha2 = a2 + r2 - 2.0 * a * rho
    beta2 = a2 + r2 + 2.0 * a * rho
    beta = np.sqrt(beta2)
    m = 1.0 - alpha2 / beta2
    kk = ellipk(m)
    ee = ellipe(m)
    b_rho = z / (2.0 * np.pi * alpha2 * beta * rho) * ((a2 + r2) * ee - alpha2 * kk)
    b_z = 1.0 / (2.0 * np.pi * alpha2 * beta) * ((a2 - r2) * ee + alpha2 * kk)
    return b_rho, b_z


def _sheet_nodes(height):
    x, w = np.polynomial.legendre.leggauss(NODES_PER_SEGMENT)
    edges = np.linspace(-0.5 * height, 0.5 * height, SEGMENTS + 1)
    half = 0.5 * (edges[1:] - edges[:-1])
    mid = 0.5 * (edges[1:] + edges[:-1])
    zs = (mid[:, None] + half[:, None] * x[None, :]).ravel()
    ws = (half[:, None] * w[None, :]).ravel()
    return zs, ws


def magnet_field(radius, height, polarization, rho, z):
    """(B_r, B_z) in T of the magnet centred at the origin, at points (rho, z) outside it (arrays)."""
    rho = np.asarray(rho, dtype=float)
    z = np.asarray(z, dtype=float)
    zs, ws = _sheet_nodes(height)
    br = np.zeros(np.broadcast_shapes(rho.shape, z.shape))
    bz = np.zeros_like(br)
    for zq, wq in zip(zs, ws):
        b1, b2 = loop_field(radius, rho, z - zq)
        br += wq * b1
        bz += wq * b2
    # mu0 * K = J: the loop formula is per unit mu0*I, and the sheet carries K dz' per element.
    return polarization * br, polarization * bz


def dipole_field(moment_A_m2, rho, z):
    """(B_r, B_z) in T of a point dipole m along +z at the origin."""
    mu0 = 4e-7 * np.pi
    r2 = rho * rho + z * z
    r5 = r2 ** 2.5
    pref = mu0 * moment_A_m2 / (4.0 * np.pi)
    return pref * 3.0 * rho * z / r5, pref * (3.0 * z * z - r2) / r5


def loop_mutual_maxwell(a, r, d):
    """M/mu0 (m) of coaxial circles (radii a, r, distance d) by Maxwell's formula with scipy's K(m), E(m).

    ``M/mu0 = sqrt(a r) [(2/k - k) K - (2/k) E]``, m = k^2 = 4 a r / ((a + r)^2 + d^2). K takes
    1 - m = ((a - r)^2 + d^2)/((a + r)^2 + d^2) directly (``ellipkm1``: nearly touching circles keep
    their digits). The bracket cancels for distant circles: its relative rounding error is
    ~ 50 eps / k^4 (see :func:`maxwell_rounding`).
    """
    a, r, d = (np.asarray(x, dtype=float) for x in (a, r, d))
    m1 = ((a - r) ** 2 + d ** 2) / ((a + r) ** 2 + d ** 2)
    m = 4.0 * a * r / ((a + r) ** 2 + d ** 2)
    k = np.sqrt(m)
    return np.sqrt(a * r) * ((2.0 / k - k) * ellipkm1(m1) - 2.0 / k * ellipe(m))


def maxwell_rounding(a, r, d):
    """Relative rounding error bound of :func:`loop_mutual_maxwell` (its bracket ~ pi k^4 / 16)."""
    m = 4.0 * np.asarray(a) * r / ((np.asarray(a) + r) ** 2 + np.asarray(d) ** 2)
    return 64.0 * np.finfo(float).eps / (m * m)
