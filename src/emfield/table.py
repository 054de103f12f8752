"""Layer 2: the tabulated coupling ``KemTable`` and its builder (no I/O; the HDF5 edge is emfield.cache).

A table holds k_em, dk_em/ds and Phi on a uniform grid of the table coordinate s (magnet centre
minus coil centre, m) plus metadata (canonical geometry, method, grid, versions, creation time).
``kem_at``/``slope_at`` wrap the O(1) numba kernels of :mod:`emfield.interp`, which the resonator
calls directly on ``(z0_m, dz_m, kem_N_per_A, dkem_dz_N_per_A_m)``.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import magpylib
import numpy as np

from emfield.coupling import METHODS, SLIDING_RADII, compare_methods, compute_coupling
from emfield.device import MAX_LENGTH_M, Device
from emfield.errors import InputError
from emfield.geometry import MAX_QUADRATURE_ORDER
from emfield.interp import kem_interp_array, kem_interp_slope_array

__all__ = [
    "SCHEMA_VERSION",
    "DEFAULT_Z_RANGE_M",
    "DEFAULT_POINTS",
    "DEFAULT_QUADRATURE",
    "KemTable",
    "TableSpec",
    "table_spec",
    "build_table",
]

SCHEMA_VERSION = 1
DEFAULT_Z_RANGE_M = (-3e-3, 3e-3)
DEFAULT_POINTS = 2001
DEFAULT_QUADRATURE = 3
MIN_POINTS = 3
MAX_POINTS = 1_000_001
# Two peaks of |k_em| equal to this relative tolerance are the same peak (odd k_em, round-off).
_PEAK_TIE_RTOL = 1e-9


@dataclass(frozen=True)
class TableSpec:
    """Everything that determines a table's content; ``identity`` is the hash naming its cache file."""

    geometry_json: str
    method: str
    sliding_radius: str
    quadrature: int
    z_min_m: float
    z_max_m: float
    points: int
    schema_version: int
    identity: str

    @property
    def canonical_json(self) -> str:
        """The hashed text: canonical geometry + method + grid + schema version."""
        return _canonical(self.geometry_json, self.method, self.sliding_radius, self.quadrature,
                          self.z_min_m, self.z_max_m, self.points, self.schema_version)


def _canonical(geometry_json, method, sliding_radius, quadrature, z_min, z_max, points, schema) -> str:
    payload = {
        "geometry": json.loads(geometry_json),
        "method": method,
        # The radius only matters for the sliding average; keep per_turn identities independent of it.
        "sliding_radius": sliding_radius if method == "sliding_average" else None,
        "quadrature": quadrature,
        "grid": {"z_min_m": z_min, "z_max_m": z_max, "points": points},
        "schema_version": schema,
    }
    return json.dumps(payload, sort_keys=True, separators=(",", ":"))


def table_spec(device: Device, method: str = "per_turn", quadrature: int = DEFAULT_QUADRATURE,
               z_range_m=DEFAULT_Z_RANGE_M, points: int = DEFAULT_POINTS,
               sliding_radius: str = "inner") -> TableSpec:
    """Validate the build arguments and compute the table identity (InputError on bad arguments)."""
    if method not in METHODS:
        raise InputError(f"method: expected one of {', '.join(METHODS)}, got {method!r}")
    if sliding_radius not in SLIDING_RADII:
        raise InputError(f"sliding radius: expected one of {', '.join(SLIDING_RADII)}, got {sliding_radius!r}")
    if isinstance(quadrature, bool) or not isinstance(quadrature, (int, np.integer)) \
            or not 1 <= quadrature <= MAX_QUADRATURE_ORDER:
        raise InputError(f"quadrature: expected an integer 1..{MAX_QUADRATURE_ORDER}, got {quadrature!r}")
    if isinstance(points, bool) or not isinstance(points, (int, np.integer)) or not MIN_POINTS <= points <= MAX_POINTS:
        raise InputError(f"points: expected an integer {MIN_POINTS}..{MAX_POINTS}, got {points!r}")
    try:
        z_min, z_max = (float(v) for v in z_range_m)
    except (TypeError, ValueError) as exc:
        raise InputError(f"z range: expected two numbers ZMIN ZMAX in metres, got {z_range_m!r}") from exc
    if not (math.isfinite(z_min) and math.isfinite(z_max) and z_min < z_max):
        raise InputError(f"z range: expected finite ZMIN < ZMAX in metres, got {z_min!r} {z_max!r}")
    if max(abs(z_min), abs(z_max)) > MAX_LENGTH_M:
        raise InputError(f"z range: |z| must be <= {MAX_LENGTH_M} m, got {z_min:g} {z_max:g} "
                         "(millimetres written as metres?)")
    device.require("magnet", "coil")
    geometry = device.geometry_json()
    canonical = _canonical(geometry, method, sliding_radius, int(quadrature), z_min, z_max, int(points), SCHEMA_VERSION)
    identity = hashlib.sha256(canonical.encode("utf-8")).hexdigest()[:20]
    return TableSpec(geometry, method, sliding_radius, int(quadrature), z_min, z_max, int(points),
                     SCHEMA_VERSION, identity)


@dataclass(frozen=True)
class KemTable:
    """k_em(s) on a uniform grid (s = magnet centre minus coil centre).

    Attributes
    ----------
    z_m : ndarray
        Grid of s, m (uniform).
    kem_N_per_A : ndarray
        Axial force on the magnet per ampere of +phi current, N/A.
    dkem_dz_N_per_A_m : ndarray
        dk_em/ds, N/(A·m), exact (not differenced).
    flux_Wb : ndarray
        Flux linkage Phi(s) of the magnet with the coil, Wb (k_em = dPhi/ds).
    meta : dict
        Geometry JSON, method, quadrature, grid, versions, creation time, summary numbers.
    path : Path or None
        Cache file it was loaded from or stored to.
    """

    z_m: np.ndarray
    kem_N_per_A: np.ndarray
    dkem_dz_N_per_A_m: np.ndarray
    flux_Wb: np.ndarray
    meta: dict[str, Any] = field(default_factory=dict)
    path: Path | None = None
    status: str = "ok"
    message: str = ""

    @property
    def z0_m(self) -> float:
        """Grid start, m."""
        return float(self.z_m[0])

    @property
    def dz_m(self) -> float:
        """Grid step, m (from the stored range, not from differences, so it is exact)."""
        return (float(self.z_m[-1]) - float(self.z_m[0])) / (self.z_m.size - 1)

    @property
    def points(self) -> int:
        """Number of grid points."""
        return int(self.z_m.size)

    def kem_at(self, s_m) -> np.ndarray | float:
        """k_em at offsets s_m (m), N/A: cubic Hermite, end value held outside the grid."""
        s = _offsets(s_m)
        out = kem_interp_array(np.ascontiguousarray(s.ravel()), self.z0_m, self.dz_m,
                               self.kem_N_per_A, self.dkem_dz_N_per_A_m)
        return float(out[0]) if s.ndim == 0 else out.reshape(s.shape)

    def slope_at(self, s_m) -> np.ndarray | float:
        """dk_em/ds at offsets s_m (m), N/(A·m); 0 outside the grid."""
        s = _offsets(s_m)
        out = kem_interp_slope_array(np.ascontiguousarray(s.ravel()), self.z0_m, self.dz_m,
                                     self.kem_N_per_A, self.dkem_dz_N_per_A_m)
        return float(out[0]) if s.ndim == 0 else out.reshape(s.shape)

    def peak(self, near_m: float | None = None) -> tuple[float, float]:
        """(s at the peak of |k_em| in m, k_em there in N/A).

        A symmetric coil has two equal peaks (k_em is odd); with ``near_m`` the one closest to it
        (e.g. the rest offset) is returned, else the first.
        """
        mag = np.abs(self.kem_N_per_A)
        top = mag.max()
        candidates = np.flatnonzero(mag >= top * (1.0 - _PEAK_TIE_RTOL))
        if near_m is None:
            i = int(candidates[0])
        else:
            i = int(candidates[np.argmin(np.abs(self.z_m[candidates] - near_m))])
        return float(self.z_m[i]), float(self.kem_N_per_A[i])

    def summary(self, rest_offset_m: float | None = None) -> dict[str, Any]:
        """Peak |k_em| and where, and (when given) k_em and its slope at the rest offset."""
        s_pk, k_pk = self.peak(rest_offset_m)
        out: dict[str, Any] = {
            "method": self.meta.get("method"),
            "points": self.points,
            "z_min_m": self.z0_m,
            "z_max_m": float(self.z_m[-1]),
            "peak_abs_kem_N_per_A": abs(k_pk),
            "peak_kem_N_per_A": k_pk,
            "peak_s_m": s_pk,
        }
        if rest_offset_m is not None:
            out["rest_offset_m"] = float(rest_offset_m)
            out["kem_at_rest_N_per_A"] = float(self.kem_at(float(rest_offset_m)))
            out["dkem_dz_at_rest_N_per_A_m"] = float(self.slope_at(float(rest_offset_m)))
        return out


def _offsets(s_m) -> np.ndarray:
    """s_m as a float64 array; InputError for anything non-numeric or non-finite (never NaN out)."""
    try:
        s = np.asarray(s_m, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"KemTable: s_m expected numbers in metres, got {s_m!r}") from None
    if not np.all(np.isfinite(s)):
        raise InputError("KemTable: s_m expected finite offsets in metres (got NaN or inf)")
    return s


def build_table(device: Device, method: str = "per_turn", quadrature: int = DEFAULT_QUADRATURE,
                z_range_m=DEFAULT_Z_RANGE_M, points: int = DEFAULT_POINTS,
                sliding_radius: str = "inner", spec: TableSpec | None = None) -> KemTable:
    """Compute a :class:`KemTable` (no cache; see :func:`emfield.cache.get_table`).

    Parameters
    ----------
    device : Device
        Needs [magnet] and [coil].
    method : {'per_turn', 'sliding_average'}
        Coupling model.
    quadrature : int
        Wire cross-section quadrature order (1 = filament).
    z_range_m : (float, float)
        Grid of s from ZMIN to ZMAX, m.
    points : int
        Number of grid points.
    sliding_radius : {'inner', 'mean'}
        R of the sliding average.
    """
    if spec is None:
        spec = table_spec(device, method, quadrature, z_range_m, points, sliding_radius)
    z = np.linspace(spec.z_min_m, spec.z_max_m, spec.points)
    res = compute_coupling(device, z, spec.method, spec.quadrature, spec.sliding_radius)
    if res.status != "ok":
        raise InputError(f"k_em table could not be computed: {res.message}")
    i_pk = int(np.argmax(np.abs(res.kem_N_per_A)))
    # The paper's sliding average (R = inner) vs per_turn at the peak of |k_em|: two extra s values only.
    cmp = compare_methods(device, [z[i_pk]], spec.quadrature)
    meta: dict[str, Any] = {
        "schema_version": spec.schema_version,
        "identity": spec.identity,
        "method": spec.method,
        "sliding_radius": spec.sliding_radius,
        "quadrature": spec.quadrature,
        "z_min_m": spec.z_min_m,
        "z_max_m": spec.z_max_m,
        "points": spec.points,
        "geometry_json": spec.geometry_json,
        "magpylib_version": magpylib.__version__,
        "created_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "field_points": res.field_points,
        "peak_abs_kem_N_per_A": float(abs(res.kem_N_per_A[i_pk])),
        "peak_s_m": float(z[i_pk]),
        "sliding_vs_per_turn_at_peak": float(cmp.relative_difference[0]),
    }
    return KemTable(z, res.kem_N_per_A, res.dkem_ds_N_per_A_m, res.flux_Wb, meta)
