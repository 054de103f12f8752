"""Validated API + its TOML edge: the design space of `fwnav design` (SPACE.toml), validated.

A SPACE file has these sections, all optional (SI units, the unit in every key name)::

    [fixed]        the value of every design variable that is not varied (default: the paper prototype)
    [space]        varied variables: NAME = {min = .., max = .., n = ..} or NAME = [v1, v2, ...]
    [target]       frequency_Hz, amplitude_m, mechanical_damping_N_s_per_m, structure_mass_kg
    [constraints]  actuator_mass_kg_max, current_rms_A_max, voltage_rms_V_max,
                   current_density_A_per_m2_max, kem_stroke_fraction_min
    [search]       method ('grid' | 'nsga2'), objective ('eta_e' | 'input_power'), quadrature,
                   stroke_positions, chunk_size, population, generations, seed
    [outputs]      map_variables = [X, Y] (the two variables of the eta_e map)
    [materials.NAME]  resistivity_ohm_m, density_kg_per_m3 (adds or overrides a conductor)

Design variables (the designs.csv column names): magnet_diameter_m, magnet_height_m,
polarization_T, coil_inner_radius_m or coil_gap_m (inner radius minus magnet radius; give one of
the two), wire_radius_m, turns_per_layer, layers (turns = turns_per_layer x layers), material,
rest_offset_m (a number, or "peak": the offset where |k_em| peaks, found per design),
insulation_m, magnet_density_kg_per_m3.

Every bad value raises :class:`~emfield.errors.InputError` naming file, section and key, with the
same checks and wording as device files (:mod:`emfield.device`).
"""

from __future__ import annotations

import hashlib
import json
import math
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from emfield.device import VALUE_KINDS, check_sections, check_value, did_you_mean, paper_prototype, read_toml_text
from emfield.device import Coil
from emfield.errors import DeviceError, InputError, check_type
from fwnav.design.materials import BUILTIN_MATERIALS, Material

__all__ = ["SpaceError", "DesignSpace", "Target", "Constraints", "SearchOptions", "VARIABLES",
           "load_space", "parse_space", "default_space", "PEAK", "METHODS", "OBJECTIVES"]

PEAK = "peak"
METHODS = ("grid", "nsga2")
OBJECTIVES = ("eta_e", "input_power")
DEFAULT_SPACE_RESOURCE = "default_space.toml"
MAX_DESIGNS = 10 ** 12  # mixed-radix ids must stay exact in int64
MAX_LEVELS = 100_000    # values of one variable: its levels are held (and hashed) in memory
MAX_QUADRATURE = 6      # order n costs 2n^2 filaments per turn


class SpaceError(InputError):
    """A SPACE file is missing, malformed or inconsistent."""


def _prototype_fixed() -> dict[str, Any]:
    d = paper_prototype()
    m, c, mech = d.magnet, d.coil, d.mechanics
    return {
        "magnet_diameter_m": m.diameter_m,
        "magnet_height_m": m.height_m,
        "polarization_T": m.polarization_T,
        "coil_inner_radius_m": c.inner_radius_m,
        "wire_radius_m": c.wire_radius_m,
        "turns_per_layer": c.turns_per_layer,
        "layers": c.layers,
        "material": "copper",
        "rest_offset_m": mech.rest_offset_m,
        "insulation_m": c.insulation_m,
        # sintered NdFeB; gives the prototype magnet's ~6.6 mg
        "magnet_density_kg_per_m3": 7500.0,
    }


# Variable -> value kind of emfield.device (plus "material" and "offset_or_peak").
VARIABLES: dict[str, str] = {
    "magnet_diameter_m": "length",
    "magnet_height_m": "length",
    "polarization_T": "tesla",
    "coil_inner_radius_m": "length",
    "coil_gap_m": "length",
    "wire_radius_m": "length",
    "turns_per_layer": "count",
    "layers": "count",
    "material": "material",
    "rest_offset_m": "offset_or_peak",
    "insulation_m": "length0",
    "magnet_density_kg_per_m3": "positive",
}

_TARGET = {
    "frequency_Hz": "positive",
    "amplitude_m": "length",
    "mechanical_damping_N_s_per_m": "positive",
    "structure_mass_kg": "positive",
}
_CONSTRAINTS = {
    "actuator_mass_kg_max": "positive",
    "current_rms_A_max": "positive",
    "voltage_rms_V_max": "positive",
    "current_density_A_per_m2_max": "positive",
    "kem_stroke_fraction_min": "fraction",
}
_SEARCH = {"method", "objective", "quadrature", "stroke_positions", "chunk_size", "population",
           "generations", "seed"}
_SECTIONS = ("fixed", "space", "target", "constraints", "search", "outputs", "materials")


@dataclass(frozen=True)
class Target:
    """Operating point every design must reach.

    Parameters
    ----------
    frequency_Hz : float
        First resonance f1 (the link stiffness is set to k = m (2 pi f1)^2), Hz.
    amplitude_m : float
        Required stroke amplitude A at f1, m.
    mechanical_damping_N_s_per_m : float
        Mechanical load R_m (damping seen by the magnet), N·s/m.
    structure_mass_kg : float
        Moving mass besides the magnet (tergum, links), kg.
    """

    frequency_Hz: float
    amplitude_m: float
    mechanical_damping_N_s_per_m: float
    structure_mass_kg: float


@dataclass(frozen=True)
class Constraints:
    """Feasibility limits (inf / 0 = no limit)."""

    actuator_mass_kg_max: float = math.inf
    current_rms_A_max: float = math.inf
    voltage_rms_V_max: float = math.inf
    current_density_A_per_m2_max: float = math.inf
    kem_stroke_fraction_min: float = 0.0


@dataclass(frozen=True)
class SearchOptions:
    """How the space is searched and evaluated."""

    method: str = "grid"
    objective: str = "eta_e"
    quadrature: int = 1
    stroke_positions: int = 21
    chunk_size: int = 2000
    population: int = 64
    generations: int = 40
    seed: int = 1


@dataclass(frozen=True)
class DesignSpace:
    """A validated design space: the values of every variable (one value when fixed).

    Attributes
    ----------
    levels : dict of str -> tuple
        Variable name -> its allowed values, in :data:`VARIABLES` order (only one of
        coil_inner_radius_m / coil_gap_m is present).
    varied : tuple of str
        Variables with more than one value, in that order.
    materials : dict of str -> Material
        Conductors available to ``material``.
    """

    levels: dict
    varied: tuple
    target: Target
    constraints: Constraints
    search: SearchOptions
    materials: dict
    map_variables: tuple
    source: str

    @property
    def names(self) -> tuple[str, ...]:
        """Variables in the id order (the last one varies fastest)."""
        return tuple(self.levels)

    @property
    def shape(self) -> tuple[int, ...]:
        """Number of values of each variable."""
        return tuple(len(v) for v in self.levels.values())

    @property
    def size(self) -> int:
        """Number of designs of the product space."""
        return int(math.prod(self.shape))

    def decode(self, ids: np.ndarray) -> np.ndarray:
        """Level indices (n, n_variables) of design ids (mixed radix, last variable fastest)."""
        return np.stack(np.unravel_index(np.asarray(ids, dtype=np.int64), self.shape), axis=1).astype(np.int64)

    def encode(self, levels: np.ndarray) -> np.ndarray:
        """Design ids of level indices (n, n_variables)."""
        lv = np.asarray(levels, dtype=np.int64)
        return np.ravel_multi_index(tuple(lv.T), self.shape).astype(np.int64)

    def fingerprint(self) -> str:
        """Hash of everything that determines the results (not chunking or the method)."""
        payload = {
            "levels": {k: list(v) for k, v in self.levels.items()},
            "target": self.target.__dict__,
            "constraints": {k: (None if math.isinf(v) else v) for k, v in self.constraints.__dict__.items()},
            "quadrature": self.search.quadrature,
            "stroke_positions": self.search.stroke_positions,
            "materials": {k: [m.resistivity_ohm_m, m.density_kg_per_m3] for k, m in self.materials.items()},
        }
        return hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()[:20]


def _check_value(source: str, section: str, key: str, kind: str, value: Any):
    """The device files' value check (same wording), raised as a SpaceError."""
    try:
        return check_value(source, section, key, kind, value)
    except DeviceError as exc:
        raise SpaceError(str(exc)) from None


def _fail(source: str, where: str, message: str) -> SpaceError:
    return SpaceError(f"{source}: {where}: {message}")


def _check(source: str, section: str, key: str, kind: str, value: Any, materials: Mapping[str, Material]):
    where = f"[{section}] {key}"
    if kind == "material":
        if not isinstance(value, str):
            raise _fail(source, where, f"expected a material name, got {value!r}")
        if value not in materials:
            raise _fail(source, where, f"unknown material {value!r}{did_you_mean(value, materials)}; known: "
                        f"{', '.join(materials)} (add others as [materials.NAME])")
        return value
    if kind == "offset_or_peak":
        if isinstance(value, str):
            if value != PEAK:
                raise _fail(source, where, f"expected a finite offset in metres or \"{PEAK}\", got {value!r}")
            return value
        kind = "offset"
    if kind == "fraction":
        v = _check_value(source, section, key, "finite", value)
        if not 0.0 <= v <= 1.0:
            raise _fail(source, where, f"expected a fraction between 0 and 1, got {v:g}")
        return v
    return _check_value(source, section, key, kind, value)


def _values(source: str, key: str, kind: str, spec: Any, materials) -> tuple:
    where = f"[space] {key}"
    if isinstance(spec, Mapping):
        extra = set(spec) - {"min", "max", "n"}
        missing = {"min", "max", "n"} - set(spec)
        if extra or missing:
            raise _fail(source, where, "expected {min = .., max = .., n = ..} or a list of values"
                        + (f"; missing {sorted(missing)}" if missing else "")
                        + (f"; unknown {sorted(extra)}" if extra else ""))
        if kind == "material":
            raise _fail(source, where, "expected a list of material names, not a range")
        n = spec["n"]
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise _fail(source, f"{where}.n", f"expected an integer >= 1, got {n!r}")
        lo = _check(source, "space", f"{key}.min", kind, spec["min"], materials)
        hi = _check(source, "space", f"{key}.max", kind, spec["max"], materials)
        if isinstance(lo, str) or isinstance(hi, str):
            raise _fail(source, where, "a range needs numbers; use a list for \"peak\"")
        if hi < lo or (n == 1 and hi != lo):
            raise _fail(source, where, f"expected min <= max (and min == max when n = 1), got {lo:g}, {hi:g}, n = {n}")
        vals = np.linspace(lo, hi, n)
        if kind == "count":
            ints = np.round(vals).astype(int)
            if np.any(np.abs(vals - ints) > 1e-9):
                raise _fail(source, where, f"expected integer steps: (max - min)/(n - 1) = {(hi - lo) / max(n - 1, 1):g} "
                            "is not an integer; use a list")
            return tuple(int(v) for v in ints)
        return tuple(float(v) for v in vals)
    if isinstance(spec, list):
        if not spec:
            raise _fail(source, where, "expected at least one value, got an empty list")
        vals = tuple(_check(source, "space", f"{key}[{i}]", kind, v, materials) for i, v in enumerate(spec))
        if len(set(vals)) != len(vals):
            raise _fail(source, where, f"expected distinct values, got {list(vals)!r}")
        return vals
    raise _fail(source, where, f"expected {{min = .., max = .., n = ..}} or a list of values, got {spec!r}")


def _count_space(source: str, space_in: Mapping) -> int:
    """Number of designs of ``[space]`` from the counts alone (``n`` of a range, length of a list)."""
    total = 1
    for key, spec in space_in.items():
        n = 1
        if isinstance(spec, Mapping) and "n" in spec:
            n = spec["n"]
            if isinstance(n, bool) or not isinstance(n, int) or n < 1:
                raise _fail(source, f"[space] {key}.n", f"expected an integer >= 1, got {n!r}")
            if n > MAX_LEVELS:
                raise _fail(source, f"[space] {key}.n", f"{n:.3g} values exceed the limit of {MAX_LEVELS} per "
                            f"variable; use fewer values (nsga2 searches a fine range without evaluating all of it)")
        elif isinstance(spec, list):
            n = max(len(spec), 1)
            if n > MAX_LEVELS:
                raise _fail(source, f"[space] {key}", f"{n} values exceed the limit of {MAX_LEVELS} per variable")
        total *= n
    if total > MAX_DESIGNS:
        raise SpaceError(f"{source}: [space]: {total:.3g} designs exceed the limit {MAX_DESIGNS:.0e}")
    return total


def _table(source: str, data: Mapping, name: str) -> Mapping:
    t = data.get(name, {})
    if not isinstance(t, Mapping):
        raise SpaceError(f"{source}: [{name}] must be a table of keys, got {type(t).__name__}")
    return t


def _unknown(source: str, section: str, table: Mapping, valid) -> None:
    for key in table:
        if key not in valid:
            raise _fail(source, f"[{section}] {key}",
                        f"unknown key{did_you_mean(key, valid)}; valid keys: {', '.join(valid)}")


def _int_option(source: str, key: str, value: Any, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise _fail(source, f"[search] {key}", f"expected an integer {lo}..{hi}, got {value!r}")
    return int(value)


def parse_space(data: Mapping[str, Any], source: str = "<dict>") -> DesignSpace:
    """Validate a parsed SPACE mapping into a :class:`DesignSpace` (SpaceError on bad input).

    Parameters
    ----------
    data : mapping
        Parsed TOML (sections as in the module docstring).
    source : str
        Label used in error messages (the file path).
    """
    # the argument checks of emfield.parse_device, deliberately the same words for the second TOML parser
    check_type("parse_space", "data", data, Mapping, "a mapping of sections (the parsed TOML; load_space(path) "
               "reads a file)")
    check_type("parse_space", "source", source, str, "a str (the file path or a label)")
    check_sections(source, data, _SECTIONS, SpaceError)
    materials = dict(BUILTIN_MATERIALS)
    for name, spec in _table(source, data, "materials").items():
        if not isinstance(spec, Mapping):
            raise SpaceError(f"{source}: [materials.{name}] must be a table of keys, got {type(spec).__name__}")
        _unknown(source, f"materials.{name}", spec, ("resistivity_ohm_m", "density_kg_per_m3"))
        vals = {}
        for key in ("resistivity_ohm_m", "density_kg_per_m3"):
            if key not in spec:
                raise _fail(source, f"[materials.{name}] {key}",
                            f"missing required key (expected {VALUE_KINDS['positive']})")
            vals[key] = _check_value(source, f"materials.{name}", key, "positive", spec[key])
        materials[name] = Material(name, **vals)

    fixed_in = _table(source, data, "fixed")
    space_in = _table(source, data, "space")
    _unknown(source, "fixed", fixed_in, VARIABLES)
    _unknown(source, "space", space_in, VARIABLES)
    for key in fixed_in:
        if key in space_in:
            raise _fail(source, f"[fixed] {key}", "also given in [space]; give each variable in one section")
    radial = [k for k in ("coil_inner_radius_m", "coil_gap_m") if k in fixed_in or k in space_in]
    if len(radial) == 2:
        raise _fail(source, "coil_gap_m", "give either coil_inner_radius_m or coil_gap_m, not both")
    skip = "coil_inner_radius_m" if radial == ["coil_gap_m"] else "coil_gap_m"
    _count_space(source, space_in)       # before any level is made: n = 1e9 is refused, not allocated
    defaults = _prototype_fixed()
    levels: dict[str, tuple] = {}
    for key, kind in VARIABLES.items():
        if key == skip:
            continue
        if key in space_in:
            levels[key] = _values(source, key, kind, space_in[key], materials)
        elif key in fixed_in:
            levels[key] = (_check(source, "fixed", key, kind, fixed_in[key], materials),)
        else:
            levels[key] = (defaults[key],)
    varied = tuple(k for k, v in levels.items() if len(v) > 1)
    _check_wire_fits(source, levels, "space" if "wire_radius_m" in space_in else "fixed")

    target_in = _table(source, data, "target")
    _unknown(source, "target", target_in, _TARGET)
    proto = paper_prototype().mechanics
    target_defaults = {
        "frequency_Hz": math.sqrt(proto.stiffness_N_per_m / proto.mass_kg) / (2.0 * math.pi),
        "amplitude_m": 100e-6,
        "mechanical_damping_N_s_per_m": proto.damping_N_s_per_m,
        "structure_mass_kg": proto.mass_kg - _magnet_mass(defaults),
    }
    target = Target(**{k: (_check(source, "target", k, kind, target_in[k], materials) if k in target_in
                           else target_defaults[k]) for k, kind in _TARGET.items()})

    cons_in = _table(source, data, "constraints")
    _unknown(source, "constraints", cons_in, _CONSTRAINTS)
    constraints = Constraints(**{k: _check(source, "constraints", k, _CONSTRAINTS[k], v, materials)
                                 for k, v in cons_in.items()})

    search_in = _table(source, data, "search")
    _unknown(source, "search", search_in, sorted(_SEARCH))
    opts: dict[str, Any] = {}
    for key, choices in (("method", METHODS), ("objective", OBJECTIVES)):
        if key in search_in:
            if search_in[key] not in choices:
                raise _fail(source, f"[search] {key}", f"expected one of {', '.join(choices)}, got {search_in[key]!r}")
            opts[key] = search_in[key]
    bounds = {"quadrature": (1, MAX_QUADRATURE), "stroke_positions": (2, 1001), "chunk_size": (1, 10 ** 7),
              "population": (4, 10 ** 5), "generations": (1, 10 ** 5), "seed": (0, 2 ** 32 - 1)}
    for key, (lo, hi) in bounds.items():
        if key in search_in:
            opts[key] = _int_option(source, key, search_in[key], lo, hi)
    search = SearchOptions(**opts)

    outputs_in = _table(source, data, "outputs")
    _unknown(source, "outputs", outputs_in, ("map_variables",))
    numeric_varied = [k for k in varied if k != "material"]
    if "map_variables" in outputs_in:
        mv = outputs_in["map_variables"]
        if not (isinstance(mv, list) and len(mv) == 2 and all(isinstance(x, str) for x in mv) and mv[0] != mv[1]):
            raise _fail(source, "[outputs] map_variables", f"expected two different variable names, got {mv!r}")
        for x in mv:
            if x not in levels:
                raise _fail(source, "[outputs] map_variables", f"unknown variable {x!r}{did_you_mean(x, levels)}")
        map_variables = tuple(mv)
    else:
        map_variables = tuple(numeric_varied[:2])

    space = DesignSpace(levels, varied, target, constraints, search, materials, map_variables, source)
    if space.size > MAX_DESIGNS:
        raise SpaceError(f"{source}: [space]: {space.size:.3g} designs exceed the limit {MAX_DESIGNS:.0e}")
    return space


def _check_wire_fits(source: str, levels: Mapping[str, tuple], section: str) -> None:
    """A wire radius no design's bore can hold is refused up front, as a device file's is (with its
    unit-slip hint): ``wire_radius_m = 40e-3`` is 40 µm written as mm, not a 90 kg "best" design."""
    if "coil_inner_radius_m" in levels:
        bore = max(levels["coil_inner_radius_m"])
    else:
        bore = 0.5 * max(levels["magnet_diameter_m"]) + max(levels["coil_gap_m"])
    for i, a in enumerate(levels["wire_radius_m"]):
        try:
            Coil(inner_radius_m=bore, wire_radius_m=a, turns=1, layers=1)
        except DeviceError as exc:
            detail = str(exc).split("wire_radius_m: ", 1)[-1].replace(
                f"(inner_radius_m = {bore:g} m)", f"(the largest bore of the space, {bore:g} m)")
            key = f"wire_radius_m[{i}]" if section == "space" else "wire_radius_m"
            raise _fail(source, f"[{section}] {key}", detail) from None


def _magnet_mass(values: Mapping[str, Any]) -> float:
    r = 0.5 * values["magnet_diameter_m"]
    return values["magnet_density_kg_per_m3"] * math.pi * r * r * values["magnet_height_m"]


def load_space(path: str | Path | None = None) -> DesignSpace:
    """Read and validate a SPACE file; None gives the bundled default space around the paper prototype.

    Parameters
    ----------
    path : str, Path or None
        SPACE.toml; None = ``fwnav/design/data/default_space.toml``.
    """
    if path is None:
        res = resources.files("fwnav.design").joinpath("data", DEFAULT_SPACE_RESOURCE)
        return _parse_text(res.read_text(encoding="utf-8"), f"<built-in {DEFAULT_SPACE_RESOURCE}>")
    p = Path(path)
    return _parse_text(read_toml_text(p, "SPACE file", SpaceError), str(p))


def default_space() -> DesignSpace:
    """The bundled default space (about 20 000 designs around the paper prototype)."""
    return load_space(None)


def _parse_text(text: str, source: str) -> DesignSpace:
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SpaceError(f"{source}: TOML syntax error: {exc}") from exc
    return parse_space(data, source)
