"""Validated API: conductor materials of the coil wire (resistivity and density), an extensible table.

The built-in table holds the three conductors the paper's perspective names (copper, aluminium,
silver), at 20 °C. A SPACE file adds or overrides entries with ``[materials.NAME]`` tables
(``resistivity_ohm_m``, ``density_kg_per_m3``); see :mod:`fwnav.design.space`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from emfield.device import COPPER_RESISTIVITY_OHM_M
from emfield.errors import InputError

__all__ = ["Material", "BUILTIN_MATERIALS", "conductance_per_mass"]


@dataclass(frozen=True)
class Material:
    """A wire conductor.

    Parameters
    ----------
    name : str
        Name used in SPACE files and designs.csv.
    resistivity_ohm_m : float
        Electrical resistivity at 20 °C, ohm·m.
    density_kg_per_m3 : float
        Mass density, kg/m^3.
    """

    name: str
    resistivity_ohm_m: float
    density_kg_per_m3: float

    def __post_init__(self) -> None:
        for key in ("resistivity_ohm_m", "density_kg_per_m3"):
            v = getattr(self, key)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
                raise InputError(f"material {self.name!r}: {key} expected a finite number > 0, got {v!r}")
            object.__setattr__(self, key, float(v))


def conductance_per_mass(material: Material) -> float:
    """1/(resistivity x density), 1/(ohm·kg/m^2): the figure of merit of a wire conductor.

    A wire of length L and cross-section A has G = A/(rho_e L) and m = rho_m A L, so at equal
    length G/m = 1/(rho_e rho_m L^2): the conductance per kilogram scales as 1/(rho_e rho_m).
    """
    return 1.0 / (material.resistivity_ohm_m * material.density_kg_per_m3)


# Handbook values at 20 °C (CRC Handbook of Chemistry and Physics); copper's resistivity is the
# one emfield uses for device files, so a copper design and its device file agree.
BUILTIN_MATERIALS: dict[str, Material] = {
    "copper": Material("copper", COPPER_RESISTIVITY_OHM_M, 8960.0),
    "aluminium": Material("aluminium", 2.65e-8, 2700.0),
    "silver": Material("silver", 1.59e-8, 10490.0),
}
