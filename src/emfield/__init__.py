"""emfield: magnet/coil geometry -> B_r at the windings -> tabulated coupling k_em(s).

Three layers (docs/architecture.md):

1. **kernels** (numba ``@njit(cache=True)`` over float64 arrays; no objects, no I/O):
   :mod:`emfield.interp` (O(1) cubic Hermite k_em(s) and its slope, called by the resonator's hot
   loops) and :mod:`emfield._sheet` (closed forms of the magnet's equivalent current sheet: flux
   through a filament and dB_r/dz, via Bulirsch's cel).
2. **validated API** (frozen dataclasses, SI units, the unit in every name):
   :mod:`emfield.device` (Magnet, Coil, Mechanics, Device; TOML parsing and validation),
   :mod:`emfield.geometry` (turn centres, wire cross-section quadrature),
   :mod:`emfield.field` (Magpylib B of the magnet, one vectorised call; a Magpylib model as the magnet),
   :mod:`emfield.coupling` (k_em per_turn / sliding_average, Phi, resistance, Table 1),
   :mod:`emfield.table` (KemTable, build_table).
3. **edges**: :mod:`emfield.cache` (HDF5 files, atomic writes, file locks); the TOML reader lives
   in :mod:`emfield.device`; the CLI is ``fwnav table`` in :mod:`fwnav.commands.table`.

Signs: s = magnet centre minus coil centre; positive current circulates +phi; k_em is the axial force
on the magnet per ampere; k_em = dPhi/ds; back-EMF e = -k_em * ds/dt.
"""

from emfield.cache import clear_tables, get_table, list_tables, read_table_file, resolve_cache_dir
from emfield.coupling import (
    CouplingResult,
    MethodComparison,
    Table1Comparison,
    coil_resistance_ohm,
    compare_methods,
    compute_coupling,
    effective_resistance_ohm,
    table1_comparison,
    wire_length_m,
)
from emfield.device import Coil, Device, Magnet, Mechanics, load_device, paper_prototype, parse_device
from emfield.errors import CacheError, DeviceError, InputError
from emfield.field import magnet_from_magpylib
from emfield.geometry import cross_section_rule, turn_centres
from emfield.interp import kem_interp, kem_interp_array, kem_interp_slope, kem_interp_slope_array
from emfield.table import SCHEMA_VERSION, KemTable, build_table, table_spec

__all__ = [
    "Magnet",
    "Coil",
    "Mechanics",
    "Device",
    "load_device",
    "parse_device",
    "paper_prototype",
    "magnet_from_magpylib",
    "turn_centres",
    "cross_section_rule",
    "CouplingResult",
    "MethodComparison",
    "Table1Comparison",
    "compute_coupling",
    "compare_methods",
    "wire_length_m",
    "coil_resistance_ohm",
    "effective_resistance_ohm",
    "table1_comparison",
    "KemTable",
    "build_table",
    "table_spec",
    "SCHEMA_VERSION",
    "get_table",
    "read_table_file",
    "list_tables",
    "clear_tables",
    "resolve_cache_dir",
    "kem_interp",
    "kem_interp_slope",
    "kem_interp_array",
    "kem_interp_slope_array",
    "InputError",
    "DeviceError",
    "CacheError",
]
