"""emfield: magnet/coil geometry -> B_r at the windings -> tabulated coupling k_em(s).

The first package of the import order (emfield -> resonator -> resonator.diagnosis -> fwnav). Its
modules by role (the roles: docs/architecture.md):

* **kernels** (numba ``@njit(cache=True)`` over float64 arrays; no objects, no I/O):
  :mod:`emfield.interp_kernels` (O(1) cubic Hermite k_em(s) and its slope, called by the resonator's hot
  loops), :mod:`emfield._sheet_kernels` (closed forms of the magnet's equivalent current sheet: flux
  through a filament and dB_r/dz, via Bulirsch's cel), :mod:`emfield.loop_kernels` and
  :mod:`emfield.designs_kernels` (closed-form k_em of a winding and of a chunk of designs).
* **validated API** (frozen dataclasses, SI units, the unit in every name):
  :mod:`emfield.device` (Magnet, Coil, Mechanics, Device; TOML parsing and validation),
  :mod:`emfield.geometry` (turn centres, wire cross-section quadrature),
  :mod:`emfield.field` (Magpylib B of the magnet, one vectorised call; a Magpylib model as the magnet),
  :mod:`emfield.coupling` (k_em per_turn / sliding_average, Phi, resistance, Table 1),
  :mod:`emfield.table` (KemTable, build_table), :mod:`emfield.winding`, :mod:`emfield.thermal`.
* **edges**: :mod:`emfield.cache` (HDF5 files, atomic writes, file locks); the TOML reader lives
  in :mod:`emfield.device`.

Signs: s = magnet centre minus coil centre; positive current circulates +phi; k_em is the axial force
on the magnet per ampere; k_em = dPhi/ds; back-EMF e = -k_em * ds/dt.
"""

from emfield._lazy import lazy_exports

# public names, imported on first use (emfield._lazy): `import emfield.errors` stays cheap
_EXPORTS = {
    "clear_tables": "emfield.cache",
    "get_table": "emfield.cache",
    "list_tables": "emfield.cache",
    "read_table_file": "emfield.cache",
    "resolve_cache_dir": "emfield.cache",
    "CouplingResult": "emfield.coupling",
    "MethodComparison": "emfield.coupling",
    "Table1Comparison": "emfield.coupling",
    "coil_resistance_ohm": "emfield.coupling",
    "compare_methods": "emfield.coupling",
    "compute_coupling": "emfield.coupling",
    "effective_resistance_ohm": "emfield.coupling",
    "table1_comparison": "emfield.coupling",
    "wire_length_m": "emfield.coupling",
    "Coil": "emfield.device",
    "Device": "emfield.device",
    "Magnet": "emfield.device",
    "Mechanics": "emfield.device",
    "load_device": "emfield.device",
    "paper_prototype": "emfield.device",
    "parse_device": "emfield.device",
    "CacheError": "emfield.errors",
    "DeviceError": "emfield.errors",
    "InputError": "emfield.errors",
    "magnet_from_magpylib": "emfield.field",
    "cross_section_rule": "emfield.geometry",
    "turn_centres": "emfield.geometry",
    "kem_interp": "emfield.interp_kernels",
    "kem_interp_array": "emfield.interp_kernels",
    "kem_interp_slope": "emfield.interp_kernels",
    "kem_interp_slope_array": "emfield.interp_kernels",
    "SCHEMA_VERSION": "emfield.table",
    "KemTable": "emfield.table",
    "build_table": "emfield.table",
    "table_spec": "emfield.table",
}
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS, globals())

# The package's public names: the modules' own __all__ lists again, by design (the API in one place).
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
