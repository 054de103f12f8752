"""Validated API: the lumped actuator + resonator model and its packed parameter array.

:class:`Model` is a frozen dataclass in SI units. :meth:`Model.from_device` builds it from an
:class:`emfield.Device` (mechanics, coil resistance and inductance) and a :class:`emfield.KemTable`
(k_em(s)); :meth:`Model.pack` returns the float64 array ``p`` laid out as documented in
:mod:`resonator.layout` (and docs/architecture.md) that every numba kernel reads.

Equation of motion (z = magnet displacement from rest, s = rest_offset_m + z)::

    m z'' + R z' + k z + k_nl z^3 + k2 z^2 + c2 z'|z'| + Fc tanh(z'/v_s) = k_em(s) i

with ``k_em(s)`` from the table (``coupling='table'``) or fixed at ``kem_rest_N_per_A``
(``coupling='constant'``, the paper's linear actuator).
"""

from __future__ import annotations

import dataclasses
import difflib
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from emfield.device import require_device
from emfield.errors import InputError
from resonator import force_kernels
from resonator import layout

__all__ = ["Model", "COUPLINGS", "DEFAULT_COULOMB_SMOOTHING_M_PER_S"]

COUPLINGS = ("table", "constant")
# Friction smoothing speed: 1e-4 m/s is ~1e-3 of the paper's peak speed (~0.1 m/s at resonance), so
# tanh(v/v_s) equals sign(v) except during ~0.1 % of each cycle around the velocity reversals.
DEFAULT_COULOMB_SMOOTHING_M_PER_S = 1e-4

# (field, constraint) for validation: "positive" > 0, "nonneg" >= 0, "finite".
_CONSTRAINTS = {
    "mass_kg": "positive",
    "stiffness_N_per_m": "positive",
    "damping_N_s_per_m": "nonneg",
    "cubic_stiffness_N_per_m3": "finite",
    "quadratic_stiffness_N_per_m2": "finite",
    "quadratic_damping_N_s2_per_m2": "nonneg",
    "coulomb_force_N": "nonneg",
    "coulomb_smoothing_m_per_s": "positive",
    "kem_rest_N_per_A": "finite",
    "rest_offset_m": "finite",
    "resistance_ohm": "nonneg",
    "inductance_H": "nonneg",
}


@dataclass(frozen=True)
class Model:
    """Actuator (coil R_b, L, gyrator k_em) + mechanical resonator (m, R_eq, k, extra terms).

    Parameters
    ----------
    mass_kg : float
        Equivalent moving mass m_eq, kg (> 0).
    stiffness_N_per_m : float
        Linear stiffness k_eq, N/m (> 0).
    damping_N_s_per_m : float
        Viscous damping R_eq, N·s/m (>= 0).
    cubic_stiffness_N_per_m3 : float
        Duffing term k_nl·z^3, N/m^3 (negative = softening).
    quadratic_stiffness_N_per_m2 : float
        Asymmetric stiffness term k2·z^2, N/m^2.
    quadratic_damping_N_s2_per_m2 : float
        Quadratic (drag-like) damping c2·z'·|z'|, N·s^2/m^2 (>= 0).
    coulomb_force_N : float
        Coulomb friction force Fc (>= 0), N, applied as Fc·tanh(z'/v_s).
    coulomb_smoothing_m_per_s : float
        Smoothing speed v_s of the friction, m/s (> 0).
    coupling : {'table', 'constant'}
        k_em from the table at rest_offset_m + z, or fixed at kem_rest_N_per_A.
    kem_rest_N_per_A : float
        k_em at the rest position, N/A (the constant gain; 1 turns the drive into a force in N).
    rest_offset_m : float
        Table coordinate s at rest (magnet centre minus coil centre), m.
    resistance_ohm : float
        Coil resistance R_b, ohm (>= 0; > 0 for voltage drive).
    inductance_H : float
        Coil self inductance L, H (>= 0).
    table : emfield.KemTable or None
        k_em(s) table; required for coupling='table'.
    """

    mass_kg: float
    stiffness_N_per_m: float
    damping_N_s_per_m: float
    cubic_stiffness_N_per_m3: float = 0.0
    quadratic_stiffness_N_per_m2: float = 0.0
    quadratic_damping_N_s2_per_m2: float = 0.0
    coulomb_force_N: float = 0.0
    coulomb_smoothing_m_per_s: float = DEFAULT_COULOMB_SMOOTHING_M_PER_S
    coupling: str = "constant"
    kem_rest_N_per_A: float = 1.0
    rest_offset_m: float = 0.0
    resistance_ohm: float = 0.0
    inductance_H: float = 0.0
    table: Any = field(default=None, repr=False, compare=False)

    def __post_init__(self) -> None:
        for name, kind in _CONSTRAINTS.items():
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
                raise InputError(f"Model.{name}: expected a number, got {value!r}")
            x = float(value)
            if not math.isfinite(x):
                raise InputError(f"Model.{name}: expected a finite number, got {value!r}")
            if kind == "positive" and x <= 0.0:
                raise InputError(f"Model.{name}: expected a number > 0, got {x:g}")
            if kind == "nonneg" and x < 0.0:
                raise InputError(f"Model.{name}: expected a number >= 0, got {x:g}")
            object.__setattr__(self, name, x)
        if self.coupling not in COUPLINGS:
            raise InputError(f"Model.coupling: expected one of {COUPLINGS}, got {self.coupling!r}")
        if self.coupling == "table":
            if self.table is None:
                raise InputError("Model.coupling='table' needs a k_em table (Model.table is None); "
                                 "pass table=... or use coupling='constant'")
            zmin, zmax = self.table_z_range_m
            if not (zmin <= 0.0 <= zmax):
                s0 = float(self.table.z_m[0])
                s1 = float(self.table.z_m[-1])
                raise InputError(f"Model.rest_offset_m = {self.rest_offset_m:g} m lies outside the k_em "
                                 f"table range [{s0:g}, {s1:g}] m")

    # --- construction -----------------------------------------------------------------------
    @classmethod
    def from_device(cls, device, table=None, coupling: str = "table", **overrides) -> "Model":
        """Model of a device: mechanics, coil resistance/inductance and k_em from the table.

        Parameters
        ----------
        device : emfield.Device
            Needs [mechanics]; [magnet] and [coil] too unless every coil quantity is overridden.
        table : emfield.KemTable or None
            k_em(s) table; None = :func:`emfield.get_table` (from the cache or built once).
        coupling : {'table', 'constant'}
            k_em(rest_offset_m + z) from the table, or constant k_em at rest.
        **overrides
            Any :class:`Model` field (e.g. ``cubic_stiffness_N_per_m3=126e6``, ``kem_rest_N_per_A``).
        """
        unknown = [k for k in overrides if k not in _field_names()]
        if unknown:
            raise InputError(_unknown_message("Model.from_device", unknown[0]))
        if coupling not in COUPLINGS:
            raise InputError(f"Model.from_device: coupling expected one of {COUPLINGS}, got {coupling!r}")
        require_device("Model.from_device", device, "mechanics")
        mech = device.mechanics
        values: dict[str, Any] = {
            "mass_kg": mech.mass_kg,
            "stiffness_N_per_m": mech.stiffness_N_per_m,
            "damping_N_s_per_m": mech.damping_N_s_per_m,
            "cubic_stiffness_N_per_m3": mech.cubic_stiffness_N_per_m3,
            "rest_offset_m": mech.rest_offset_m,
            "coupling": coupling,
        }
        needs_kem = coupling == "table" or "kem_rest_N_per_A" not in overrides
        if needs_kem and table is None:
            from emfield import get_table

            device.require("magnet", "coil")
            table = get_table(device)
        if table is not None:
            values["table"] = table
        rest = float(overrides.get("rest_offset_m", values["rest_offset_m"]))
        if "kem_rest_N_per_A" not in overrides:
            values["kem_rest_N_per_A"] = _table_value(table, rest, device.source)
        if "resistance_ohm" not in overrides:
            values["resistance_ohm"] = _coil_resistance(device)
        if "inductance_H" not in overrides:
            values["inductance_H"] = _coil_inductance(device)
        values.update(overrides)
        return cls(**values)

    def replace(self, **changes) -> "Model":
        """A copy with some fields changed (validated again); unknown names raise InputError."""
        for key in changes:
            if key not in _field_names():
                raise InputError(_unknown_message("Model.replace", key))
        return dataclasses.replace(self, **changes)

    # --- derived quantities -----------------------------------------------------------------
    @property
    def natural_frequency_Hz(self) -> float:
        """Undamped linear natural frequency sqrt(k/m)/(2π), Hz."""
        return math.sqrt(self.stiffness_N_per_m / self.mass_kg) / (2.0 * math.pi)

    @property
    def quality_factor(self) -> float:
        """Linear quality factor sqrt(k m)/R_eq (inf without viscous damping)."""
        if self.damping_N_s_per_m == 0.0:
            return math.inf
        return math.sqrt(self.stiffness_N_per_m * self.mass_kg) / self.damping_N_s_per_m

    @property
    def table_z_range_m(self) -> tuple[float, float]:
        """Range of the displacement z covered by the k_em table, m ((-inf, inf) without table use)."""
        if self.coupling != "table" or self.table is None:
            return (-math.inf, math.inf)
        z = np.asarray(self.table.z_m, dtype=float)
        return (float(z[0]) - self.rest_offset_m, float(z[-1]) - self.rest_offset_m)

    def kem_at(self, z_m) -> np.ndarray:
        """k_em seen by the magnet at displacement z (array), N/A, as the kernels compute it."""
        p = self.pack()
        z = np.atleast_1d(np.asarray(z_m, dtype=float))
        return np.array([force_kernels.gain(float(x), p) for x in z]).reshape(np.shape(z_m))

    def escape_displacement_m(self) -> float:
        """Smallest |z| where the static restoring force k z + k2 z² + k_nl z³ first vanishes, m.

        Beyond it a softening spring pushes outward (the motion escapes); inf for a hardening
        or linear spring. Used to stop diverging simulations with a clear error.
        """
        k, k2, knl = self.stiffness_N_per_m, self.quadratic_stiffness_N_per_m2, self.cubic_stiffness_N_per_m3
        roots = np.roots([knl, k2, k]) if (knl != 0.0 or k2 != 0.0) else np.array([])
        real = [abs(r.real) for r in np.atleast_1d(roots) if abs(r.imag) <= 1e-12 * max(abs(r), 1e-300)]
        real = [r for r in real if r > 0.0]
        return min(real) if real else math.inf

    def pack(self) -> np.ndarray:
        """The float64 parameter array ``p`` of :mod:`resonator.layout` (layout in its docstring)."""
        use_table = self.coupling == "table"
        if use_table:
            kem = np.ascontiguousarray(self.table.kem_N_per_A, dtype=np.float64)
            dkem = np.ascontiguousarray(self.table.dkem_dz_N_per_A_m, dtype=np.float64)
            n = kem.shape[0]
        else:
            n = 0
        p = np.zeros(layout.P_FIXED_SIZE + 2 * n, dtype=np.float64)
        p[layout.P_MASS] = self.mass_kg
        p[layout.P_DAMP] = self.damping_N_s_per_m
        p[layout.P_K] = self.stiffness_N_per_m
        p[layout.P_KNL] = self.cubic_stiffness_N_per_m3
        p[layout.P_K2] = self.quadratic_stiffness_N_per_m2
        p[layout.P_C2] = self.quadratic_damping_N_s2_per_m2
        p[layout.P_FC] = self.coulomb_force_N
        p[layout.P_VSMOOTH] = self.coulomb_smoothing_m_per_s
        p[layout.P_COUPLING] = layout.COUPLING_TABLE if use_table else layout.COUPLING_CONSTANT
        p[layout.P_KEM0] = self.kem_rest_N_per_A
        p[layout.P_ZREST] = self.rest_offset_m
        p[layout.P_RB] = self.resistance_ohm
        p[layout.P_L] = self.inductance_H
        p[layout.P_TAB_N] = float(n)
        if use_table:
            p[layout.P_TAB_Z0] = float(self.table.z0_m)
            p[layout.P_TAB_DZ] = float(self.table.dz_m)
            p[layout.P_TAB:layout.P_TAB + n] = kem
            p[layout.P_TAB + n:layout.P_TAB + 2 * n] = dkem
        return p


def _field_names() -> tuple[str, ...]:
    return tuple(f.name for f in dataclasses.fields(Model))


def _unknown_message(where: str, key: str) -> str:
    close = difflib.get_close_matches(key, _field_names(), n=1)
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    return f"{where}: unknown model parameter {key!r}{hint}; valid: {', '.join(_field_names())}"


def _table_value(table, s_m: float, source: str) -> float:
    z = np.asarray(table.z_m, dtype=float)
    if not (z[0] <= s_m <= z[-1]):
        raise InputError(f"{source}: [mechanics] rest_offset_m = {s_m:g} m lies outside the k_em table "
                         f"range [{z[0]:g}, {z[-1]:g}] m")
    return float(np.asarray(table.kem_at(np.array([s_m])), dtype=float).reshape(-1)[0])


def _coil_resistance(device) -> float:
    """Declared [coil] resistance_ohm, else computed from the wire length (emfield)."""
    device.require("coil")
    if device.coil.resistance_ohm is not None:
        return float(device.coil.resistance_ohm)
    from emfield import coil_resistance_ohm

    return float(coil_resistance_ohm(device.coil))


def _coil_inductance(device) -> float:
    """Declared [coil] inductance_H, else computed from the turn geometry."""
    device.require("coil")
    if getattr(device.coil, "inductance_H", None) is not None:
        return float(device.coil.inductance_H)
    from emfield.inductance import coil_inductance_H

    return float(coil_inductance_H(device.coil))
