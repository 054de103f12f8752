"""Validated API: the tabulated coupling ``KemTable`` and its builder (no I/O; the HDF5 edge is emfield.cache).

A table holds k_em, dk_em/ds and Phi on a uniform grid of the table coordinate s (magnet centre
minus coil centre, m) plus metadata (canonical geometry, method, grid, versions, creation time).
``kem_at``/``slope_at`` wrap the O(1) numba kernels of :mod:`emfield.interp_kernels`, which the resonator
calls directly on ``(z0_m, dz_m, kem_N_per_A, dkem_dz_N_per_A_m)``; unlike the kernels they raise
outside the grid unless ``clamp=True``.

The default grid is sized from the geometry (:func:`default_z_range_m`, :func:`default_points`);
:func:`table_spec` refuses grids too coarse for the geometry and builds whose estimated cost
(:func:`estimate_work`) is out of proportion, before any field is computed.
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

from emfield.coupling import (
    MAX_FIELD_POINTS_PER_CALL,
    METHODS,
    SLIDING_RADII,
    compare_methods,
    compute_coupling,
)
from emfield.device import MAX_LENGTH_M, Device, require_device
from emfield.errors import InputError
from emfield.geometry import MAX_QUADRATURE_ORDER
from emfield.interp_kernels import kem_interp_array, kem_interp_slope_array

__all__ = [
    "SCHEMA_VERSION",
    "DEFAULT_STEP_M",
    "DEFAULT_QUADRATURE",
    "KemTable",
    "TableSpec",
    "WorkEstimate",
    "default_z_range_m",
    "default_points",
    "estimate_work",
    "table_spec",
    "build_table",
]

# 2: arrays_sha256 attribute (a checksum of the datasets) is required.
SCHEMA_VERSION = 2
DEFAULT_QUADRATURE = 3
# The grid step of the former fixed default (6 mm / 2000); the default step is never coarser.
DEFAULT_STEP_M = 3e-6
# ... and at least this many steps across the magnet-winding gap, the smallest length over which
# k_em(s) varies (the prototype's 250 um gap has 83 at 3 um).
DEFAULT_STEPS_PER_GAP = 80
# A step above gap/MIN_STEPS_PER_GAP makes the cubic Hermite error ~1e-4 of the peak or worse.
MIN_STEPS_PER_GAP = 4
MIN_POINTS = 5
MAX_POINTS = 1_000_001
# Half-range = magnet height + coil height (the overlap, plus room for a stroke as long again) +
# this many coil outer radii of fringe field: at the edge |k_em| is below ~2 % of its peak.
FRINGE_OUTER_RADII = 2.0
RANGE_QUANTUM_M = 1e-5  # default ranges are rounded up to 10 um: readable, reproducible identities
# Conservative Magpylib + closed-form throughput of this machine class, field points per second.
FIELD_POINTS_PER_S = 5e5
MAX_BUILD_S = 600.0  # longer builds need allow_long=True (fwnav table build --allow-long)
# One Magpylib call per s value at least: its temporaries are ~200 bytes per field point.
MAX_NODES_PER_OFFSET = 2_000_000
BYTES_PER_FIELD_POINT = 200
# Two peaks of |k_em| equal to this relative tolerance are the same peak (odd k_em, round-off).
_PEAK_TIE_RTOL = 1e-9
# kem_at accepts offsets this many grid steps outside the grid (round-off of the end points).
_EDGE_TOL_STEPS = 1e-6
# A rest offset closer than this fraction of the range to an edge leaves little room for motion.
REST_ROOM_FRACTION = 0.1
# Below this fraction of the peak, k_em at rest means a drive that barely couples (k_em(0) = 0 for a
# centred magnet; a mm slip in a height puts the magnet faces far from the winding).
WEAK_REST_FRACTION = 0.1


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


def _gap_m(device: Device) -> float:
    return device.coil.inner_radius_m - device.magnet.radius_m


def default_z_range_m(device: Device) -> tuple[float, float]:
    """Default range of s, m: symmetric, sized from the geometry (see FRINGE_OUTER_RADII).

    ``half = magnet height + coil height + 2 coil outer radii``, widened when the device's rest
    offset is so large that a stroke of one coil height around it would leave that range.
    """
    require_device("default_z_range_m", device, "magnet", "coil")
    m, c = device.magnet, device.coil
    half = m.height_m + c.height_m + FRINGE_OUTER_RADII * c.outer_radius_m
    if device.mechanics is not None:
        half = max(half, abs(device.mechanics.rest_offset_m) + c.height_m)
    half = math.ceil(half / RANGE_QUANTUM_M - 1e-9) * RANGE_QUANTUM_M
    half = round(half, 12)
    return (-half, half)


def default_points(device: Device, z_range_m) -> int:
    """Default grid size over ``z_range_m``: step <= DEFAULT_STEP_M and <= gap/DEFAULT_STEPS_PER_GAP."""
    require_device("default_points", device, "magnet", "coil")
    step = min(DEFAULT_STEP_M, _gap_m(device) / DEFAULT_STEPS_PER_GAP)
    z_min, z_max = (float(v) for v in z_range_m)
    return int(math.ceil((z_max - z_min) / step - 1e-9)) + 1


@dataclass(frozen=True)
class WorkEstimate:
    """Cost of a table build before it starts: field points, seconds and peak memory (estimates)."""

    points: int
    nodes_per_offset: int
    field_points: int
    seconds: float
    memory_bytes: float
    status: str = "ok"
    message: str = ""


def estimate_work(device: Device, method: str, quadrature: int, points: int) -> WorkEstimate:
    """How many field points a build evaluates and roughly how long and how much memory it takes."""
    c = device.coil
    if method == "per_turn":
        nodes = c.turns * (1 if quadrature == 1 else 2 * quadrature * quadrature)
    else:
        nodes = c.turns_per_layer * quadrature
    field_points = int(points) * int(nodes)
    per_call = max(nodes, min(field_points, MAX_FIELD_POINTS_PER_CALL))
    seconds = field_points / FIELD_POINTS_PER_S
    memory = float(per_call) * BYTES_PER_FIELD_POINT
    msg = (f"{points} offsets x {nodes} field points = {field_points:.3g} field evaluations, "
           f"about {_duration(seconds)} and {memory / 2**20:.0f} MiB")
    return WorkEstimate(int(points), int(nodes), field_points, seconds, memory, "ok", msg)


def _duration(seconds: float) -> str:
    if seconds < 120.0:
        return f"{seconds:.0f} s"
    if seconds < 2 * 3600.0:
        return f"{seconds / 60.0:.0f} min"
    if seconds < 2 * 86400.0:
        return f"{seconds / 3600.0:.1f} h"
    return f"{seconds / 86400.0:.3g} days"


def table_spec(device: Device, method: str = "per_turn", quadrature: int = DEFAULT_QUADRATURE,
               z_range_m=None, points: int | None = None,
               sliding_radius: str = "inner", allow_long: bool = False) -> TableSpec:
    """Validate the build arguments and compute the table identity (InputError on bad arguments).

    Parameters
    ----------
    z_range_m : (float, float) or None
        Range of s, m; None = :func:`default_z_range_m` (sized from the geometry).
    points : int or None
        Grid points; None = :func:`default_points` (step <= 3 um).
    allow_long : bool
        Accept a build estimated to take longer than MAX_BUILD_S (else InputError with the estimate).
    """
    if method not in METHODS:
        raise InputError(f"method: expected one of {', '.join(METHODS)}, got {method!r}")
    if sliding_radius not in SLIDING_RADII:
        raise InputError(f"sliding radius: expected one of {', '.join(SLIDING_RADII)}, got {sliding_radius!r}")
    if isinstance(quadrature, bool) or not isinstance(quadrature, (int, np.integer)) \
            or not 1 <= quadrature <= MAX_QUADRATURE_ORDER:
        raise InputError(f"quadrature: expected an integer 1..{MAX_QUADRATURE_ORDER}, got {quadrature!r}")
    require_device("table_spec", device, "magnet", "coil")
    if z_range_m is None:
        z_range_m = default_z_range_m(device)
    else:
        try:
            z_min, z_max = (float(v) for v in z_range_m)
        except (TypeError, ValueError) as exc:
            raise InputError(f"z range: expected two numbers ZMIN ZMAX in metres, got {z_range_m!r}") from exc
        if not (math.isfinite(z_min) and math.isfinite(z_max) and z_min < z_max):
            raise InputError(f"z range: expected finite ZMIN < ZMAX in metres, got {z_min!r} {z_max!r}")
        if max(abs(z_min), abs(z_max)) > MAX_LENGTH_M:
            raise InputError(f"z range: |z| must be <= {MAX_LENGTH_M} m, got {z_min:g} {z_max:g} "
                             "(millimetres written as metres?)")
    z_min, z_max = (float(v) for v in z_range_m)
    if points is None:
        points = default_points(device, (z_min, z_max))
        if points > MAX_POINTS:
            raise InputError(f"points: this geometry needs {points} grid points at the default step over "
                             f"s = {z_min:g} .. {z_max:g} m, more than {MAX_POINTS}; give a narrower z range")
    if isinstance(points, bool) or not isinstance(points, (int, np.integer)) or not MIN_POINTS <= points <= MAX_POINTS:
        raise InputError(f"points: expected an integer {MIN_POINTS}..{MAX_POINTS}, got {points!r}")
    max_step = _gap_m(device) / MIN_STEPS_PER_GAP
    step = (z_max - z_min) / (points - 1)
    if step > max_step:
        need = int(math.ceil((z_max - z_min) / max_step)) + 1
        raise InputError(
            f"points: {points} points over s = {z_min:g} .. {z_max:g} m is a step of {step * 1e6:.3g} µm, coarser "
            f"than {max_step * 1e6:.3g} µm (a quarter of the {_gap_m(device) * 1e6:.3g} µm magnet-coil gap, over "
            f"which k_em changes); use at least {need} points")
    work = estimate_work(device, method, int(quadrature), int(points))
    if work.nodes_per_offset > MAX_NODES_PER_OFFSET:
        raise InputError(f"table too large: {work.nodes_per_offset} field points per offset (turns x quadrature "
                         f"nodes) need about {work.memory_bytes / 2**30:.3g} GiB at once; "
                         f"at most {MAX_NODES_PER_OFFSET} (fewer turns or a lower quadrature order)")
    if work.seconds > MAX_BUILD_S and not allow_long:
        raise InputError(f"table build would take long: {work.message}; pass allow_long=True "
                         "(fwnav table build --allow-long) to build it anyway, or use fewer points "
                         "or a lower quadrature order")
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

    def kem_at(self, s_m, clamp: bool = False) -> np.ndarray | float:
        """k_em at offsets s_m (m), N/A, by cubic Hermite interpolation.

        Parameters
        ----------
        s_m : float or array_like
            Magnet centre minus coil centre, m.
        clamp : bool
            False (default): an offset outside the table raises InputError. True: the end value is
            held outside the grid (as the resonator's kernels do, which check the motion themselves).
        """
        s = self._inside(s_m, clamp, "kem_at")
        out = kem_interp_array(np.ascontiguousarray(s.ravel()), self.z0_m, self.dz_m,
                               self.kem_N_per_A, self.dkem_dz_N_per_A_m)
        return float(out[0]) if s.ndim == 0 else out.reshape(s.shape)

    def slope_at(self, s_m, clamp: bool = False) -> np.ndarray | float:
        """dk_em/ds at offsets s_m (m), N/(A·m); outside the table InputError, or 0 with ``clamp=True``."""
        s = self._inside(s_m, clamp, "slope_at")
        out = kem_interp_slope_array(np.ascontiguousarray(s.ravel()), self.z0_m, self.dz_m,
                                     self.kem_N_per_A, self.dkem_dz_N_per_A_m)
        return float(out[0]) if s.ndim == 0 else out.reshape(s.shape)

    def covers(self, s_m) -> bool:
        """True when every offset s_m (m) lies inside the table's grid."""
        s = _offsets(s_m)
        tol = _EDGE_TOL_STEPS * self.dz_m
        return bool(s.size == 0 or (s.min() >= self.z0_m - tol and s.max() <= float(self.z_m[-1]) + tol))

    def _inside(self, s_m, clamp: bool, what: str) -> np.ndarray:
        s = _offsets(s_m)
        if not clamp and not self.covers(s):
            bad = s[(s < self.z0_m) | (s > float(self.z_m[-1]))].ravel()
            raise InputError(
                f"KemTable.{what}: s = {bad[0]:g} m lies outside the table range [{self.z0_m:g}, "
                f"{float(self.z_m[-1]):g}] m; build a wider table (z_range_m) or pass clamp=True to hold "
                "the edge value")
        return s

    def peaks(self) -> np.ndarray:
        """Every grid s (m) where |k_em| equals its maximum (two for a symmetric coil: k_em is odd)."""
        mag = np.abs(self.kem_N_per_A)
        return self.z_m[mag >= mag.max() * (1.0 - _PEAK_TIE_RTOL)].copy()

    def peak(self, near_m: float | None = None) -> tuple[float, float]:
        """(s at the peak of |k_em| in m, k_em there in N/A).

        Of tied peaks (a symmetric coil has two, k_em being odd) the one of lowest s is returned, or
        with ``near_m`` the one closest to it (e.g. the rest offset). :meth:`peaks` lists them all.
        """
        cand = self.peaks()
        s_pk = float(cand[0] if near_m is None else cand[np.argmin(np.abs(cand - near_m))])
        return s_pk, float(self.kem_N_per_A[int(np.argmin(np.abs(self.z_m - s_pk)))])

    def edge_peak(self) -> bool:
        """True when |k_em| is largest at an end of the grid: the true peak may lie outside the table."""
        mag = np.abs(self.kem_N_per_A)
        top = mag.max()
        return bool(mag[0] >= top * (1.0 - _PEAK_TIE_RTOL) or mag[-1] >= top * (1.0 - _PEAK_TIE_RTOL))

    def summary(self, rest_offset_m: float | None = None) -> dict[str, Any]:
        """Peak |k_em| and where, and (when given and inside the table) k_em and its slope at the rest offset.

        ``peak_s_m`` is the lowest-s peak whatever the rest offset (one answer for build, show and
        :meth:`peak`); ``peak_s_all_m`` lists the tied ones. ``warnings`` lists what may mislead
        (:meth:`warnings`).
        """
        s_pk, k_pk = self.peak()
        peaks = self.peaks()
        out: dict[str, Any] = {
            "method": self.meta.get("method"),
            "points": self.points,
            "z_min_m": self.z0_m,
            "z_max_m": float(self.z_m[-1]),
            "peak_abs_kem_N_per_A": abs(k_pk),
            "peak_kem_N_per_A": k_pk,
            "peak_s_m": s_pk,
            "peak_s_all_m": [float(v) for v in peaks],
            "peak_kem_all_N_per_A": [float(self.kem_N_per_A[int(np.argmin(np.abs(self.z_m - v)))]) for v in peaks],
        }
        if rest_offset_m is not None:
            out["rest_offset_m"] = float(rest_offset_m)
            if self.covers(float(rest_offset_m)):
                out["kem_at_rest_N_per_A"] = float(self.kem_at(float(rest_offset_m)))
                out["dkem_dz_at_rest_N_per_A_m"] = float(self.slope_at(float(rest_offset_m)))
        out["warnings"] = self.warnings(rest_offset_m)
        return out

    def warnings(self, rest_offset_m: float | None = None) -> list[str]:
        """What may mislead a user of the table: a peak of |k_em| at the edge, a rest offset
        outside the table (no k_em at rest), where the drive barely couples, or near the edge."""
        s_pk, k_pk = self.peak()
        notes = []
        if self.edge_peak():
            notes.append(f"|k_em| is largest at the edge of the table (s = {s_pk * 1e3:.4g} mm): the true peak "
                         "lies outside it; build a wider table (default range: sized from the geometry)")
        if rest_offset_m is None:
            return notes
        rest = float(rest_offset_m)
        lo, hi = self.z0_m, float(self.z_m[-1])
        if not self.covers(rest):
            notes.append(f"the rest offset s = {rest * 1e3:.4g} mm lies outside the table "
                         f"[{lo * 1e3:.4g}, {hi * 1e3:.4g}] mm: no k_em at rest")
            return notes
        ratio = abs(float(self.kem_at(rest))) / abs(k_pk) if k_pk != 0.0 else 0.0
        if ratio < WEAK_REST_FRACTION:
            notes.append(f"|k_em| at the rest offset s = {rest * 1e3:.4g} mm is only {ratio * 100:.3g} % of its "
                         f"peak (at |s| = {abs(s_pk) * 1e3:.4g} mm): the drive barely couples there; check "
                         "[mechanics] rest_offset_m and the [magnet]/[coil] sizes (a unit slip?)")
        room = min(rest - lo, hi - rest)
        if room < REST_ROOM_FRACTION * (hi - lo):
            notes.append(f"the rest offset s = {rest * 1e3:.4g} mm is {room * 1e3:.3g} mm from the edge of "
                         "the table: a motion larger than that leaves it")
        return notes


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
                z_range_m=None, points: int | None = None,
                sliding_radius: str = "inner", spec: TableSpec | None = None,
                allow_long: bool = False) -> KemTable:
    """Compute a :class:`KemTable` (no cache; see :func:`emfield.cache.get_table`).

    Parameters
    ----------
    device : Device
        Needs [magnet] and [coil].
    method : {'per_turn', 'sliding_average'}
        Coupling model.
    quadrature : int
        Wire cross-section quadrature order (1 = filament).
    z_range_m : (float, float) or None
        Grid of s from ZMIN to ZMAX, m; None = sized from the geometry (:func:`default_z_range_m`).
    points : int or None
        Number of grid points; None = :func:`default_points`.
    sliding_radius : {'inner', 'mean'}
        R of the sliding average.
    allow_long : bool
        Build even when the estimate exceeds MAX_BUILD_S.
    """
    require_device("build_table", device, "magnet", "coil")
    if spec is None:
        spec = table_spec(device, method, quadrature, z_range_m, points, sliding_radius, allow_long)
    z = np.linspace(spec.z_min_m, spec.z_max_m, spec.points)
    res = compute_coupling(device, z, spec.method, spec.quadrature, spec.sliding_radius)
    if res.status != "ok":
        raise InputError(f"k_em table could not be computed: {res.message}")
    s_pk, k_pk = KemTable(z, res.kem_N_per_A, res.dkem_ds_N_per_A_m, res.flux_Wb).peak()
    # The paper's sliding average (R = inner) vs per_turn at the peak of |k_em|: two extra s values only.
    cmp = compare_methods(device, [s_pk], spec.quadrature)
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
        "peak_abs_kem_N_per_A": abs(k_pk),
        "peak_s_m": s_pk,
        "sliding_vs_per_turn_at_peak": float(cmp.relative_difference[0]),
    }
    return KemTable(z, res.kem_N_per_A, res.dkem_ds_N_per_A_m, res.flux_Wb, meta)
