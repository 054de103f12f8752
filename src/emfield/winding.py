"""Validated API: winding geometry, wire length, resistance and mass: the one home, vectorised over designs.

The convention of :class:`emfield.device.Coil` (and :mod:`emfield.geometry`): ``layers`` layers of
``turns_per_layer`` turns, pitch one insulated wire diameter axially and radially, the innermost
turn centres at ``inner_radius + wire_radius + insulation``. Every function takes floats or numpy
arrays (broadcast), so a :class:`~emfield.device.Coil` and a chunk of design-space rows use the
same lines:

* wire length ``sum_layers 2 pi r_layer turns_per_layer``, r_layer = first + pitch layer, summed in
  closed form ``2 pi n (L first + pitch L (L - 1)/2)``;
* R_b = resistivity x length / (pi wire_radius^2); conductor mass = density x pi wire_radius^2 x length
  (the bare conductor; the insulation's mass is neglected).
"""

from __future__ import annotations

import math

__all__ = ["winding_pitch_m", "first_turn_radius_m", "winding_height_m", "winding_outer_radius_m",
           "wire_area_m2", "winding_wire_length_m", "wire_resistance_ohm", "wire_mass_kg"]


def winding_pitch_m(wire_radius_m, insulation_m):
    """Axial and radial turn pitch, one insulated wire diameter, m."""
    return 2.0 * (wire_radius_m + insulation_m)


def first_turn_radius_m(inner_radius_m, wire_radius_m, insulation_m):
    """Radius of the turn centres of the innermost layer, m."""
    return inner_radius_m + wire_radius_m + insulation_m


def winding_height_m(turns_per_layer, pitch_m):
    """Axial extent of the winding (turns per layer times pitch), m."""
    return turns_per_layer * pitch_m


def winding_outer_radius_m(inner_radius_m, layers, pitch_m):
    """Outer radius of the winding, m."""
    return inner_radius_m + layers * pitch_m


def wire_area_m2(wire_radius_m):
    """Cross-section of the bare conductor, m²."""
    return math.pi * wire_radius_m * wire_radius_m


def winding_wire_length_m(first_turn_radius_m, pitch_m, turns_per_layer, layers):
    """Wire length over the true turn-centre radii, m (closed form of ``sum_i 2 pi r_i``)."""
    return 2.0 * math.pi * turns_per_layer * (layers * first_turn_radius_m + pitch_m * 0.5 * layers * (layers - 1))


def wire_resistance_ohm(resistivity_ohm_m, wire_length_m, wire_radius_m):
    """DC resistance of a round wire, ohm."""
    return resistivity_ohm_m * wire_length_m / wire_area_m2(wire_radius_m)


def wire_mass_kg(density_kg_per_m3, wire_length_m, wire_radius_m):
    """Mass of the bare conductor, kg."""
    return density_kg_per_m3 * wire_area_m2(wire_radius_m) * wire_length_m

