"""fwnav.design: search coil and magnet designs for efficiency and mass (`fwnav design`).

The physics comes from the packages to the left: :mod:`emfield.winding` (geometry, R_b, mass),
:mod:`emfield.designs_kernels` (numba k_em of a chunk of designs, the |k_em| peak) and
:mod:`resonator.power` (eta_e, current and voltage at resonance). Here: :mod:`~fwnav.design.space` (SPACE.toml), :mod:`~fwnav.design.materials`,
:mod:`~fwnav.design.evaluate` (one chunk), :mod:`~fwnav.design.search` (grid, NSGA-II),
:mod:`~fwnav.design.run` (Dask, chunk store, resume) -> :mod:`~fwnav.design.outputs` (CSV, TOML,
figures, HTML), :mod:`~fwnav.design.recheck` (time-domain check of the winner),
:mod:`~fwnav.design.cli` (the `fwnav design` subcommand). docs/design.md derives the physics.

Roles (docs/architecture.md): space, materials, evaluate, search and recheck are validated API; run,
outputs, csvfile and cli are edges; no kernels.
"""

from fwnav.design.evaluate import COLUMNS, DesignTable, electrical_efficiency, evaluate_ids, evaluate_values
from fwnav.design.materials import BUILTIN_MATERIALS, Material
from fwnav.design.space import DesignSpace, SpaceError, default_space, load_space, parse_space

__all__ = ["COLUMNS", "DesignTable", "electrical_efficiency", "evaluate_ids", "evaluate_values",
           "BUILTIN_MATERIALS", "Material", "DesignSpace", "SpaceError", "default_space", "load_space",
           "parse_space"]
