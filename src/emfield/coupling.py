"""Validated API: coupling coefficient k_em(s), its slope, the flux linkage Phi(s), and coil resistance.

Signs (docs/architecture.md): s = magnet centre minus coil centre; positive current circulates +phi;
k_em is the axial force on the magnet per ampere. A filament of radius r carrying I along +phi feels
dF_z = -I 2 pi r B_r, so the magnet feels ``+2 pi r B_r I`` and

* ``per_turn`` (default): ``k_em(s) = sum_i sum_q w_q 2 pi r_q B_r(r_q, z_q - s)`` over every turn i and
  the cross-section nodes q of its wire (:mod:`emfield.geometry`; uniform current density, so each
  filament is weighted by its own length 2 pi r_q; order 1 = ``sum_i 2 pi r_i B_r,i``);
* ``sliding_average`` (the paper): ``k_em = B_m(s) 2 pi R n`` with B_m the mean of B_r at the coil's
  inner radius (radial distance ``gap`` from the magnet) over the coil height (composite
  Gauss-Legendre, ``quadrature`` nodes per turn pitch), R = inner radius (paper) or mean turn radius.

B_r comes from Magpylib (:mod:`emfield.field`, one vectorised call). Independently of it, Phi(s) is
the closed-form flux of the magnet's current sheet through the same filaments
(:mod:`emfield._sheet_kernels`), so reciprocity ``k_em = dPhi/ds`` is a real check. dk_em/ds is exact, not a
finite difference: ``dk_em/ds = -sum c_q dB_r/dz`` with dB_r/dz in closed form (the z-derivative of
the sheet is the difference of the two face loops), accurate to ~1e-14 relative.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from emfield._sheet_kernels import sheet_flux_and_dbr_dz
from emfield.device import COPPER_RESISTIVITY_OHM_M, Coil, Device, require_device
from emfield.errors import InputError, check_type
from emfield.winding import winding_wire_length_m, wire_resistance_ohm
from emfield.field import magnet_field_rz
from emfield.geometry import cross_section_rule, turn_centres

__all__ = [
    "METHODS",
    "SLIDING_RADII",
    "CouplingNodes",
    "CouplingResult",
    "MethodComparison",
    "Table1Row",
    "Table1Comparison",
    "coupling_nodes",
    "compute_coupling",
    "compare_methods",
    "wire_length_m",
    "coil_resistance_ohm",
    "effective_resistance_ohm",
    "table1_comparison",
    "PAPER_TABLE1",
]

METHODS = ("per_turn", "sliding_average")
SLIDING_RADII = ("inner", "mean")

# Paper Table 1 (8 turns, 1 mm coil radius): wire radius (m), theoretical (ohm), measured range (ohm).
# The table header says "diameter" but its numbers follow from radii 25/40/60 um (and section II
# speaks of a 40 um and a 60 um *radius* wire), with rho = 1.7e-8 ohm m and length 8*2*pi*1.0 mm.
PAPER_TABLE1 = (
    (25e-6, 0.435, 0.425, 0.577),
    (40e-6, 0.170, 0.175, 0.182),
    (60e-6, 0.075, 0.065, 0.093),
)
PAPER_TABLE1_TURNS = 8
# Field points per Magpylib call (~100 MB of temporaries); larger grids are done in chunks.
MAX_FIELD_POINTS_PER_CALL = 2_000_000
PAPER_TABLE1_RADIUS_M = 1.0e-3


@dataclass(frozen=True)
class CouplingNodes:
    """Field points of a method relative to the coil centre, and their weights.

    ``k_em = sum kem_weight_m[q] * B_r(r_m[q], z_m[q] - s)`` (weights in m, include 2 pi r), and
    ``Phi = sum flux_weight[q] * Phi_filament(r_m[q], z_m[q] - s)``.
    """

    method: str
    r_m: np.ndarray
    z_m: np.ndarray
    kem_weight_m: np.ndarray
    flux_weight: np.ndarray


@dataclass(frozen=True)
class CouplingResult:
    """k_em, dk_em/ds and Phi on the grid s_m; status 'ok' or a message."""

    s_m: np.ndarray
    kem_N_per_A: np.ndarray
    dkem_ds_N_per_A_m: np.ndarray
    flux_Wb: np.ndarray
    field_points: int
    status: str = "ok"
    message: str = ""


def _check_method(method: str, sliding_radius: str) -> None:
    if method not in METHODS:
        raise InputError(f"method: expected one of {', '.join(METHODS)}, got {method!r}")
    if sliding_radius not in SLIDING_RADII:
        raise InputError(f"sliding radius: expected one of {', '.join(SLIDING_RADII)}, got {sliding_radius!r}")


def coupling_nodes(device: Device, method: str = "per_turn", quadrature: int = 3,
                   sliding_radius: str = "inner") -> CouplingNodes:
    """Field points and weights of a method (see the module docstring)."""
    _check_method(method, sliding_radius)
    require_device("coupling_nodes", device, "magnet", "coil")
    coil = device.coil
    if method == "per_turn":
        centres = turn_centres(coil)
        rule = cross_section_rule(quadrature)
        a = coil.wire_radius_m
        r = (centres.r_m[:, None] + a * rule.dx[None, :]).ravel()
        z = (centres.z_m[:, None] + a * rule.dy[None, :]).ravel()
        w = np.tile(rule.weight, centres.r_m.size)
        return CouplingNodes(method, r, z, 2.0 * math.pi * r * w, w.copy())
    # sliding_average: composite Gauss-Legendre over the coil height at the inner radius.
    cross_section_rule(quadrature)  # same validation of the order
    n_pitch = coil.turns_per_layer
    x, wx = np.polynomial.legendre.leggauss(int(quadrature))
    pitch = coil.pitch_m
    starts = -0.5 * coil.height_m + pitch * np.arange(n_pitch)
    z = (starts[:, None] + 0.5 * pitch * (x[None, :] + 1.0)).ravel()
    w_mean = np.tile(0.5 * wx, n_pitch) / n_pitch  # weights of the mean over the height, sum 1
    r_gap = coil.inner_radius_m
    if sliding_radius == "inner":
        r_force = coil.inner_radius_m
    else:
        r_force = float(np.mean(turn_centres(coil).r_m))
    n = coil.turns
    r = np.full(z.size, r_gap)
    # Phi consistent with k = 2 pi R n B_m: n R/r_gap times the mean filament flux at r_gap.
    return CouplingNodes(method, r, z, 2.0 * math.pi * r_force * n * w_mean, n * (r_force / r_gap) * w_mean)


def compute_coupling(device: Device, s_m, method: str = "per_turn", quadrature: int = 3,
                     sliding_radius: str = "inner") -> CouplingResult:
    """k_em(s), dk_em/ds and Phi(s) at magnet offsets s_m (m).

    Parameters
    ----------
    device : Device
        Needs [magnet] and [coil].
    s_m : array_like
        Magnet centre minus coil centre, m.
    method : {'per_turn', 'sliding_average'}
        Coupling model.
    quadrature : int
        Wire cross-section order (per_turn) or Gauss nodes per pitch (sliding_average).
    sliding_radius : {'inner', 'mean'}
        R of the sliding average.
    """
    s = np.atleast_1d(np.asarray(s_m, dtype=np.float64))
    if s.ndim != 1 or not np.all(np.isfinite(s)):
        raise InputError("s_m: expected a finite 1-D array of offsets in metres")
    nodes = coupling_nodes(device, method, quadrature, sliding_radius)
    kem = np.empty(s.size)
    dkem = np.empty(s.size)
    phi = np.empty(s.size)
    # Bounded memory for huge grids; the default table (2001 x 144 points) is one Magpylib call.
    step = max(1, MAX_FIELD_POINTS_PER_CALL // nodes.r_m.size)
    for lo in range(0, s.size, step):
        hi = min(s.size, lo + step)
        kem[lo:hi], dkem[lo:hi], phi[lo:hi] = _coupling_chunk(device.magnet, nodes, s[lo:hi])
    n_field = s.size * nodes.r_m.size
    if not (np.all(np.isfinite(kem)) and np.all(np.isfinite(dkem)) and np.all(np.isfinite(phi))):
        return CouplingResult(s, kem, dkem, phi, n_field, "failed",
                              "non-finite field value (a field point on the magnet surface?)")
    return CouplingResult(s, kem, dkem, phi, n_field)


def _coupling_chunk(mag, nodes: CouplingNodes, s: np.ndarray):
    """k_em, dk_em/ds, Phi at offsets s: one Magpylib call for B_r, one numba pass for Phi and dB_r/dz."""
    r = np.broadcast_to(nodes.r_m[None, :], (s.size, nodes.r_m.size))
    z = nodes.z_m[None, :] - s[:, None]
    field = magnet_field_rz(mag, r, z)
    kem = field.br_T @ nodes.kem_weight_m
    flux, dbr = sheet_flux_and_dbr_dz(np.ascontiguousarray(r).ravel(), np.ascontiguousarray(z).ravel(),
                                      mag.radius_m, mag.height_m, mag.polarization_T)
    dkem = -(dbr.reshape(z.shape) @ nodes.kem_weight_m)
    phi = flux.reshape(z.shape) @ nodes.flux_weight
    return kem, dkem, phi


@dataclass(frozen=True)
class MethodComparison:
    """k_em of the paper's sliding average (R = inner) and of per_turn at offsets s_m, and their ratio - 1."""

    s_m: np.ndarray
    per_turn_N_per_A: np.ndarray
    sliding_N_per_A: np.ndarray
    relative_difference: np.ndarray  # sliding/per_turn - 1, dimensionless
    status: str = "ok"
    message: str = ""


def compare_methods(device: Device, s_m, quadrature: int = 3) -> MethodComparison:
    """How far the paper's sliding average (R = inner radius) is from per_turn at offsets s_m (m)."""
    pt = compute_coupling(device, s_m, "per_turn", quadrature)
    sl = compute_coupling(device, s_m, "sliding_average", quadrature, "inner")
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = np.where(pt.kem_N_per_A != 0.0, sl.kem_N_per_A / pt.kem_N_per_A - 1.0, 0.0)
    return MethodComparison(pt.s_m, pt.kem_N_per_A, sl.kem_N_per_A, rel,
                            message=f"{rel.size} offsets: max |sliding/per_turn - 1| = {np.max(np.abs(rel)):.3g}")


def wire_length_m(coil: Coil, turn_radius: str = "centre") -> float:
    """Wire length, m: ``sum 2 pi r_i`` over the true turn-centre radii ('centre'), or ``turns 2 pi inner_radius`` ('inner', the paper)."""
    check_type("wire_length_m", "coil", coil, Coil, "an emfield.Coil (device.coil)")
    if turn_radius == "centre":
        return float(winding_wire_length_m(coil.first_turn_radius_m, coil.pitch_m, coil.turns_per_layer, coil.layers))
    if turn_radius == "inner":
        return coil.turns * 2.0 * math.pi * coil.inner_radius_m
    raise InputError(f"turn_radius: expected 'centre' or 'inner', got {turn_radius!r}")


def coil_resistance_ohm(coil: Coil, turn_radius: str = "centre", resistivity_ohm_m: float | None = None) -> float:
    """DC resistance from wire length and resistivity, ohm (ignores ``coil.resistance_ohm``).

    Parameters
    ----------
    coil : Coil
        The winding.
    turn_radius : {'centre', 'inner'}
        Length from the true turn radii or, as the paper, from the inner radius.
    resistivity_ohm_m : float, optional
        Overrides ``coil.resistivity_ohm_m``, ohm·m.
    """
    check_type("coil_resistance_ohm", "coil", coil, Coil, "an emfield.Coil (device.coil)")
    rho = coil.resistivity_ohm_m if resistivity_ohm_m is None else float(resistivity_ohm_m)
    return float(wire_resistance_ohm(rho, wire_length_m(coil, turn_radius), coil.wire_radius_m))


def effective_resistance_ohm(coil: Coil) -> float:
    """R_b used by the models, ohm: the declared ``resistance_ohm`` if given, else computed (true radii)."""
    check_type("effective_resistance_ohm", "coil", coil, Coil, "an emfield.Coil (device.coil)")
    return coil.resistance_ohm if coil.resistance_ohm is not None else coil_resistance_ohm(coil)


@dataclass(frozen=True)
class Table1Row:
    """One wire of paper Table 1: the paper's values and ours, ohm."""

    wire_radius_m: float
    paper_theoretical_ohm: float
    paper_measured_min_ohm: float
    paper_measured_max_ohm: float
    ours_inner_radius_ohm: float  # length 8*2*pi*1.0 mm, as the paper
    ours_true_radius_ohm: float   # length from the true turn radius 1.0 mm + wire radius


@dataclass(frozen=True)
class Table1Comparison:
    """Paper Table 1 next to our resistances."""

    resistivity_ohm_m: float
    rows: tuple[Table1Row, ...]
    status: str = "ok"
    message: str = ""

    def to_text(self) -> str:
        """Plain-text table in mOhm."""
        lines = [f"Table 1 (8 turns, coil radius 1.0 mm, resistivity {self.resistivity_ohm_m:.3g} ohm m), mOhm",
                 f"{'wire r [um]':>11} {'paper theory':>12} {'paper measured':>15} {'ours L=8*2pi*1mm':>17} "
                 f"{'ours true radius':>17}"]
        for r in self.rows:
            lines.append(f"{r.wire_radius_m * 1e6:11.0f} {r.paper_theoretical_ohm * 1e3:12.0f} "
                         f"{r.paper_measured_min_ohm * 1e3:7.0f}-{r.paper_measured_max_ohm * 1e3:<7.0f} "
                         f"{r.ours_inner_radius_ohm * 1e3:17.1f} {r.ours_true_radius_ohm * 1e3:17.1f}")
        return "\n".join(lines)


def table1_comparison(resistivity_ohm_m: float = COPPER_RESISTIVITY_OHM_M) -> Table1Comparison:
    """Resistances of paper Table 1's three 8-turn coils, ours (two wire lengths) next to the paper's."""
    rows = []
    for a, theory, lo, hi in PAPER_TABLE1:
        coil = Coil(inner_radius_m=PAPER_TABLE1_RADIUS_M, wire_radius_m=a, turns=PAPER_TABLE1_TURNS, layers=1,
                    resistivity_ohm_m=resistivity_ohm_m)
        rows.append(Table1Row(a, theory, lo, hi, coil_resistance_ohm(coil, "inner"), coil_resistance_ohm(coil, "centre")))
    return Table1Comparison(float(resistivity_ohm_m), tuple(rows))
