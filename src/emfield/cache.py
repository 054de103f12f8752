"""Edge: HDF5 cache of k_em tables, named by the table identity hash.

File ``kem_<identity>.h5`` holds datasets ``z_m``, ``kem_N_per_A``, ``dkem_dz_N_per_A_m``, ``flux_Wb``
and the table metadata as attributes (``schema_version``, ``identity``, ``method``, ``quadrature``,
grid, ``geometry_json``, ``magpylib_version``, ``created_utc``, ``arrays_sha256``, ...).

* A hit loads without computing any field.
* ``arrays_sha256`` is the SHA-256 of the four datasets (float64, little-endian, in the order
  above); a file whose arrays do not match it was altered and is never used. ``geometry_key_sha256``
  binds that checksum to the geometry, method and grid (files of older versions have none); and on
  load one point (the |k_em| peak) is recomputed from the device and compared, so arrays edited
  with their checksums recomputed are rebuilt too.
* Writes are atomic: the HDF5 image is built in memory, written to a temporary file in the same
  directory, then ``os.replace``-d. Files get the usual permissions (0666 minus the umask, so the
  cache can be shared). A failed write (read-only or full disk) is reported through ``logging``
  and the table is used from memory.
* A truncated, corrupted or foreign file (wrong/missing schema, identity, datasets, shapes,
  checksum, non-finite values, grid) is reported through ``logging`` once and rebuilt, never used.
* Concurrent builders serialise on a ``filelock`` next to the file; the second one finds the
  first one's valid file and loads it. The holder writes its pid beside the lock (``.lock.pid``);
  a builder that waits longer than ``LOCK_NOTICE_S`` logs one warning naming that pid. Temporary files left by a killed writer are removed when
  their table's lock is free.

Cache directory: the argument, else ``$FWNAV_CACHE``, else ``<repo>/cache`` when running from the
source tree (a parent directory with ``pyproject.toml`` and ``cache/``), else ``~/.cache/fwnav``
(``$XDG_CACHE_HOME/fwnav`` if set).
"""

from __future__ import annotations

import hashlib
import io
import json
import logging
import os
import secrets
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import h5py
import numpy as np
from filelock import FileLock, Timeout

from emfield.device import Device, require_device
from emfield.errors import CacheError, InputError, TableWarning
from emfield.table import (
    DEFAULT_QUADRATURE,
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
    "arrays_checksum",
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
# After this wait for another builder's lock, say so (with its pid): a silent 90 s wait looks hung.
LOCK_NOTICE_S = 2.0
HOLDER_SUFFIX = ".pid"   # beside the lock: the pid of the process that holds it
# Relative tolerance on the stored grid against the expected one (values are written exactly).
GRID_RTOL = 1e-12

CHECKSUM_ATTR = "arrays_sha256"
# The arrays' checksum bound to the geometry, method and grid they were computed for: arrays edited
# with their arrays_sha256 recomputed, or copied from another table, do not match it.
KEY_ATTR = "geometry_key_sha256"
_KEYED = ("identity", "geometry_json", "method", "sliding_radius", "quadrature", "z_min_m", "z_max_m", "points")
# One point of the table recomputed on load (at its |k_em| peak) must agree to this: the closed form
# and the per-turn Magpylib build agree to 1e-9 (tests/emfield/test_closed_form.py).
POINT_RTOL = 1e-6
FILE_MODE = 0o666  # minus the umask, as any file the user creates
# The lock files (filelock's default is 0644 too, but say it): shared caches need group/other read.
LOCK_MODE = 0o644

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
    stored = meta.get(CHECKSUM_ATTR)
    if not isinstance(stored, str):
        raise _InvalidCacheFile(f"attribute {CHECKSUM_ATTR} missing")
    if stored != arrays_checksum(*(arrays[name] for name in DATASETS)):
        raise _InvalidCacheFile(f"the arrays do not match their checksum {CHECKSUM_ATTR} (the file was altered)")
    key = meta.get(KEY_ATTR)
    # A file of an older fwnav has no key: it is still used (no rebuild of every cache), and the
    # point recomputed on load from the device is its check.
    if key is not None and key != geometry_key(meta, stored):
        raise _InvalidCacheFile(f"the arrays do not match their geometry key {KEY_ATTR} (the file was altered)")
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


def arrays_checksum(*arrays) -> str:
    """SHA-256 (hex) of arrays as float64 little-endian, in order, each prefixed by its length."""
    h = hashlib.sha256()
    for arr in arrays:
        a = np.ascontiguousarray(arr, dtype="<f8")
        h.update(a.size.to_bytes(8, "little"))
        h.update(a.tobytes())
    return h.hexdigest()


def geometry_key(meta: dict, arrays_sha256: str) -> str:
    """SHA-256 (hex) of the arrays' checksum with the geometry, method and grid of ``meta``."""
    payload = json.dumps({k: meta.get(k) for k in _KEYED}, sort_keys=True) + "\n" + arrays_sha256
    return hashlib.sha256(payload.encode("utf-8")).hexdigest()


def _check_point(device: Device, table: KemTable) -> None:
    """Recompute k_em at the table's |k_em| peak from the device and compare (microseconds for
    per_turn: the closed form of emfield.loop_kernels; the sliding average: one coupling point)."""
    k = int(np.argmax(np.abs(table.kem_N_per_A)))
    s = float(table.z_m[k])
    method, quadrature = table.meta.get("method"), int(table.meta.get("quadrature", 1))
    if method == "per_turn":
        from emfield.loop_kernels import winding_kem
        from emfield.geometry import cross_section_rule

        m, c, rule = device.magnet, device.coil, cross_section_rule(quadrature)
        want = float(winding_kem(np.array([s]), m.radius_m, m.height_m, m.polarization_T, c.first_turn_radius_m,
                                 c.pitch_m, c.turns_per_layer, c.layers, c.wire_radius_m, rule.dx, rule.dy,
                                 rule.weight)[0])
    else:
        from emfield.coupling import compute_coupling

        want = float(compute_coupling(device, [s], method, quadrature,
                                      table.meta.get("sliding_radius", "inner")).kem_N_per_A[0])
    got = float(table.kem_N_per_A[k])
    if not abs(got - want) <= POINT_RTOL * abs(want):
        raise _InvalidCacheFile(f"k_em at s = {s:.6g} m is {got:.9g} N/A, recomputed from the device "
                                f"{want:.9g} N/A (the file was altered)")


def _hdf5_image(table: KemTable) -> bytes:
    """The complete HDF5 file in memory: the disk is touched only by plain writes (clean ENOSPC)."""
    arrays = [np.asarray(a, dtype=np.float64) for a in
              (table.z_m, table.kem_N_per_A, table.dkem_dz_N_per_A_m, table.flux_Wb)]
    buf = io.BytesIO()
    with h5py.File(buf, "w") as f:
        for name, arr in zip(DATASETS, arrays):
            f.create_dataset(name, data=arr)
        for key, value in table.meta.items():
            if key not in (CHECKSUM_ATTR, KEY_ATTR):
                f.attrs[key] = value
        checksum = arrays_checksum(*arrays)
        f.attrs[CHECKSUM_ATTR] = checksum
        f.attrs[KEY_ATTR] = geometry_key(table.meta, checksum)
    return buf.getvalue()


def write_table_file(table: KemTable, path: str | os.PathLike) -> Path:
    """Write a table atomically (temporary file in the same directory, then os.replace); OSError on failure."""
    path = Path(path)
    image = _hdf5_image(table)
    tmp = path.parent / f"{path.name}.{secrets.token_hex(6)}{TMP_SUFFIX}"
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, FILE_MODE)
    try:
        try:
            view = memoryview(image)
            while view:
                view = view[os.write(fd, view):]
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


# Valid cache files this process has read, by path, file status and table identity: a file is read
# and checked again only when it changed on disk (a sweep or design loop asks for the same table at
# every model it builds; the HDF5 read and its checks cost milliseconds). Bounded, arrays read-only.
_LOADED: dict[tuple, KemTable] = {}
_LOADED_MAX = 32


def _try_load(path: Path, spec: TableSpec, warned: set[str], device: Device) -> KemTable | None:
    """The valid cache file, or None; an invalid file is reported once per reason."""
    try:
        st = path.stat()
    except FileNotFoundError:
        return None
    key = (str(path), st.st_mtime_ns, st.st_size, st.st_ino, spec.identity)
    table = _LOADED.get(key)
    if table is not None:
        return table
    try:
        table = _read(path, spec)
        _check_point(device, table)
    except _InvalidCacheFile as exc:
        if str(exc) not in warned:
            warned.add(str(exc))
            log.warning("cache file %s is invalid (%s); it will be rebuilt", path, exc)
        return None
    for arr in (table.z_m, table.kem_N_per_A, table.dkem_dz_N_per_A_m, table.flux_Wb):
        arr.flags.writeable = False
    if len(_LOADED) >= _LOADED_MAX:
        _LOADED.clear()
    _LOADED[key] = table
    return table


def _orphans(d: Path, name: str = "*") -> list[Path]:
    return sorted(d.glob(f"{FILE_PREFIX}{name}{FILE_SUFFIX}.*{TMP_SUFFIX}"))


def _remove_orphans(d: Path) -> int:
    """Remove temporary files whose table lock is free (their writer was killed); returns how many."""
    n = 0
    for tmp in _orphans(d):
        target = tmp.name.split(FILE_SUFFIX + ".", 1)[0] + FILE_SUFFIX
        lock = FileLock(str(d / target) + LOCK_SUFFIX, timeout=0, mode=LOCK_MODE)
        try:
            with lock:
                tmp.unlink(missing_ok=True)
                n += 1
        except (Timeout, OSError):  # a live writer, or a read-only directory: leave it
            continue
    return n


def get_table(device: Device, method: str = "per_turn", quadrature: int = DEFAULT_QUADRATURE,
              z_range_m=None, points: int | None = None,
              cache_dir: str | os.PathLike | None = None, sliding_radius: str = "inner",
              allow_long: bool = False) -> KemTable:
    """The k_em table of a device: a valid cache file if there is one, else build, store and return it.

    Parameters
    ----------
    device, method, quadrature, z_range_m, points, sliding_radius, allow_long
        As :func:`emfield.table.build_table` (the one place they are described).
    cache_dir : path, optional
        Cache directory (default: $FWNAV_CACHE, <repo>/cache, ~/.cache/fwnav).

    Warns
    -----
    TableWarning
        The peak of |k_em| is at the edge of the table, or the device's rest offset lies outside it
        or near its edge (:meth:`KemTable.warnings`).
    """
    require_device("get_table", device, "magnet", "coil")
    spec = table_spec(device, method, quadrature, z_range_m, points, sliding_radius, allow_long)
    table = _get(device, spec, table_path(spec, cache_dir))
    rest = device.mechanics.rest_offset_m if device.mechanics is not None else None
    for note in table.warnings(rest):
        warnings.warn(note, TableWarning, stacklevel=2)
    return table


def _get(device: Device, spec: TableSpec, path: Path) -> KemTable:
    warned: set[str] = set()
    table = _try_load(path, spec, warned, device)
    if table is not None:
        return table
    lock = FileLock(str(path) + LOCK_SUFFIX, timeout=LOCK_TIMEOUT_S, mode=LOCK_MODE)
    holder = Path(str(path) + LOCK_SUFFIX + HOLDER_SUFFIX)
    try:
        try:
            lock.acquire(timeout=LOCK_NOTICE_S)
        except Timeout:
            log.warning("waiting for another fwnav building the same table (pid %s)…", _holder_pid(holder))
            lock.acquire(timeout=max(LOCK_TIMEOUT_S - LOCK_NOTICE_S, 0.0))
    except Timeout as exc:
        raise CacheError(f"cache file {path}: another process held its lock for {LOCK_TIMEOUT_S:g} s") from exc
    except OSError as exc:  # read-only cache directory: still give the table, just do not store it
        log.warning("cache directory %s is not writable (%s); building the table without caching", path.parent, exc)
        return _build(device, spec, path, store=False)
    try:
        _write_holder(holder)
        for tmp in _orphans(path.parent, spec.identity):  # we hold the lock: no writer of ours is alive
            tmp.unlink(missing_ok=True)
        table = _try_load(path, spec, warned, device)  # another process may have built it meanwhile
        if table is not None:
            return table
        return _build(device, spec, path, store=True)
    finally:
        holder.unlink(missing_ok=True)
        lock.release()


def _write_holder(holder: Path) -> None:
    """Record this process as the lock's holder (best effort: the pid only feeds a message)."""
    try:
        holder.write_text(f"{os.getpid()}\n", encoding="ascii")
    except OSError:
        pass


def _holder_pid(holder: Path) -> str:
    try:
        text = holder.read_text(encoding="ascii").strip()
    except (OSError, UnicodeDecodeError):
        return "unknown"
    return text if text.isdigit() else "unknown"


def _build(device: Device, spec: TableSpec, path: Path, store: bool) -> KemTable:
    log.info("building k_em table %s (%s, quadrature %d, %d points)", path.name, spec.method,
             spec.quadrature, spec.points)
    built = build_table(device, spec=spec)
    stored: Path | None = None
    if store:
        try:
            stored = write_table_file(built, path)
        except OSError as exc:  # full disk, read-only file system, quota
            log.warning("cannot write cache file %s (%s); the table is used from memory without caching",
                        path, exc.strerror or exc)
    checksum = arrays_checksum(built.z_m, built.kem_N_per_A, built.dkem_dz_N_per_A_m, built.flux_Wb)
    meta = {**built.meta, CHECKSUM_ATTR: checksum, KEY_ATTR: geometry_key(built.meta, checksum)}
    return KemTable(built.z_m, built.kem_N_per_A, built.dkem_dz_N_per_A_m, built.flux_Wb, meta, stored)


@dataclass(frozen=True)
class CacheEntry:
    """One file of the cache directory: path, size, validity and (when valid) its metadata."""

    path: Path
    size_bytes: int
    valid: bool
    meta: dict[str, Any]
    message: str = ""


def list_tables(cache_dir: str | os.PathLike | None = None) -> list[CacheEntry]:
    """All ``kem_*.h5`` files of the cache directory, validated (sorted by name); orphan temporaries removed."""
    d = resolve_cache_dir(cache_dir)
    _remove_orphans(d)
    out = []
    for p in sorted(d.glob(f"{FILE_PREFIX}*{FILE_SUFFIX}")):
        try:
            size = p.stat().st_size
        except OSError:  # removed meanwhile by another process
            continue
        try:
            tab = _read(p, None)
            out.append(CacheEntry(p, size, True, tab.meta))
        except _InvalidCacheFile as exc:
            out.append(CacheEntry(p, size, False, {}, str(exc)))
    return out


def _is_fwnav_table(path: Path) -> bool:
    """True if ``path`` is an HDF5 file carrying a table's schema and checksum attributes (any schema version)."""
    try:
        with h5py.File(path, "r") as f:
            return "schema_version" in f.attrs and CHECKSUM_ATTR in f.attrs
    except (OSError, KeyError, ValueError, TypeError, RuntimeError):
        return False


def clear_tables(cache_dir: str | os.PathLike | None = None) -> int:
    """Remove the table, lock and temporary files of the cache directory; returns how many tables were removed.

    A ``kem_*.h5`` file that is not an HDF5 table written by fwnav (no schema and checksum attributes)
    is kept and logged: the tool never deletes a file it did not write, and ``--cache-dir`` may be a
    folder of the user's.

    Raises
    ------
    InputError
        A file cannot be removed (read-only cache directory); the files already removed stay removed.
    """
    d = resolve_cache_dir(cache_dir)
    n = 0
    for p in sorted(d.glob(f"{FILE_PREFIX}*")):
        if not p.name.endswith((FILE_SUFFIX, LOCK_SUFFIX, TMP_SUFFIX, LOCK_SUFFIX + HOLDER_SUFFIX)):
            continue
        if p.name.endswith(FILE_SUFFIX) and not _is_fwnav_table(p):
            log.warning("cache directory %s: kept %s, which is not a k_em table written by fwnav", d, p.name)
            continue
        try:
            p.unlink(missing_ok=True)
        except OSError as exc:
            raise InputError(f"cache directory {d}: cannot remove {p.name} ({exc.strerror or exc}); "
                             f"{n} table file(s) removed before it") from exc
        n += p.name.endswith(FILE_SUFFIX)
    return n
