"""Validated API + its TOML edge: the device description (magnet, coil, mechanics).

A device file has up to three sections, all in SI units (the unit is in every key name)::

    [magnet]    diameter_m, height_m, polarization_T
    [coil]      inner_radius_m, wire_radius_m, turns, layers,
                resistance_ohm (optional: else from wire length and resistivity),
                insulation_m (optional, 0), resistivity_ohm_m (optional, 1.68e-8 = copper),
                inductance_H (optional override of the computed inductance, used by the resonator)
    [mechanics] mass_kg, stiffness_N_per_m, damping_N_s_per_m,
                cubic_stiffness_N_per_m3 (optional, 0), rest_offset_m (optional, 0)

Any section may be absent; :meth:`Device.require` names what a use needs. Every bad input raises
:class:`~emfield.errors.DeviceError` with one message naming file, key and expectation.

Winding convention: ``turns`` in ``layers`` layers (turns/layers per layer, must divide); the turn
pitch is one insulated wire diameter ``2*(wire_radius_m + insulation_m)`` axially and radially; the
first layer's turn centres sit at radius ``inner_radius_m + wire_radius_m + insulation_m``; the winding
is centred on the coil centre. ``rest_offset_m`` is the magnet centre minus the coil centre at rest.
"""

from __future__ import annotations

import dataclasses
import difflib
import json
import math
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any, Mapping

from emfield.errors import DeviceError, check_type, regular_file_stat
from emfield.winding import (first_turn_radius_m, winding_height_m, winding_outer_radius_m,
                             winding_pitch_m)

__all__ = [
    "Magnet",
    "Coil",
    "Mechanics",
    "Device",
    "load_device",
    "parse_device",
    "paper_prototype",
    "COPPER_RESISTIVITY_OHM_M",
    "MAX_LENGTH_M",
    "VALUE_KINDS",
    "check_value",
    "check_sections",
    "did_you_mean",
]

COPPER_RESISTIVITY_OHM_M = 1.68e-8
# Every length of this device class (mm-scale magnet and coil) is far below 10 cm; a value above
# it is almost surely millimetres written as metres (e.g. ``diameter_m = 1.5``).
MAX_LENGTH_M = 0.1
# No permanent magnet exceeds ~1.5 T; above this bound the number is not a polarization in tesla.
MAX_POLARIZATION_T = 2.5
PAPER_PROTOTYPE_RESOURCE = "paper_prototype.toml"
# Mechanical resonators of this device class (and the MEMS ones of the measured data) lie far inside
# this band; outside it mass and stiffness cannot both be in kg and N/m (and the step counts of a
# simulation would overflow).
NATURAL_FREQUENCY_RANGE_HZ = (1e-3, 1e8)
# Only to tell which key of an implausible natural frequency is the slip (never a bound of its own):
# moving masses of this class (magnet to MEMS proof mass) and their suspension stiffnesses.
MASS_TYPICAL_KG = (1e-12, 1e-1)
STIFFNESS_TYPICAL_N_PER_M = (1e-3, 1e6)
# A device or SPACE file is a few kB; far above, it is another file given by mistake.
MAX_TOML_FILE_BYTES = 1 << 20
# Wire and varnish are specified in µm: a slip is suggested in the unit that lands in this range.
WIRE_RADIUS_PLAUSIBLE_M = (1e-6, 1e-3)
_MICROMETRE_KEYS = ("wire_radius_m", "insulation_m")
# The moving mass of this device class (a mm-scale magnet on a flexure, every length below
# MAX_LENGTH_M) is milligrams to grams; above 1 kg it is almost surely milligrams written as kg.
MAX_MASS_KG = 1.0

# Value kinds: "length" (> 0, finite, <= MAX_LENGTH_M), "length0" (>= 0, same bound),
# "offset" (finite, |x| <= MAX_LENGTH_M), "mass" (> 0 finite, <= MAX_MASS_KG), "positive" (> 0 finite),
# "finite", "count" (int >= 1), "tesla" (0 < x <= MAX_POLARIZATION_T).
_REQUIRED = object()
_SPEC: dict[str, dict[str, tuple[str, Any]]] = {
    "magnet": {
        "diameter_m": ("length", _REQUIRED),
        "height_m": ("length", _REQUIRED),
        "polarization_T": ("tesla", _REQUIRED),
    },
    "coil": {
        "inner_radius_m": ("length", _REQUIRED),
        "wire_radius_m": ("length", _REQUIRED),
        "turns": ("count", _REQUIRED),
        "layers": ("count", _REQUIRED),
        "resistance_ohm": ("positive", None),
        "insulation_m": ("length0", 0.0),
        "resistivity_ohm_m": ("positive", COPPER_RESISTIVITY_OHM_M),
        "inductance_H": ("positive", None),
    },
    "mechanics": {
        "mass_kg": ("mass", _REQUIRED),
        "stiffness_N_per_m": ("positive", _REQUIRED),
        "damping_N_s_per_m": ("positive", _REQUIRED),
        # Negative allowed: a softening spring is a legitimate model.
        "cubic_stiffness_N_per_m3": ("finite", 0.0),
        "rest_offset_m": ("offset", 0.0),
    },
}

# The checks of one TOML value, shared by the device files and the design spaces (fwnav.design.space):
# kind -> what is expected, in the words of the error message.
VALUE_KINDS = {
    "length": f"a length in metres, > 0 and <= {MAX_LENGTH_M} m",
    "length0": f"a length in metres, >= 0 and <= {MAX_LENGTH_M} m",
    "offset": f"a finite offset in metres with |value| <= {MAX_LENGTH_M} m",
    "mass": f"a mass in kilograms, > 0 and <= {MAX_MASS_KG:g} kg",
    "positive": "a finite number > 0",
    "finite": "a finite number",
    "count": "an integer >= 1",
    "tesla": f"a polarization in tesla, > 0 and <= {MAX_POLARIZATION_T} T",
}


def _fail(source: str, section: str, key: str | None, message: str) -> DeviceError:
    where = f"[{section}]" + (f" {key}" if key else "")
    return DeviceError(f"{source}: {where}: {message}")


def check_value(source: str, section: str, key: str, kind: str, value: Any) -> float | int:
    """Type and range check of one TOML value of kind ``kind`` (a key of :data:`VALUE_KINDS`).

    Returns it as float (or int for counts); raises :class:`~emfield.errors.DeviceError` naming
    ``source``, ``[section] key``, what was expected and, for a length or mass off by a unit prefix,
    the likely slip.
    """
    expect = VALUE_KINDS[kind]
    if kind == "count":
        if isinstance(value, bool) or not isinstance(value, int):
            raise _fail(source, section, key, f"expected {expect}, got {value!r} ({type(value).__name__})")
        if value < 1:
            raise _fail(source, section, key, f"expected {expect}, got {value}")
        return int(value)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _fail(source, section, key, f"expected {expect}, got {value!r} ({type(value).__name__})")
    x = float(value)
    if not math.isfinite(x):
        raise _fail(source, section, key, f"expected {expect}, got non-finite {value!r}")
    if kind in ("length", "length0", "offset") and abs(x) > MAX_LENGTH_M:
        raise _fail(source, section, key, f"expected {expect}, got {x:g} m: {_unit_slip_hint(key, x)}")
    if kind == "mass" and x > MAX_MASS_KG:
        raise _fail(source, section, key, f"expected {expect}, got {x:g} kg{_mass_slip_hint(x)}")
    if kind in ("length", "positive", "mass") and x <= 0.0:
        raise _fail(source, section, key, f"expected {expect}, got {x:g}")
    if kind == "length0" and x < 0.0:
        raise _fail(source, section, key, f"expected {expect}, got {x:g}")
    if kind == "tesla" and not (0.0 < x <= MAX_POLARIZATION_T):
        raise _fail(source, section, key, f"expected {expect}, got {x:g}")
    return x


def _unit_slip_hint(key: str, x: float) -> str:
    """The likely unit slip behind an implausible length: wire sizes are µm, other lengths mm
    (``key`` may name a list element or range end of a SPACE file: ``wire_radius_m[0]``, ``.min``)."""
    if key.split("[")[0].split(".")[0] in _MICROMETRE_KEYS:
        for exponent, unit in ((-3, "millimetres"), (-6, "micrometres")):
            if WIRE_RADIUS_PLAUSIBLE_M[0] <= abs(x) * 10.0 ** exponent <= WIRE_RADIUS_PLAUSIBLE_M[1]:
                return (f"this looks like {unit} written as metres (did you mean {x:g}e{exponent}, "
                        f"{abs(x) * 10.0 ** (exponent + 6):g} µm?)")
    return f"this looks like millimetres written as metres (did you mean {x:g}e-3?)"


def _mass_slip_hint(x: float) -> str:
    """The likely slip behind an implausible mass (the lengths' hint, in mg); none when mg cannot fit either."""
    if x * 1e-6 > MAX_MASS_KG:
        return ""
    return f": this looks like milligrams written as kilograms (did you mean {x:g}e-6, {x:g} mg?)"


def _check_section(source: str, section: str, obj: Any) -> None:
    """Validate the fields of a section dataclass (shared by the TOML parser and direct construction)."""
    for key, (kind, default) in _SPEC[section].items():
        value = getattr(obj, key)
        if value is None and default is None:
            continue
        checked = check_value(source, section, key, kind, value)
        object.__setattr__(obj, key, checked)


@dataclass(frozen=True)
class Magnet:
    """Axially magnetized (+z) cylindrical permanent magnet.

    Parameters
    ----------
    diameter_m : float
        Magnet diameter, m.
    height_m : float
        Magnet height along the axis, m.
    polarization_T : float
        Magnetic polarization J = mu0*M along +z, T.
    """

    diameter_m: float
    height_m: float
    polarization_T: float

    def __post_init__(self) -> None:
        _check_section("Magnet(...)", "magnet", self)

    @property
    def radius_m(self) -> float:
        """Magnet radius, m."""
        return 0.5 * self.diameter_m


@dataclass(frozen=True)
class Coil:
    """Cylindrical coil of round wire, coaxial with the magnet.

    Parameters
    ----------
    inner_radius_m : float
        Inner radius of the winding (radius of the bore), m.
    wire_radius_m : float
        Radius of the bare copper wire, m.
    turns : int
        Total number of turns.
    layers : int
        Number of radial layers; must divide ``turns``.
    resistance_ohm : float or None
        Measured/declared resistance, ohm; None = computed from the wire length.
    insulation_m : float
        Insulation (varnish) thickness, m; adds ``2*insulation_m`` to the turn pitch.
    resistivity_ohm_m : float
        Wire resistivity, ohm·m (copper 1.68e-8).
    inductance_H : float or None
        Override of the computed coil inductance, H.
    """

    inner_radius_m: float
    wire_radius_m: float
    turns: int
    layers: int
    resistance_ohm: float | None = None
    insulation_m: float = 0.0
    resistivity_ohm_m: float = COPPER_RESISTIVITY_OHM_M
    inductance_H: float | None = None

    def __post_init__(self) -> None:
        _check_section("Coil(...)", "coil", self)
        _check_winding("Coil(...)", self.turns, self.layers)
        _check_coil_extent("Coil(...)", self)

    @property
    def turns_per_layer(self) -> int:
        """Turns in each layer."""
        return self.turns // self.layers

    @property
    def pitch_m(self) -> float:
        """Axial and radial turn pitch (one insulated wire diameter), m."""
        return winding_pitch_m(self.wire_radius_m, self.insulation_m)

    @property
    def height_m(self) -> float:
        """Axial extent of the winding (turns per layer times pitch), m."""
        return winding_height_m(self.turns_per_layer, self.pitch_m)

    @property
    def first_turn_radius_m(self) -> float:
        """Radius of the turn centres of the innermost layer, m."""
        return first_turn_radius_m(self.inner_radius_m, self.wire_radius_m, self.insulation_m)

    @property
    def outer_radius_m(self) -> float:
        """Outer radius of the winding, m."""
        return winding_outer_radius_m(self.inner_radius_m, self.layers, self.pitch_m)


def _check_winding(source: str, turns: int, layers: int) -> None:
    if turns % layers != 0:
        raise _fail(
            source, "coil", "layers",
            f"expected a divisor of turns = {turns} (turns per layer = turns/layers), got {layers}",
        )


def _check_coil_extent(source: str, coil: Coil) -> None:
    """Cross-key checks of a winding: the wire fits the bore, and the winding is mm-scale, not metres."""
    a, bore = coil.wire_radius_m, coil.inner_radius_m
    if a >= bore:
        raise _fail(
            source, "coil", "wire_radius_m",
            f"expected a wire radius smaller than the bore radius (inner_radius_m = {bore:g} m), got {a:g} m: "
            + _unit_slip_hint("wire_radius_m", a),
        )
    for what, value, keys in (("height", coil.height_m, "turns/layers x 2*(wire_radius_m + insulation_m)"),
                              ("outer radius", coil.outer_radius_m,
                               "inner_radius_m + layers x 2*(wire_radius_m + insulation_m)")):
        if not value <= MAX_LENGTH_M:
            raise _fail(
                source, "coil", "turns",
                f"the winding's {what} {keys} = {value:.3g} m exceeds {MAX_LENGTH_M} m: expected a mm-scale coil "
                f"(turns = {coil.turns}, layers = {coil.layers}, wire_radius_m = {a:g})",
            )


@dataclass(frozen=True)
class Mechanics:
    """Lumped mechanical resonator (magnet + tergum + links): m z'' + R z' + k z + k_nl z^3 = F.

    Parameters
    ----------
    mass_kg : float
        Equivalent moving mass m_eq, kg.
    stiffness_N_per_m : float
        Linear stiffness k_eq, N/m.
    damping_N_s_per_m : float
        Viscous damping R_eq, N·s/m.
    cubic_stiffness_N_per_m3 : float
        Duffing stiffness k_nl, N/m^3 (0 = linear; negative = softening).
    rest_offset_m : float
        Magnet centre minus coil centre at rest, m (table coordinate s at z = 0).
    """

    mass_kg: float
    stiffness_N_per_m: float
    damping_N_s_per_m: float
    cubic_stiffness_N_per_m3: float = 0.0
    rest_offset_m: float = 0.0

    def __post_init__(self) -> None:
        _check_section("Mechanics(...)", "mechanics", self)
        _check_natural_frequency("Mechanics(...)", self)


def _check_natural_frequency(source: str, mech: Mechanics) -> None:
    """Mass and stiffness together: a resonance outside NATURAL_FREQUENCY_RANGE_HZ is a slip, not a device.
    The key blamed is the one outside its typical range (both keys when neither or both are)."""
    m, k = mech.mass_kg, mech.stiffness_N_per_m
    f = math.sqrt(k) / math.sqrt(m) / (2.0 * math.pi)  # no overflow
    lo, hi = NATURAL_FREQUENCY_RANGE_HZ
    if lo <= f <= hi:
        return
    odd_m = not MASS_TYPICAL_KG[0] <= m <= MASS_TYPICAL_KG[1]
    odd_k = not STIFFNESS_TYPICAL_N_PER_M[0] <= k <= STIFFNESS_TYPICAL_N_PER_M[1]
    if odd_m != odd_k:
        key, other, value, typical, unit = (("mass_kg", f"stiffness_N_per_m = {k:g}", m, MASS_TYPICAL_KG, "kg")
                                            if odd_m else ("stiffness_N_per_m", f"mass_kg = {m:g}", k,
                                                           STIFFNESS_TYPICAL_N_PER_M, "N/m"))
        raise _fail(
            source, "mechanics", key,
            f"got {value:g} {unit}, outside the typical {typical[0]:g} .. {typical[1]:g} {unit}: with {other} "
            f"the natural frequency sqrt(k/m)/(2 pi) is {f:.3g} Hz, outside {lo:g} .. {hi:g} Hz (a unit slip?)",
        )
    raise _fail(
        source, "mechanics", "mass_kg, stiffness_N_per_m",
        f"mass_kg = {m:g} and stiffness_N_per_m = {k:g} give the natural frequency sqrt(k/m)/(2 pi) "
        f"{f:.3g} Hz, outside {lo:g} .. {hi:g} Hz: expected a mass in kg and a stiffness in N/m",
    )


_SECTION_TYPES = {"magnet": Magnet, "coil": Coil, "mechanics": Mechanics}


@dataclass(frozen=True)
class Device:
    """A magnet/coil/mechanics device; any section may be None when absent.

    Parameters
    ----------
    magnet, coil, mechanics : Magnet, Coil, Mechanics or None
        The sections. The magnet may also be a Magpylib ``Cylinder`` or a ``Collection`` of coaxial
        cylinders, turned into its Magnet by :func:`emfield.field.magnet_from_magpylib`.
    source : str
        Where the description came from (file path or label), used in error messages.
    """

    magnet: Magnet | None = None
    coil: Coil | None = None
    mechanics: Mechanics | None = None
    source: str = "<device>"

    def __post_init__(self) -> None:
        if self.magnet is not None and type(self.magnet).__module__.startswith("magpylib"):
            from emfield.field import magnet_from_magpylib  # lazy: field imports this module

            object.__setattr__(self, "magnet", magnet_from_magpylib(self.magnet))
        for name, cls in _SECTION_TYPES.items():
            value = getattr(self, name)
            if value is not None:
                check_type("Device(...)", name, value, cls, f"an emfield.{cls.__name__} or None")
        check_type("Device(...)", "source", self.source, str, "a str (the file path or a label)")
        if self.magnet is not None and self.coil is not None:
            if not self.coil.inner_radius_m > self.magnet.radius_m:
                raise _fail(
                    self.source, "coil", "inner_radius_m",
                    f"expected larger than the magnet radius {self.magnet.radius_m:g} m "
                    f"(diameter_m/2) so the magnet fits in the bore, got {self.coil.inner_radius_m:g} m",
                )

    def require(self, *sections: str) -> Device:
        """Raise DeviceError naming the sections this use needs but the device lacks; return self."""
        unknown = [s for s in sections if s not in _SECTION_TYPES]
        if unknown:
            raise ValueError(f"unknown device section name(s) {unknown}; valid: {sorted(_SECTION_TYPES)}")
        missing = [s for s in sections if getattr(self, s) is None]
        if missing:
            names = ", ".join(f"[{s}]" for s in missing)
            raise DeviceError(f"{self.source}: this use needs section(s) {names}, which the device does not have")
        return self

    def geometry_dict(self) -> dict[str, Any]:
        """The field-relevant geometry (magnet + coil winding), plain floats/ints; needs both sections."""
        self.require("magnet", "coil")
        m, c = self.magnet, self.coil
        return {
            "magnet": {
                "diameter_m": m.diameter_m,
                "height_m": m.height_m,
                "polarization_T": m.polarization_T,
            },
            "coil": {
                "inner_radius_m": c.inner_radius_m,
                "wire_radius_m": c.wire_radius_m,
                "insulation_m": c.insulation_m,
                "turns": c.turns,
                "layers": c.layers,
            },
        }

    def geometry_json(self) -> str:
        """Canonical JSON of :meth:`geometry_dict` (sorted keys, repr-exact floats): the cache identity."""
        return json.dumps(self.geometry_dict(), sort_keys=True, separators=(",", ":"))

    def to_dict(self) -> dict[str, Any]:
        """All present sections as plain dicts (optional None values omitted), TOML-ready."""
        out: dict[str, Any] = {}
        for name in _SECTION_TYPES:
            sec = getattr(self, name)
            if sec is not None:
                out[name] = {k: v for k, v in dataclasses.asdict(sec).items() if v is not None}
        return out


def parse_device(data: Mapping[str, Any], source: str = "<dict>") -> Device:
    """Validate a parsed TOML mapping into a :class:`Device`.

    Parameters
    ----------
    data : mapping
        ``{"magnet": {...}, "coil": {...}, "mechanics": {...}}``, any section optional.
    source : str
        Label used in error messages (the file path).
    """
    check_type("parse_device", "data", data, Mapping, "a mapping of sections (the parsed TOML; "
               "load_device(path) reads a file)")
    check_type("parse_device", "source", source, str, "a str (the file path or a label)")
    check_sections(source, data, _SPEC, DeviceError)
    sections: dict[str, Any] = {}
    for name, spec in _SPEC.items():
        if name not in data:
            continue
        table = data[name]
        if not isinstance(table, Mapping):
            raise DeviceError(f"{source}: [{name}] must be a table of keys, got {type(table).__name__}")
        for key in table:
            if key not in spec:
                raise _fail(source, name, key, f"unknown key{did_you_mean(key, spec)}; valid keys: {', '.join(spec)}")
        kwargs = {}
        for key, (kind, default) in spec.items():
            if key in table:
                kwargs[key] = check_value(source, name, key, kind, table[key])
            elif default is _REQUIRED:
                raise _fail(source, name, key, f"missing required key (expected {VALUE_KINDS[kind]})")
        if name == "coil":
            # Cross-key checks here so the message names the file, not "Coil(...)".
            _check_winding(source, kwargs["turns"], kwargs["layers"])
            try:
                sections[name] = Coil(**kwargs)
            except DeviceError as exc:
                raise DeviceError(str(exc).replace("Coil(...)", source, 1)) from None
            continue
        try:
            sections[name] = _SECTION_TYPES[name](**kwargs)
        except DeviceError as exc:     # cross-key checks: the message names the file, not "Mechanics(...)"
            label = f"{_SECTION_TYPES[name].__name__}(...)"
            raise DeviceError(str(exc).replace(label, source, 1)) from None
    return Device(source=source, **sections)


def require_device(where: str, device, *sections: str) -> Device:
    """``device`` when it is a :class:`Device` with ``sections``: the one check of a device argument
    (ArgumentTypeError naming ``where`` for anything else, DeviceError for a missing section)."""
    check_type(where, "device", device, Device, "an emfield.Device (load_device(path) reads a device file)")
    return device.require(*sections)


def check_sections(source: str, data, valid, error: type[Exception]) -> None:
    """Raise ``error`` naming the first section of ``data`` that is not in ``valid``, with the nearest
    valid name (TOML files of devices and of design spaces)."""
    for name in data:
        if name not in valid:
            raise error(f"{source}: unknown section [{name}]{did_you_mean(name, valid)}; valid sections: "
                        + ", ".join(f"[{s}]" for s in valid))


def did_you_mean(word: str, valid) -> str:
    """`` (did you mean 'x'?)`` with the nearest name of ``valid``, or "" when none is close."""
    close = difflib.get_close_matches(word, list(valid), n=1, cutoff=0.5)
    return f" (did you mean '{close[0]}'?)" if close else ""


def load_device(path: str | Path | None = None) -> Device:
    """Read and validate a device TOML file; None gives the built-in paper prototype.

    Parameters
    ----------
    path : str, Path or None
        Device file; None = ``emfield/data/paper_prototype.toml``.

    Raises
    ------
    DeviceError
        Missing file, TOML syntax error (with line), unknown key, wrong type or bad value.
    """
    if path is None:
        res = resources.files("emfield").joinpath("data", PAPER_PROTOTYPE_RESOURCE)
        return _parse_text(res.read_text(encoding="utf-8"), f"<built-in {PAPER_PROTOTYPE_RESOURCE}>")
    p = Path(path)
    return _parse_text(read_toml_text(p, "device file", DeviceError), str(p))


def read_toml_text(path: Path, what: str, error: type[Exception]) -> str:
    """The text of a small TOML input file (device, design space), or ``error`` naming it: only a
    regular file of at most MAX_TOML_FILE_BYTES is read (``/dev/zero`` or a pipe never is)."""
    st = regular_file_stat(path, what, error)
    if st.st_size > MAX_TOML_FILE_BYTES:
        raise error(f"{path}: {st.st_size} bytes; a {what} has at most {MAX_TOML_FILE_BYTES} (is it the right file?)")
    try:
        with open(path, "rb") as fh:
            data = fh.read(MAX_TOML_FILE_BYTES + 1)
        if len(data) > MAX_TOML_FILE_BYTES:
            raise error(f"{path}: a {what} has at most {MAX_TOML_FILE_BYTES} bytes (is it the right file?)")
        return data.decode("utf-8-sig")  # a BOM (Windows editors) is not TOML syntax
    except (OSError, UnicodeDecodeError) as exc:
        raise error(f"{path}: cannot read {what}: {exc}") from exc


def _parse_text(text: str, source: str) -> Device:
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:  # its message carries "(at line L, column C)"
        raise DeviceError(f"{source}: TOML syntax error: {exc}") from exc
    return parse_device(data, source)


def paper_prototype() -> Device:
    """The paper's prototype (Bontemps et al., Table 1/Table 2 used values), built in."""
    return load_device(None)
