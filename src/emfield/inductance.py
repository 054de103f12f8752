"""Validated API: coil self inductance from the turn geometry (self terms + Maxwell mutual terms).

Each turn i is a circular loop of round wire (loop radius r_i, wire radius a) at height z_i, taken from
the winding convention of :class:`emfield.device.Coil` (turns/layers per layer, pitch one insulated
wire diameter, first layer centred at ``first_turn_radius_m``, winding centred on the coil centre).

* Self term of a round-wire loop at low frequency (uniform current; the copper skin depth at the
  paper's 267 Hz is ~4 mm, far larger than the wire)::

      L_i = mu0 r_i (ln(8 r_i / a) - 7/4)      (external -2, internal +1/4), valid for a << r_i

* Mutual term of two coaxial filaments (Maxwell), with k^2 = 4 r_i r_j / ((r_i + r_j)^2 + d^2)::

      M_ij = mu0 sqrt(r_i r_j) [ (2/k - k) K(k) - (2/k) E(k) ]

  evaluated by the one coaxial-loop kernel, :func:`emfield._elliptic_kernels.loop_mutual_per_mu0`
  (AGM form, free of the bracket's cancellation for distant loops). Replacing round wires by their
  centre filaments is exact for the mutual term to O(a^2/r^2).

``L = sum_i L_i + sum_{i != j} M_ij``. :func:`inductance_report` gives omega·L/R_b at a frequency, the
number that decides whether the paper may neglect the inductance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from emfield._elliptic_kernels import loop_mutual_per_mu0_array
from emfield.errors import InputError
from emfield.geometry import turn_centres

__all__ = [
    "MU0_H_PER_M",
    "InductanceReport",
    "turn_positions_m",
    "loop_self_inductance_H",
    "mutual_inductance_H",
    "coil_inductance_H",
    "inductance_report",
]

MU0_H_PER_M = 4e-7 * math.pi  # vacuum permeability (pre-2019 exact value; 2019 SI differs by 1e-10)
_INTERNAL_INDUCTANCE_TERM = 0.25  # mu0 r/4 of the internal field of a uniform-current round wire
_EXTERNAL_INDUCTANCE_TERM = 2.0


def turn_positions_m(coil) -> tuple[np.ndarray, np.ndarray]:
    """Radii and heights (relative to the coil centre) of every turn centre, m."""
    c = turn_centres(coil)
    return c.r_m, c.z_m


def loop_self_inductance_H(loop_radius_m: float, wire_radius_m: float) -> float:
    """Low-frequency self inductance of one circular round-wire loop, H."""
    if not (0.0 < wire_radius_m < loop_radius_m):
        raise InputError(f"loop_self_inductance_H: expected 0 < wire_radius_m < loop_radius_m, got "
                         f"wire {wire_radius_m:g} m, loop {loop_radius_m:g} m")
    return MU0_H_PER_M * loop_radius_m * (
        math.log(8.0 * loop_radius_m / wire_radius_m) - _EXTERNAL_INDUCTANCE_TERM + _INTERNAL_INDUCTANCE_TERM
    )


def mutual_inductance_H(radius_a_m, radius_b_m, distance_m) -> np.ndarray:
    """Mutual inductance of two coaxial circular filaments (Maxwell's elliptic formula), H.

    Parameters
    ----------
    radius_a_m, radius_b_m : float or array
        Loop radii, m (> 0).
    distance_m : float or array
        Axial distance between the loop planes, m (the loops must not coincide).
    """
    a = np.asarray(radius_a_m, dtype=float)
    b = np.asarray(radius_b_m, dtype=float)
    d = np.asarray(distance_m, dtype=float)
    if np.any((a <= 0.0) | (b <= 0.0)):
        raise InputError("mutual_inductance_H: radius_a_m and radius_b_m expected > 0")
    if np.any((a == b) & (d == 0.0)):
        raise InputError("mutual_inductance_H: coincident filaments (use loop_self_inductance_H)")
    a, b, d = np.broadcast_arrays(a, b, d)
    shape = d.shape
    flat = [np.ascontiguousarray(x, dtype=np.float64).ravel() for x in (a, b, d)]
    out = MU0_H_PER_M * loop_mutual_per_mu0_array(*flat).reshape(shape)
    return out[()] if out.ndim == 0 else out


def coil_inductance_H(coil) -> float:
    """Self inductance of the whole winding, H: sum of loop self terms and all mutual terms.

    Two turns' mutual term depends only on their two layer radii and their axial index distance d, so
    the sum over all ordered pairs is ``sum_(layers a, b) sum_d (n - |d|) M(r_a, r_b, d pitch)``
    (d != 0 when a == b): layers² x 2n elliptic evaluations instead of turns², exactly the same sum.
    """
    n = coil.turns_per_layer
    r_layers = coil.first_turn_radius_m + coil.pitch_m * np.arange(coil.layers)
    a = coil.wire_radius_m
    total = n * sum(loop_self_inductance_H(float(ri), a) for ri in r_layers)
    d = np.arange(-(n - 1), n)
    weight = (n - np.abs(d)).astype(float)
    dist = d * coil.pitch_m
    off_centre = d != 0
    for i, ra in enumerate(r_layers):
        for j in range(i, coil.layers):
            rb = r_layers[j]
            mask = off_centre if i == j else np.ones(d.size, dtype=bool)
            if not mask.any():
                continue
            pair = float(np.dot(weight[mask], mutual_inductance_H(ra, rb, dist[mask])))
            total += pair if i == j else 2.0 * pair  # (a, b) and (b, a)
    return float(total)


@dataclass(frozen=True)
class InductanceReport:
    """Coil inductance and its weight against the resistance at one frequency.

    Attributes
    ----------
    inductance_H : float
        Total self inductance, H.
    self_terms_H : float
        Sum of the single-loop self inductances, H.
    mutual_terms_H : float
        Sum of all mutual terms (both orders), H.
    frequency_Hz : float
        Frequency of the comparison, Hz.
    resistance_ohm : float
        Coil resistance R_b, ohm.
    reactance_ohm : float
        omega·L, ohm.
    omega_L_over_R : float
        omega·L / R_b, dimensionless (the paper neglects L: valid when this is << 1).
    status, message : str
        Always 'ok' (the closed forms cannot fail on a validated coil) and a one-line summary.
    """

    inductance_H: float
    self_terms_H: float
    mutual_terms_H: float
    frequency_Hz: float
    resistance_ohm: float
    reactance_ohm: float
    omega_L_over_R: float
    status: str = "ok"
    message: str = ""

    def summary(self) -> str:
        """One line for the CLI and the report."""
        from emfield.units import format_quantity as q

        return (f"L = {q(self.inductance_H, 'H')} (self {q(self.self_terms_H, 'H')} + mutual "
                f"{q(self.mutual_terms_H, 'H')}); at {self.frequency_Hz:.6g} Hz ω·L = {q(self.reactance_ohm, 'Ω')} "
                f"= {self.omega_L_over_R:.2g} × R_b ({q(self.resistance_ohm, 'Ω')})")


def inductance_report(coil, resistance_ohm: float, frequency_Hz: float) -> InductanceReport:
    """Inductance of ``coil`` and omega·L/R_b at ``frequency_Hz``.

    Parameters
    ----------
    coil : emfield.Coil
        The winding.
    resistance_ohm : float
        Coil resistance R_b, ohm (> 0).
    frequency_Hz : float
        Drive frequency, Hz (> 0), e.g. the resonance.
    """
    if not (resistance_ohm > 0.0 and math.isfinite(resistance_ohm)):
        raise InputError(f"inductance_report: resistance_ohm expected > 0, got {resistance_ohm!r}")
    if not (frequency_Hz > 0.0 and math.isfinite(frequency_Hz)):
        raise InputError(f"inductance_report: frequency_Hz expected > 0, got {frequency_Hz!r}")
    r, _ = turn_positions_m(coil)
    self_terms = float(sum(loop_self_inductance_H(float(ri), coil.wire_radius_m) for ri in r))
    total = coil_inductance_H(coil)
    x = 2.0 * math.pi * frequency_Hz * total
    return InductanceReport(
        inductance_H=total,
        self_terms_H=self_terms,
        mutual_terms_H=total - self_terms,
        frequency_Hz=float(frequency_Hz),
        resistance_ohm=float(resistance_ohm),
        reactance_ohm=x,
        omega_L_over_R=x / resistance_ohm,
        message=f"{len(r)} turns: L = {total:.4g} H, omega·L/R_b = {x / resistance_ohm:.3g} at {frequency_Hz:g} Hz",
    )
