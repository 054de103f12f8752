"""Edge: sections 2 and 3 of `fwnav reproduce`: the paper's Table 1 (coil resistance) and Table 2 (mechanical
values and the first resonance).
"""

from __future__ import annotations

import numpy as np

from emfield import coupling as em_coupling
from emfield.coupling import effective_resistance_ohm
from emfield.inductance import inductance_report
from resonator.model import Model
from resonator.paper import PAPER_MEAN_MASS_KG, PAPER_RESONANCE_HZ, PAPER_TABLE2
from fwnav.report import Range, Section, Table, Text
from fwnav.report import quantity as _q
from fwnav.reproduce.context import SECTION_TITLES, _Context, _device_source, _is_builtin



def _device_table1_blocks(ctx: _Context) -> list:
    """Table 1 for the device's own coil: its winding and its resistance from the wire, two lengths."""
    coil = ctx.device.require("coil").coil
    src = lambda key: _device_source(ctx, f"coil.{key}")  # noqa: E731
    inner = em_coupling.coil_resistance_ohm(coil, turn_radius="inner")
    true = em_coupling.coil_resistance_ohm(coil, turn_radius="centre")
    return [
        ("Coil resistance R_b = ρ·ℓ/(π a²) of this device's coil: n = ",
         _q("table1.device.turns", "turns of the device's coil", float(coil.turns), "", src("turns"), digits=9),
         " turns in ", _q("table1.device.layers", "layers of the device's coil", float(coil.layers), "",
                          src("layers"), digits=9),
         " layer(s), inner radius R_in = ",
         _q("table1.device.inner_radius_mm", "inner (bore) radius R_in of the device's coil", coil.inner_radius_m,
            "mm", src("inner_radius_m")),
         ", wire radius a = ",
         _q("table1.device.wire_radius_um", "wire radius a of the device's coil", coil.wire_radius_m, "µm",
            src("wire_radius_m")),
         ", resistivity ",
         _q("table1.resistivity_ohm_m", "wire resistivity", coil.resistivity_ohm_m, "Ω·m",
            src("resistivity_ohm_m"), note="emfield default for copper unless given"),
         ". With the wire length at the true turn radii R_b = ",
         _q("table1.device.true_radius_mOhm", "resistance, wire length at the true turn radii", true, "mΩ",
            "computed"),
         "; with every turn at R_in (the paper's way of counting the length) it would be ",
         _q("table1.device.inner_radius_mOhm", "resistance, wire length n·2π·R_in", inner, "mΩ", "computed"),
         "."),
    ]


def _step_table1(ctx: _Context) -> Section:
    if not _is_builtin(ctx.device):
        blocks = _device_table1_blocks(ctx)
        blocks += _resistance_sentence(ctx)
        return Section("table1", "2. Coil resistance (the paper's Table 1, for this device's coil)",
                       blocks=tuple(blocks))
    coupling = em_coupling
    comparison = coupling.table1_comparison()
    rows = []
    for r in comparison.rows:
        tag = f"r{round(r.wire_radius_m * 1e6):d}um"
        rows.append((
            _q(f"table1.{tag}.wire_radius_um", "wire radius", r.wire_radius_m, "µm", "paper"),
            _q(f"table1.{tag}.paper_theoretical_mOhm", "paper, theoretical resistance", r.paper_theoretical_ohm,
               "mΩ", "paper"),
            Range(_q(f"table1.{tag}.paper_measured_min_mOhm", "paper, measured resistance (min)",
                     r.paper_measured_min_ohm, "mΩ", "paper"),
                  _q(f"table1.{tag}.paper_measured_max_mOhm", "paper, measured resistance (max)",
                     r.paper_measured_max_ohm, "mΩ", "paper")),
            _q(f"table1.{tag}.ours_paper_length_mOhm", "ours, wire length n·2π·R_in (the paper's)",
               r.ours_inner_radius_ohm, "mΩ", "computed"),
            _q(f"table1.{tag}.ours_true_radius_mOhm",
               "ours, wire length at the true turn radius R_in + a", r.ours_true_radius_ohm, "mΩ",
               "computed"),
            _q(f"table1.{tag}.true_vs_paper_pct", "true-radius resistance relative to the paper's theoretical value",
               r.ours_true_radius_ohm / r.paper_theoretical_ohm - 1.0, "%", "computed", digits=2),
        ))
    turns = _q("table1.turns", "turns of the Table 1 coils", float(coupling.PAPER_TABLE1_TURNS), "", "paper")
    radius = _q("table1.inner_radius_mm", "inner (bore) radius R_in of the Table 1 coils",
                coupling.PAPER_TABLE1_RADIUS_M, "mm", "paper")
    blocks: list = [
        ("Coil resistance R_b = ρ·ℓ/(π a²) of a single-layer coil of n = ", turns, " turns, inner radius R_in = ",
         radius, ", wire radius a and resistivity ",
         _q("table1.resistivity_ohm_m", "wire resistivity (copper)", comparison.resistivity_ohm_m, "Ω·m",
            "computed", note="emfield default for copper"),
         ". The paper's theoretical values follow from a wire length ℓ = n·2π·R_in; with the true turn "
         "radius R_in + a the wire is a few percent longer."),
        Table("table1-table", ("Table 1: paper (theoretical, measured range) and ours, two wire lengths.",),
              ("wire radius", "paper theoretical", "paper measured", "ours, ℓ = n·2π·R_in (paper's length)",
               "ours, ℓ = n·2π·(R_in + a)", "true vs paper theoretical"),
              tuple(rows)),
    ]
    blocks += _resistance_sentence(ctx)
    return Section("table1", SECTION_TITLES["table1"], blocks=tuple(blocks))


def _resistance_sentence(ctx: _Context) -> list:
    """R_b used by the simulations and the inductance the paper neglects (any device with a coil)."""
    blocks: list = []
    dev = ctx.device
    if dev.coil is not None:
        used = effective_resistance_ohm(dev.coil)
        declared = dev.coil.resistance_ohm is not None
        sentence: list = [
            "Resistance R_b used by the simulations below: ",
            _q("table1.device_resistance_mOhm", "coil resistance R_b used in the model", used, "mΩ",
               _device_source(ctx, "coil.resistance_ohm") if declared else "computed",
               note="[coil] resistance_ohm when given, else computed from the wire length"),
            " (declared in the device file)." if declared else " (computed from the wire length).",
        ]
        if dev.mechanics is not None:
            f1 = float(np.sqrt(dev.mechanics.stiffness_N_per_m / dev.mechanics.mass_kg) / (2 * np.pi))
            ind = inductance_report(dev.coil, used, f1)
            sentence += [
                " The paper neglects the coil inductance; computed from the turn geometry it is L = ",
                _q("table1.inductance_nH", "coil inductance L (self + mutual terms)", ind.inductance_H, "nH",
                   "computed"),
                ", so at the resonance ωL/R_b = ",
                _q("table1.omega_L_over_R", "ωL/R_b at f1", ind.omega_L_over_R, "", "computed"),
                " — negligible indeed." if ind.omega_L_over_R < 0.1 else ".",
            ]
        blocks.append(tuple(sentence))
    return blocks


def _step_table2(ctx: _Context) -> Section:
    paper_resonance_Hz = PAPER_RESONANCE_HZ
    dev = ctx.device.require("mechanics")
    mech = dev.mechanics
    units = {"stiffness_N_per_m": ("N/m", "k_eq"), "mass_kg": ("mg", "m_eq"), "damping_N_s_per_m": ("N·s/m", "R_eq")}
    if not _is_builtin(dev):
        return _device_table2(ctx, units)
    rows = []
    for name, (theo, meas, used) in PAPER_TABLE2.items():
        unit, sym = units[name]
        ours = float(getattr(mech, name))
        rows.append((
            Text(f"table2.{name}.symbol", "parameter", f"{sym} [{unit}]", "paper"),
            Range(_q(f"table2.{name}.theoretical_min", f"{sym} theoretical (min)", theo[0], unit, "paper"),
                  _q(f"table2.{name}.theoretical_max", f"{sym} theoretical (max)", theo[1], unit, "paper"))
            if theo is not None else None,
            Range(_q(f"table2.{name}.measured_min", f"{sym} measured (min)", meas[0], unit, "paper"),
                  _q(f"table2.{name}.measured_max", f"{sym} measured (max)", meas[1], unit, "paper")),
            _q(f"table2.{name}.used", f"{sym} used in the paper's model", used, unit, "paper"),
            _q(f"table2.{name}.device", f"{sym} in this run's device file", ours, unit,
               "paper" if _is_builtin(dev) else "computed", note=f"from {dev.source}"),
        ))
    model = Model(mass_kg=mech.mass_kg, stiffness_N_per_m=mech.stiffness_N_per_m,
                  damping_N_s_per_m=mech.damping_N_s_per_m)
    f1 = model.natural_frequency_Hz
    f1_mean_mass = float(np.sqrt(mech.stiffness_N_per_m / PAPER_MEAN_MASS_KG) / (2 * np.pi))
    xi = mech.damping_N_s_per_m / (2.0 * np.sqrt(mech.stiffness_N_per_m * mech.mass_kg))
    return Section("table2", SECTION_TITLES["table2"], blocks=(
        Table("table2-table", ("Table 2: the paper's theoretical, measured and used values, and this run's device.",),
              ("parameter", "paper theoretical", "paper measured", "paper used", "this run"), tuple(rows)),
        ("First resonance from the device values, f1 = √(k_eq/m_eq)/2π = ",
         _q("table2.f1_Hz", "first resonance f1 from k_eq and m_eq of the device", f1, "Hz", "computed", digits=4),
         " (paper: ", _q("table2.paper_f1_Hz", "paper's resonance (Section IV)", paper_resonance_Hz, "Hz", "paper"),
         "). With the paper's mean weighed mass ",
         _q("table2.paper_mean_mass_mg", "mean weighed mass (Section III.B.2)", PAPER_MEAN_MASS_KG, "mg", "paper"),
         " instead of the used value it would be ",
         _q("table2.f1_mean_mass_Hz", "f1 with the mean weighed mass", f1_mean_mass, "Hz", "computed", digits=4),
         ". Damping ratio ξ = R_eq/(2√(k m)) = ",
         _q("table2.damping_ratio", "damping ratio ξ (paper eq. 7)", xi, "", "computed"),
         ", quality factor Q = 1/(2ξ) = ",
         _q("table2.quality_factor", "quality factor Q", model.quality_factor, "", "computed"), "."),
    ))


def _device_table2(ctx: _Context, units: dict) -> Section:
    """Table 2 for another device: its own mechanical values and f1, no paper column."""
    mech = ctx.device.mechanics
    rows = tuple(
        (Text(f"table2.{name}.symbol", "parameter", f"{sym} [{unit}]", "computed"),
         _q(f"table2.{name}.device", f"{sym} in this run's device file", float(getattr(mech, name)), unit,
            _device_source(ctx, f"mechanics.{name}"), note=f"from {ctx.device.source}"))
        for name, (unit, sym) in units.items())
    model = Model(mass_kg=mech.mass_kg, stiffness_N_per_m=mech.stiffness_N_per_m,
                  damping_N_s_per_m=mech.damping_N_s_per_m)
    xi = mech.damping_N_s_per_m / (2.0 * np.sqrt(mech.stiffness_N_per_m * mech.mass_kg))
    return Section("table2", "3. Mechanical values and the first resonance (the paper's Table 2, for this device)",
                   blocks=(
        Table("table2-table", ("The device's mechanical values.",), ("parameter", "this device"), rows),
        ("First resonance from the device values, f1 = √(k_eq/m_eq)/2π = ",
         _q("table2.f1_Hz", "first resonance f1 from k_eq and m_eq of the device", model.natural_frequency_Hz, "Hz",
            "computed", digits=4),
         ". Damping ratio ξ = R_eq/(2√(k m)) = ",
         _q("table2.damping_ratio", "damping ratio ξ (paper eq. 7)", xi, "", "computed"),
         ", quality factor Q = 1/(2ξ) = ",
         _q("table2.quality_factor", "quality factor Q", model.quality_factor, "", "computed"), "."),
    ))
