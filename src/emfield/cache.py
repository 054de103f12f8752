"""Layer 3 (edge): HDF5 cache of k_em tables, named by the table identity hash.

File ``kem_<identity>.h5`` holds datasets ``z_m``, ``kem_N_per_A``, ``dkem_dz_N_per_A_m``, ``flux_Wb``
and the table metadata as attributes (``schema_version``, ``identity``, ``method``, ``quadrature``,
grid, ``geometry_json``, ``magpylib_version``, ``created_utc``, ...).

* A hit loads without computing any field.
* Writes are atomic: a temporary file in the same directory, then ``os.replace``.
* A truncated, corrupted or foreign file (wrong/missing schema, identity, datasets, shapes,
  non-finite values, grid) is reported through ``logging`` and rebuilt, never used.
* Concurrent builders serialise on a ``filelock`` next to the file; the second one finds the
  first one's valid file and loads it.

Cache directory: the argument, else ``$FWNAV_CACHE``, else ``<repo>/cache`` when running from the
source tree (a parent directory with ``pyproject.toml`` and ``cache/``), else ``~/.cache/fwnav``
(``$XDG_CACHE_HOME/fwnav`` if set).
"""

from __future__ import annotations

import logging
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import h5py
import numpy as np
from filelock import FileLock, Timeout

from emfield.device import Device
from emfield.errors import CacheError, InputError
from emfield.table import (
    DEFAULT_POINTS,
    DEFAULT_QUADRATURE,
    DEFAULT_Z_RANGE_M,
    SCHEMA_VERSION,
    KemTable,
    TableSpec,
    build_table,
    table_spec,
)

__all__ = [
    "ENV_CACHE_DIR",
    "DATASETS",
    "resolve_cache_dir",
    "table_path",
    "get_table",
    "read_table_file",
    "write_table_file",
    "CacheEntry",
    "list_tables",
    "clear_tables",
]

ENV_CACHE_DIR = "FWNAV_CACHE"
FILE_PREFIX = "kem_"
FILE_SUFFIX = ".h5"
LOCK_SUFFIX = ".lock"
TMP_SUFFIX = ".tmp"
DATASETS = ("z_m", "kem_N_per_A", "dkem_dz_N_per_A_m", "flux_Wb")
LOCK_TIMEOUT_S = 600.0
# Relative tolerance on the stored grid against the expected one (values are written exactly).
GRID_RTOL = 1e-12

log = logging.getLogger(__name__)


class _InvalidCacheFile(Exception):
    """A cache file failed validation; the message says why."""


def _repo_cache_dir() -> Path | None:
    here = Path(__file__).resolve().parent
    for parent in here.parents:
        if (parent / "pyproject.toml").is_file() and (parent / "cache").is_dir():
            return parent / "cache"
    return None


def resolve_cache_dir(cache_dir: str | os.PathLike | None = None) -> Path:
    """The cache directory (argument > $FWNAV_CACHE > <repo>/cache > user cache dir); created if missing."""
    if cache_dir is not None:
        d = Path(cache_dir)
    elif os.environ.get(ENV_CACHE_DIR):
        d = Path(os.environ[ENV_CACHE_DIR])
    else:
        repo = _repo_cache_dir()
        if repo is not None:
            d = repo
        else:
            base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
            d = Path(base) / "fwnav"
    try:
        d.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"cache directory {d}: cannot create it ({exc})") from exc
    if not d.is_dir():
        raise InputError(f"cache directory {d}: not a directory")
    return d


def table_path(spec: TableSpec, cache_dir: str | os.PathLike | None = None) -> Path:
    """Path of the cache file of a table spec."""
    return resolve_cache_dir(cache_dir) / f"{FILE_PREFIX}{spec.identity}{FILE_SUFFIX}"


def _attr(value: Any) -> Any:
    if isinstance(value, bytes):
        return value.decode("utf-8")
    if isinstance(value, np.generic):
        return value.item()
    return value


def read_table_file(path: str | os.PathLike, expected: TableSpec | None = None) -> KemTable:
    """Load and validate a table file; InputError if it is not a valid fwnav table (or not ``expected``)."""
    try:
        return _read(Path(path), expected)
    except _InvalidCacheFile as exc:
        raise InputError(f"{path}: not a valid fwnav k_em table: {exc}") from exc


def _read(path: Path, expected: TableSpec | None) -> KemTable:
    try:
        with h5py.File(path, "r") as f:
            meta = {k: _attr(v) for k, v in f.attrs.items()}
            if meta.get("schema_version") != SCHEMA_VERSION:
                raise _InvalidCacheFile(f"schema_version {meta.get('schema_version')!r}, expected {SCHEMA_VERSION}")
            arrays = {}
            for name in DATASETS:
                if name not in f or not isinstance(f[name], h5py.Dataset):
                    raise _InvalidCacheFile(f"dataset {name!r} missing")
                arrays[name] = np.asarray(f[name][()], dtype=np.float64)
    except _InvalidCacheFile:
        raise
    except (OSError, KeyError, ValueError, TypeError, RuntimeError) as exc:  # h5py reports damage as these
        raise _InvalidCacheFile(f"unreadable HDF5 ({exc})") from exc
    n = meta.get("points")
    if not isinstance(n, int) or n < 2:
        raise _InvalidCacheFile(f"attribute points {n!r} invalid")
    for name, arr in arrays.items():
        if arr.shape != (n,):
            raise _InvalidCacheFile(f"dataset {name!r} has shape {arr.shape}, expected ({n},)")
        if not np.all(np.isfinite(arr)):
            raise _InvalidCacheFile(f"dataset {name!r} has non-finite values")
    z = arrays["z_m"]
    grid = np.linspace(float(meta.get("z_min_m", np.nan)), float(meta.get("z_max_m", np.nan)), n)
    if not np.allclose(z, grid, rtol=0.0, atol=GRID_RTOL * np.max(np.abs(grid))):
        raise _InvalidCacheFile("z_m is not the uniform grid of its attributes")
    if expected is not None:
        if meta.get("identity") != expected.identity:
            raise _InvalidCacheFile(f"identity {meta.get('identity')!r}, expected {expected.identity!r}")
        if meta.get("geometry_json") != expected.geometry_json or meta.get("method") != expected.method \
                or meta.get("quadrature") != expected.quadrature or n != expected.points:
            raise _InvalidCacheFile("metadata do not match the requested geometry/method/grid")
        if not np.allclose(grid, np.linspace(expected.z_min_m, expected.z_max_m, expected.points),
                           rtol=0.0, atol=GRID_RTOL * np.max(np.abs(grid))):
            raise _InvalidCacheFile("grid does not match the requested range")
    return KemTable(z, arrays["kem_N_per_A"], arrays["dkem_dz_N_per_A_m"], arrays["flux_Wb"], meta, path)


def write_table_file(table: KemTable, path: str | os.PathLike) -> Path:
    """Write a table atomically (temporary file in the same directory, then os.replace)."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=path.name + ".", suffix=TMP_SUFFIX, dir=path.parent)
    os.close(fd)
    try:
        with h5py.File(tmp, "w") as f:
            for name, arr in zip(DATASETS, (table.z_m, table.kem_N_per_A, table.dkem_dz_N_per_A_m, table.flux_Wb)):
                f.create_dataset(name, data=np.asarray(arr, dtype=np.float64))
            for key, value in table.meta.items():
                f.attrs[key] = value
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def _try_load(path: Path, spec: TableSpec) -> KemTable | None:
    if not path.exists():
        return None
    try:
        return _read(path, spec)
    except _InvalidCacheFile as exc:
        log.warning("cache file %s is invalid (%s); it will be rebuilt", path, exc)
        return None


def get_table(device: Device, method: str = "per_turn", quadrature: int = DEFAULT_QUADRATURE,
              z_range_m=DEFAULT_Z_RANGE_M, points: int = DEFAULT_POINTS,
              cache_dir: str | os.PathLike | None = None, sliding_radius: str = "inner") -> KemTable:
    """The k_em table of a device: a valid cache file if there is one, else build, store and return it.

    Parameters
    ----------
    device : Device
        Needs [magnet] and [coil].
    method : {'per_turn', 'sliding_average'}
        Coupling model.
    quadrature : int
        Wire cross-section quadrature order (1 = filament at the wire centre).
    z_range_m : (float, float)
        Range of s = magnet centre minus coil centre, m.
    points : int
        Number of uniform grid points.
    cache_dir : path, optional
        Cache directory (default: $FWNAV_CACHE, <repo>/cache, ~/.cache/fwnav).
    sliding_radius : {'inner', 'mean'}
        R of the sliding average.
    """
    spec = table_spec(device, method, quadrature, z_range_m, points, sliding_radius)
    path = table_path(spec, cache_dir)
    table = _try_load(path, spec)
    if table is not None:
        return table
    lock = FileLock(str(path) + LOCK_SUFFIX, timeout=LOCK_TIMEOUT_S)
    try:
        lock.acquire()
    except Timeout as exc:
        raise CacheError(f"cache file {path}: another process held its lock for {LOCK_TIMEOUT_S:g} s") from exc
    except OSError as exc:  # read-only cache directory: still give the table, just do not store it
        log.warning("cache directory %s is not writable (%s); building the table without caching", path.parent, exc)
        return _build(device, spec, path, store=False)
    try:
        table = _try_load(path, spec)  # another process may have built it meanwhile
        if table is not None:
            return table
        return _build(device, spec, path, store=True)
    finally:
        lock.release()


def _build(device: Device, spec: TableSpec, path: Path, store: bool) -> KemTable:
    log.info("building k_em table %s (%s, quadrature %d, %d points)", path.name, spec.method,
             spec.quadrature, spec.points)
    built = build_table(device, spec=spec)
    stored: Path | None = None
    if store:
        try:
            stored = write_table_file(built, path)
        except OSError as exc:
            log.warning("cannot write cache file %s (%s); the table is used without caching", path, exc)
    return KemTable(built.z_m, built.kem_N_per_A, built.dkem_dz_N_per_A_m, built.flux_Wb, built.meta, stored)


@dataclass(frozen=True)
class CacheEntry:
    """One file of the cache directory: path, size, validity and (when valid) its metadata."""

    path: Path
    size_bytes: int
    valid: bool
    meta: dict[str, Any]
    message: str = ""


def list_tables(cache_dir: str | os.PathLike | None = None) -> list[CacheEntry]:
    """All ``kem_*.h5`` files of the cache directory, validated (sorted by name)."""
    d = resolve_cache_dir(cache_dir)
    out = []
    for p in sorted(d.glob(f"{FILE_PREFIX}*{FILE_SUFFIX}")):
        try:
            tab = _read(p, None)
            out.append(CacheEntry(p, p.stat().st_size, True, tab.meta))
        except _InvalidCacheFile as exc:
            out.append(CacheEntry(p, p.stat().st_size, False, {}, str(exc)))
    return out


def clear_tables(cache_dir: str | os.PathLike | None = None) -> int:
    """Remove the table, lock and temporary files of the cache directory; returns how many tables were removed."""
    d = resolve_cache_dir(cache_dir)
    n = 0
    for p in d.glob(f"{FILE_PREFIX}*"):
        if p.name.endswith(FILE_SUFFIX):
            n += 1
        if p.name.endswith((FILE_SUFFIX, LOCK_SUFFIX, TMP_SUFFIX)):
            p.unlink(missing_ok=True)
    return n

