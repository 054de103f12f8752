"""Validated API: winding geometry -> turn centres and wire cross-section quadrature.

Turn centres follow the convention of :mod:`emfield.device`: pitch one insulated wire diameter
axially and radially, first layer at ``inner_radius_m + wire_radius_m + insulation_m``, winding
centred on z = 0 (the coil centre).

The cross-section rule of order n (uniform current density over the bare copper disc of radius a):
order 1 is the filament at the wire centre; order n >= 2 is a product rule with n Gauss-Legendre
nodes in u = (rho/a)^2 (so the area weight rho*d(rho) is exact) times 2n equispaced angles. It
integrates every polynomial in (x, y) of degree <= 2n-1 over the disc exactly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from emfield.device import Coil
from emfield.errors import InputError

__all__ = ["TurnCentres", "turn_centres", "CrossSectionRule", "cross_section_rule", "MAX_QUADRATURE_ORDER"]

MAX_QUADRATURE_ORDER = 12


@dataclass(frozen=True)
class TurnCentres:
    """Turn centres of a coil: radius r_m[i] and height z_m[i] (relative to the coil centre), m."""

    r_m: np.ndarray
    z_m: np.ndarray


def turn_centres(coil: Coil) -> TurnCentres:
    """Centres of all ``coil.turns`` turns, layer by layer (inner first), bottom to top."""
    n_axial = coil.turns_per_layer
    pitch = coil.pitch_m
    z_layer = (np.arange(n_axial) - 0.5 * (n_axial - 1)) * pitch
    r_layers = coil.first_turn_radius_m + pitch * np.arange(coil.layers)
    r = np.repeat(r_layers, n_axial)
    z = np.tile(z_layer, coil.layers)
    return TurnCentres(r_m=r.astype(np.float64), z_m=z.astype(np.float64))


@dataclass(frozen=True)
class CrossSectionRule:
    """Quadrature nodes on the unit disc: offsets (dx, dy) in units of the wire radius; weights sum to 1."""

    order: int
    dx: np.ndarray
    dy: np.ndarray
    weight: np.ndarray


def cross_section_rule(order: int) -> CrossSectionRule:
    """Quadrature rule of the given order on the unit disc (see the module docstring).

    Parameters
    ----------
    order : int
        1 = filament at the centre; n >= 2 = n radial x 2n angular nodes.
    """
    if isinstance(order, bool) or not isinstance(order, (int, np.integer)) or not 1 <= order <= MAX_QUADRATURE_ORDER:
        raise InputError(f"quadrature order: expected an integer 1..{MAX_QUADRATURE_ORDER}, got {order!r}")
    order = int(order)
    if order == 1:
        one = np.ones(1)
        return CrossSectionRule(order=1, dx=np.zeros(1), dy=np.zeros(1), weight=one)
    x, w = np.polynomial.legendre.leggauss(order)
    u = 0.5 * (x + 1.0)  # nodes in u = rho^2 on [0, 1]; d(area) is uniform in u
    wu = 0.5 * w
    n_ang = 2 * order
    theta = (np.arange(n_ang) + 0.5) * (2.0 * np.pi / n_ang)
    rho = np.sqrt(u)
    dx = np.outer(rho, np.cos(theta)).ravel()
    dy = np.outer(rho, np.sin(theta)).ravel()
    weight = np.outer(wu, np.full(n_ang, 1.0 / n_ang)).ravel()
    return CrossSectionRule(order=order, dx=dx, dy=dy, weight=weight)
