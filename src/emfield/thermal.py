"""Validated API: the coil's thermal model: rms current density in the conductor and the steady temperature rise.

The rise is the Joule loss R_b I² over natural convection from the winding's outer cylinder
surface (2 pi r_outer h, the end faces and conduction into the magnet neglected):
``dT = R_b I² / (h_c A)``, h_c = :data:`CONVECTION_W_PER_M2_K` (still air).
"""

from __future__ import annotations

import math

from emfield.winding import wire_area_m2

__all__ = ["CONVECTION_W_PER_M2_K", "current_density_A_per_m2", "temperature_rise_K"]

CONVECTION_W_PER_M2_K = 10.0  # natural convection in still air


def current_density_A_per_m2(coil, current_rms_A: float) -> float:
    """Rms current density in the wire's bare conductor cross-section, A/m²."""
    return abs(current_rms_A) / wire_area_m2(coil.wire_radius_m)


def temperature_rise_K(coil, resistance_ohm: float, current_rms_A: float) -> float:
    """Steady temperature rise of the coil, K: R_b I² over convection from its outer cylinder surface."""
    area_m2 = 2.0 * math.pi * coil.outer_radius_m * coil.height_m
    return resistance_ohm * current_rms_A ** 2 / (CONVECTION_W_PER_M2_K * area_m2)
