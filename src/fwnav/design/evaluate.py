"""Validated API: evaluate a chunk of designs at the target operating point (vectorised; k_em by numba).

For each design (docs/design.md derives every line):

* winding: turns = turns_per_layer x layers; pitch, wire length, R_b and the bare conductor's
  mass from :mod:`emfield.winding` (the one home, shared with :class:`emfield.Coil`);
  magnet mass = density x pi (D/2)^2 h;
* actuator mass = magnet + coil; moving mass m = structure + magnet; link stiffness k = m omega1^2;
* k_em at rest (given offset or the |k_em| peak) and at ``stroke_positions`` offsets rest + A u,
  u in [-1, 1]; kem_stroke_fraction = min k_em(rest + A u) / k_em(rest);
* at resonance under current drive, the closed forms of :func:`resonator.power.resonance_current_drive`:
  eta_e = beta/(beta + R_m), beta = k_em^2/R_b, i_rms = R_m omega A / (sqrt 2 |k_em|),
  U_rms = (R_b + k_em^2/R_m) i_rms; P_in = U_rms i_rms, current density i_rms / (pi wire_radius^2);
* feasible when every constraint holds; ``reason`` lists the violated ones, ';'-joined:
  magnet_does_not_fit (coil inner radius not larger than the magnet radius), no_coupling (k_em
  zero at the rest offset), actuator_mass, current, voltage, current_density (above their
  ``*_max``), stroke_coupling (k_em over the stroke below kem_stroke_fraction_min of its rest value).

Quantities that do not exist for a design (k_em of a magnet that does not fit the bore) are NaN
in the arrays and empty in the CSV; ``reason`` says why.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from emfield.designs_kernels import designs_kem
from emfield.geometry import cross_section_rule
from emfield.winding import (first_turn_radius_m, winding_pitch_m, winding_wire_length_m, wire_area_m2,
                             wire_mass_kg, wire_resistance_ohm)
from fwnav._interrupt import check_interrupt
from fwnav.design.space import PEAK, DesignSpace
# electrical_efficiency is re-exported: fwnav.design.outputs and the package namespace use it from here
from resonator.power import electrical_efficiency, resonance_current_drive

__all__ = ["COLUMNS", "VARIABLE_COLUMNS", "DesignTable", "evaluate_ids", "evaluate_values",
           "electrical_efficiency", "prototype_values", "device_values", "stroke_fractions"]

KERNEL_BATCH = 256   # designs per kernel call: a Ctrl-C waits at most one batch (~0.1 s)

VARIABLE_COLUMNS = ("magnet_diameter_m", "magnet_height_m", "polarization_T", "coil_inner_radius_m",
                    "coil_gap_m", "wire_radius_m", "turns_per_layer", "turns", "layers", "material",
                    "insulation_m", "magnet_density_kg_per_m3", "rest_offset_m")
RESULT_COLUMNS = ("kem_rest_N_per_A", "resistance_ohm", "wire_length_m", "magnet_mass_kg", "coil_mass_kg",
                  "actuator_mass_kg", "moving_mass_kg", "stiffness_N_per_m", "eta_e", "current_rms_A",
                  "voltage_rms_V", "input_power_W", "current_density_A_per_m2", "kem_stroke_fraction",
                  "feasible", "reason")
COLUMNS = ("design_id",) + VARIABLE_COLUMNS + RESULT_COLUMNS


@dataclass(frozen=True)
class DesignTable:
    """Evaluated designs, one array per column of :data:`COLUMNS` (SI units in the names)."""

    columns: dict
    status: str = "ok"
    message: str = ""

    def __len__(self) -> int:
        return int(self.columns["design_id"].shape[0])


def stroke_fractions(n: int) -> np.ndarray:
    """The n stroke positions as fractions of the amplitude, evenly spaced on [-1, 1]."""
    return np.linspace(-1.0, 1.0, n)


def prototype_values(space: DesignSpace) -> dict:
    """The paper prototype as design variables (copper, its declared rest offset), one-element arrays."""
    from fwnav.design.space import _prototype_fixed

    return {k: np.array([v]) for k, v in _prototype_fixed().items()}


def device_values(device, space: DesignSpace) -> tuple[dict, DesignSpace]:
    """A device file's magnet and coil as design variables (one-element arrays), and the space to
    evaluate them in: the conductor is the space's material of the coil's resistivity, or a material
    of that resistivity with copper's density when the space has none; the rest offset is the
    device's (the |k_em| peak without [mechanics]); the magnet density is the space's [fixed] one."""
    import dataclasses

    from fwnav.design.materials import BUILTIN_MATERIALS, Material

    device.require("magnet", "coil")
    m, c = device.magnet, device.coil
    rho = c.resistivity_ohm_m
    same = [k for k, mat in space.materials.items() if math.isclose(mat.resistivity_ohm_m, rho, rel_tol=1e-9)]
    if same:
        material = "copper" if "copper" in same else same[0]
    else:
        material = "device_conductor"
        mats = {**space.materials, material: Material(material, rho, BUILTIN_MATERIALS["copper"].density_kg_per_m3)}
        space = dataclasses.replace(space, materials=mats)
    rest = device.mechanics.rest_offset_m if device.mechanics is not None else PEAK
    values = {"magnet_diameter_m": m.diameter_m, "magnet_height_m": m.height_m, "polarization_T": m.polarization_T,
              "coil_inner_radius_m": c.inner_radius_m, "wire_radius_m": c.wire_radius_m,
              "turns_per_layer": c.turns_per_layer, "layers": c.layers, "material": material, "rest_offset_m": rest,
              "insulation_m": c.insulation_m,
              "magnet_density_kg_per_m3": space.levels["magnet_density_kg_per_m3"][0]}
    return {k: np.array([v], dtype=object if k in ("material", "rest_offset_m") else None) for k, v in values.items()}, space


def evaluate_ids(space: DesignSpace, ids, on_batch=None) -> DesignTable:
    """Evaluate the designs of the product space with these ids (see :meth:`DesignSpace.decode`);
    ``on_batch(n)`` is called after each kernel batch of n designs (progress)."""
    ids = np.asarray(ids, dtype=np.int64)
    lv = space.decode(ids)
    values = {name: np.array(space.levels[name], dtype=object)[lv[:, j]] for j, name in enumerate(space.names)}
    return evaluate_values(space, values, ids, on_batch)


def _float(values: dict, key: str, n: int) -> np.ndarray:
    return np.broadcast_to(np.asarray(values[key], dtype=np.float64), (n,)).copy()


def evaluate_values(space: DesignSpace, values: dict, ids=None, on_batch=None) -> DesignTable:
    """Evaluate designs given as variable arrays (names of :data:`fwnav.design.space.VARIABLES`).

    Parameters
    ----------
    space : DesignSpace
        Target, constraints, materials and evaluation options.
    values : dict of str -> array
        One entry per variable (coil_inner_radius_m or coil_gap_m); rest_offset_m may hold "peak".
    ids : array of int, optional
        Design ids to report (default -1: not a point of the product space).
    on_batch : callable, optional
        Called with the number of designs after each kernel batch (progress).
    """
    n = len(next(iter(values.values())))
    ids = np.full(n, -1, dtype=np.int64) if ids is None else np.asarray(ids, dtype=np.int64)
    tgt, con, opt = space.target, space.constraints, space.search
    d = _float(values, "magnet_diameter_m", n)
    h = _float(values, "magnet_height_m", n)
    pol = _float(values, "polarization_T", n)
    radius = 0.5 * d
    if "coil_gap_m" in values:
        gap = _float(values, "coil_gap_m", n)
        inner = radius + gap
    else:
        inner = _float(values, "coil_inner_radius_m", n)
        gap = inner - radius
    a = _float(values, "wire_radius_m", n)
    ins = _float(values, "insulation_m", n)
    tpl = np.asarray(values["turns_per_layer"], dtype=np.int64)
    layers = np.asarray(values["layers"], dtype=np.int64)
    material = np.asarray(values["material"], dtype=object)
    rest_in = np.asarray(values["rest_offset_m"], dtype=object)
    find_peak = np.array([v == PEAK for v in rest_in], dtype=bool)
    rest_given = np.array([0.0 if v == PEAK else float(v) for v in rest_in])
    rho_e = np.array([space.materials[m].resistivity_ohm_m for m in material])
    rho_m = np.array([space.materials[m].density_kg_per_m3 for m in material])

    turns = tpl * layers
    pitch = winding_pitch_m(a, ins)
    first = first_turn_radius_m(inner, a, ins)
    wire_length = winding_wire_length_m(first, pitch, tpl, layers)
    area = wire_area_m2(a)
    resistance = wire_resistance_ohm(rho_e, wire_length, a)
    coil_mass = wire_mass_kg(rho_m, wire_length, a)
    magnet_mass = _float(values, "magnet_density_kg_per_m3", n) * math.pi * radius * radius * h
    actuator_mass = magnet_mass + coil_mass
    moving_mass = tgt.structure_mass_kg + magnet_mass
    omega = 2.0 * math.pi * tgt.frequency_Hz
    stiffness = moving_mass * omega * omega

    fits = inner > radius
    rule = cross_section_rule(opt.quadrature)
    rest, kem, ratio = np.full(n, np.nan), np.full(n, np.nan), np.full(n, np.nan)
    stroke = stroke_fractions(opt.stroke_positions)
    # In batches, a Ctrl-C checked between them: never raised inside the kernel (each design's
    # numbers depend on that design only, so the batches change no bit of the results).
    for lo in range(0, n, KERNEL_BATCH):
        check_interrupt()
        b = slice(lo, lo + KERNEL_BATCH)
        rest[b], kem[b], ratio[b] = designs_kem(fits[b], radius[b], h[b], pol[b], first[b], pitch[b], tpl[b],
                                                layers[b], a[b], rest_given[b], find_peak[b], tgt.amplitude_m,
                                                stroke, rule.dx, rule.dy, rule.weight)
        if on_batch is not None:
            on_batch(min(KERNEL_BATCH, n - lo))
    check_interrupt()
    r_m = tgt.mechanical_damping_N_s_per_m
    coupled = fits & (kem != 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        eta, current, voltage = resonance_current_drive(kem, resistance, r_m, tgt.frequency_Hz, tgt.amplitude_m)
    eta, current, voltage = (np.where(coupled, x, np.nan) for x in (eta, current, voltage))
    power = voltage * current
    density = current / area

    checks = (
        ("magnet_does_not_fit", ~fits),
        ("no_coupling", fits & ~coupled),
        ("actuator_mass", actuator_mass > con.actuator_mass_kg_max),
        ("current", coupled & (current > con.current_rms_A_max)),
        ("voltage", coupled & (voltage > con.voltage_rms_V_max)),
        ("current_density", coupled & (density > con.current_density_A_per_m2_max)),
        ("stroke_coupling", coupled & (ratio < con.kem_stroke_fraction_min)),
    )
    reason = np.full(n, "", dtype=object)
    for token, bad in checks:
        for k in np.flatnonzero(bad):
            reason[k] = token if not reason[k] else reason[k] + ";" + token
    feasible = reason == ""

    cols = {
        "design_id": ids,
        "magnet_diameter_m": d, "magnet_height_m": h, "polarization_T": pol,
        "coil_inner_radius_m": inner, "coil_gap_m": gap, "wire_radius_m": a,
        "turns_per_layer": tpl, "turns": turns, "layers": layers, "material": material,
        "insulation_m": ins, "magnet_density_kg_per_m3": _float(values, "magnet_density_kg_per_m3", n),
        "rest_offset_m": rest,
        "kem_rest_N_per_A": kem, "resistance_ohm": resistance, "wire_length_m": wire_length,
        "magnet_mass_kg": magnet_mass, "coil_mass_kg": coil_mass, "actuator_mass_kg": actuator_mass,
        "moving_mass_kg": moving_mass, "stiffness_N_per_m": stiffness, "eta_e": eta,
        "current_rms_A": current, "voltage_rms_V": voltage, "input_power_W": power,
        "current_density_A_per_m2": density, "kem_stroke_fraction": ratio,
        "feasible": feasible, "reason": reason,
    }
    return DesignTable(cols, "ok", f"{n} designs, {int(feasible.sum())} feasible")
