"""Layer 1 (kernels): closed-form k_em of a winding, from coaxial-loop mutual inductances.

The axially magnetized cylinder (radius a, height h, polarization J) is a current sheet K = J/mu0
on its side (:mod:`emfield._sheet`). The force on it from a coaxial filament of radius r carrying
i is the force between the filament and that sheet; integrating dM/dz over the sheet leaves its two
ends::

    F_z / i = (J/mu0) [M(d_top) - M(d_bottom)],   d_top = z - h/2,  d_bottom = z + h/2,

with z the filament height relative to the magnet centre and M(d) the mutual inductance of two
coaxial circles (radii a, r, distance d). In Bulirsch's form (k^2 = 4 a r / beta^2, kc^2 = 1 - k^2)::

    M(d) / mu0 = 2 a r / beta * cel(kc, 1, -1, 1),   beta^2 = (a + r)^2 + d^2,

because (2/k - k) K - (2/k) E = k cel(kc, 1, -1, 1). Each filament and offset therefore costs two
cel evaluations, done with the cel kernel of :mod:`emfield._sheet`. The sign convention is the one
of :mod:`emfield.coupling`: k_em = sum_q w_q 2 pi r_q B_r(r_q, z_q - s), which this equals.

A winding is passed as its parameters, in the convention of :mod:`emfield.geometry` (turn centres
at ``first_radius + pitch*layer`` and ``(i - (n_axial-1)/2) * pitch``) plus the unit-disc
cross-section rule ``(dx, dy, weight)`` of :func:`emfield.geometry.cross_section_rule`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from emfield._sheet import cel

__all__ = ["loop_mutual_per_mu0", "filament_kem", "winding_kem_at", "winding_kem"]


@njit(cache=True)
def loop_mutual_per_mu0(a, r, d):
    """M/mu0 (m) of two coaxial circles of radii a, r (m) at axial distance d (m)."""
    s = a + r
    beta2 = s * s + d * d
    diff = a - r
    kc = math.sqrt((diff * diff + d * d) / beta2)
    return 2.0 * a * r / math.sqrt(beta2) * cel(kc, 1.0, -1.0, 1.0)


@njit(cache=True)
def filament_kem(r, z, radius, height, polarization):
    """Axial force on the magnet per ampere (N/A) of a filament of radius r at height z from its centre (m)."""
    half = 0.5 * height
    return polarization * (loop_mutual_per_mu0(radius, r, z - half) - loop_mutual_per_mu0(radius, r, z + half))


@njit(cache=True)
def winding_kem_at(s, radius, height, polarization, first_radius, pitch, n_axial, layers, wire_radius,
                   dx, dy, weight):
    """k_em (N/A) of a winding at one magnet offset s (m); parameters as :func:`winding_kem`."""
    total = 0.0
    for layer in range(layers):
        rc = first_radius + pitch * layer
        for i in range(n_axial):
            zc = (i - 0.5 * (n_axial - 1)) * pitch - s
            for q in range(weight.shape[0]):
                total += weight[q] * filament_kem(rc + wire_radius * dx[q], zc + wire_radius * dy[q],
                                                  radius, height, polarization)
    return total


@njit(cache=True)
def winding_kem(s, radius, height, polarization, first_radius, pitch, n_axial, layers, wire_radius,
                dx, dy, weight):
    """k_em (N/A) of a winding at magnet offsets s[j] (m, magnet centre minus coil centre).

    Parameters
    ----------
    s : float64 array
        Magnet offsets, m.
    radius, height, polarization : float
        Magnet radius (m), height (m), polarization (T).
    first_radius, pitch : float
        Radius of the innermost turn centres and turn pitch, m.
    n_axial, layers : int
        Turns per layer and number of layers.
    wire_radius : float
        Bare wire radius, m (scales the cross-section offsets).
    dx, dy, weight : float64 arrays
        Cross-section rule on the unit disc (weights sum to 1).
    """
    out = np.empty(s.shape[0])
    for j in range(s.shape[0]):
        out[j] = winding_kem_at(s[j], radius, height, polarization, first_radius, pitch, n_axial, layers,
                                wire_radius, dx, dy, weight)
    return out
