"""Validated API: the one registry of the parameters the diagnoses fit or derive: key (SI unit in the name), the
entry of the packed parameter array it sets (:mod:`resonator.layout`), its unit, the symbol the
sentences use and the label pages show. Each effect names the parameter it adds."""

from __future__ import annotations

import re
from dataclasses import dataclass

from resonator import layout

__all__ = ["Parameter", "PARAMETERS", "EFFECT_PARAMETER", "unit_of", "ADEQUACY_RATIO", "MASS_SCALED",
           "in_sensor_units", "per_mass", "gain_per_mass_unit"]

# a selected model whose held-out error exceeds this many times the data's own (model-free) noise is
# reported as inadequate, in both diagnoses
ADEQUACY_RATIO = 3.0


@dataclass(frozen=True)
class Parameter:
    name: str                 # key of the results and of the JSON, SI unit in the name
    index: int | None         # entry of the packed p it sets; None for a derived quantity
    unit: str                 # Unicode unit ("" for a gain whose unit depends on the drive)
    symbol: str               # short symbol of the cause sentences
    label: str                # label of the pages


PARAMETERS: dict[str, Parameter] = {p.name: p for p in (
    Parameter("mass_kg", layout.P_MASS, "kg", "m", "mass m"),
    Parameter("stiffness_N_per_m", layout.P_K, "N/m", "k", "stiffness k"),
    Parameter("damping_N_s_per_m", layout.P_DAMP, "N·s/m", "R", "damping R_eq"),
    Parameter("gain", layout.P_KEM0, "", "g", "force gain k_em (fitted force per ampere)"),
    Parameter("cubic_stiffness_N_per_m3", layout.P_KNL, "N/m³", "k_nl", "cubic stiffness k_nl"),
    Parameter("quadratic_stiffness_N_per_m2", layout.P_K2, "N/m²", "k2", "quadratic stiffness k_2"),
    Parameter("quadratic_damping_N_s2_per_m2", layout.P_C2, "N·s²/m²", "c2", "quadratic damping c_2"),
    Parameter("coulomb_force_N", layout.P_FC, "N", "Fc", "Coulomb friction force F_c"),
    Parameter("rest_offset_m", layout.P_ZREST, "m", "s_rest", "rest offset of the magnet"),
    Parameter("drive_exponent", None, "1", "α", "drive exponent α"),
    Parameter("natural_frequency_Hz", None, "Hz", "f_n", "natural frequency f_n = √(k/m)/2π"),
    Parameter("quality_factor", None, "1", "Q", "quality factor Q"),
    Parameter("gain_per_mass", None, "", "g/m", "drive gain per unit mass"),
    Parameter("cubic_over_linear_stiffness_per_m2", None, "1/m²", "k_nl/k", "k_nl/k"),
    Parameter("quadratic_over_linear_stiffness_per_m", None, "1/m", "k2/k", "k_2/k"),
    # time series
    Parameter("force_offset_N", None, "N", "F0", "force offset F_0"),
    Parameter("initial_displacement_m", None, "m", "y0", "initial displacement"),
    Parameter("initial_velocity_m_per_s", None, "m/s", "v0", "initial velocity"),
    Parameter("base_gain_kg", layout.P_KEM0, "kg", "m_b", "base-acceleration gain (the mass m)"),
)}

# the parameter each effect of the vocabulary adds
EFFECT_PARAMETER = {
    "cubic_stiffness": "cubic_stiffness_N_per_m3",
    "quadratic_stiffness": "quadratic_stiffness_N_per_m2",
    "quadratic_damping": "quadratic_damping_N_s2_per_m2",
    "coulomb_friction": "coulomb_force_N",
    "coupling_variation": "rest_offset_m",
    "drive_exponent": "drive_exponent",
}


def unit_of(name: str) -> str:
    """The unit of a registered parameter, "" for an unknown key."""
    p = PARAMETERS.get(name)
    return p.unit if p is not None else ""


# Parameters that scale with the mass: without a measured mass (no device, or sensor units) the data fix
# only their ratio to it. Symbol and unit of parameter/m, "{R}" standing for the response unit.
MASS_SCALED = {
    "stiffness_N_per_m": ("k/m", "1/s²"),
    "damping_N_s_per_m": ("R/m", "1/s"),
    "cubic_stiffness_N_per_m3": ("k_nl/m", "1/(s²·{R}²)"),
    "quadratic_stiffness_N_per_m2": ("k2/m", "1/(s²·{R})"),
    "quadratic_damping_N_s2_per_m2": ("c2/m", "1/{R}"),
    "coulomb_force_N": ("Fc/m", "{R}/s²"),
}
# the metre as a unit token ("N/m³", "1/m²", "N·s/m"), not the m of "mm", "mN" or "m/s" prefixes of others
_METRE = re.compile(r"(?<![A-Za-zµ])m(?![A-Za-z])")
# the SI unit of each drive column (its name's suffix)
_DRIVE_SI_UNIT = {"current_rms_A": "A", "current_peak_A": "A", "force_peak_N": "N",
                  "base_acceleration_peak_m_s2": "m/s²", "voltage_rms_V": "V"}


def in_sensor_units(unit: str, response_unit: str = "m") -> str:
    """An SI unit with the metre of the response replaced by the declared sensor unit: "1/m²" -> "1/strain²"."""
    if not unit or response_unit == "m":
        return unit
    return _METRE.sub(response_unit, unit)


def per_mass(name: str, value: float, uncertainty: float, mass_kg: float,
             response_unit: str = "m") -> tuple[str, float, float, str] | None:
    """(symbol, value/m, uncertainty/m, unit) of a mass-scaled parameter (None for another one): what
    sweeps identify when the mass is only the nominal one."""
    if name not in MASS_SCALED:
        return None
    symbol, unit = MASS_SCALED[name]
    return symbol, value / mass_kg, uncertainty / mass_kg, unit.replace("{R}", response_unit)


def gain_per_mass_unit(si_gain_unit: str, drive_column: str, response_unit: str = "m",
                       drive_unit: str | None = None) -> str:
    """Unit of the drive gain per unit mass: response per s² per drive unit (N/(A·kg) = m/(s²·A) in SI)."""
    if response_unit == "m" and drive_unit is None:
        return {"N/A": "N/(A·kg)", "1": "1/kg", "kg": "1"}.get(si_gain_unit, "")
    drive = drive_unit or _DRIVE_SI_UNIT.get(drive_column, "")
    if response_unit == drive:
        return f"1/s² ({response_unit} of response per {drive} of drive)"
    return f"{response_unit}/(s²·{drive})"
