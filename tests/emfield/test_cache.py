"""emfield.cache: hit without field computation, invalidation, corruption, concurrency, directory choice."""

from __future__ import annotations

import errno
import hashlib
import logging
import multiprocessing as mp
import os
import shutil
import stat
import subprocess
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

import emfield.cache as cache
import emfield.coupling as coupling
import emfield.field as field
import emfield.table as table_mod
from emfield import Coil, Device, InputError, get_table, paper_prototype, read_table_file
from emfield.table import table_spec

POINTS = 201  # small grid: these tests are about files, not accuracy
ARGS = {"method": "per_turn", "quadrature": 2, "z_range_m": (-3e-3, 3e-3), "points": POINTS}


def _forbid_field(monkeypatch):
    def boom(*a, **k):
        raise AssertionError("a field was computed on a cache hit")

    monkeypatch.setattr(coupling, "magnet_field_rz", boom)
    monkeypatch.setattr(field, "magnet_field_xyz", boom)
    monkeypatch.setattr(table_mod, "compute_coupling", boom)
    monkeypatch.setattr(cache, "build_table", boom)


def _files(d: Path):
    return sorted(p.name for p in d.iterdir())


def test_hit_loads_without_computing_a_field(tmp_path, monkeypatch):
    first = get_table(paper_prototype(), cache_dir=tmp_path, **ARGS)
    assert first.path is not None and first.path.parent == tmp_path and first.path.exists()
    _forbid_field(monkeypatch)
    second = get_table(paper_prototype(), cache_dir=tmp_path, **ARGS)
    assert second.path == first.path
    for name in ("z_m", "kem_N_per_A", "dkem_dz_N_per_A_m", "flux_Wb"):
        np.testing.assert_array_equal(getattr(second, name), getattr(first, name))
    assert second.meta["identity"] == first.meta["identity"]
    assert second.meta["created_utc"] == first.meta["created_utc"]


def test_file_layout(tmp_path):
    tab = get_table(paper_prototype(), cache_dir=tmp_path, **ARGS)
    spec = table_spec(paper_prototype(), **ARGS)
    assert tab.path.name == f"kem_{spec.identity}.h5"
    with h5py.File(tab.path, "r") as f:
        assert set(f.keys()) == {"z_m", "kem_N_per_A", "dkem_dz_N_per_A_m", "flux_Wb"}
        for key in ("schema_version", "method", "quadrature", "magpylib_version", "created_utc", "geometry_json"):
            assert key in f.attrs
    assert not [n for n in _files(tmp_path) if n.endswith(".tmp")]


def test_invalidation_new_geometry_method_grid_schema(tmp_path, monkeypatch):
    dev = paper_prototype()
    base = get_table(dev, cache_dir=tmp_path, **ARGS)
    other_dev = Device(magnet=dev.magnet, coil=Coil(1.0e-3, 60e-6, 6, 1))
    paths = {
        get_table(other_dev, cache_dir=tmp_path, **ARGS).path,
        get_table(dev, cache_dir=tmp_path, **{**ARGS, "method": "sliding_average"}).path,
        get_table(dev, cache_dir=tmp_path, **{**ARGS, "quadrature": 1}).path,
        get_table(dev, cache_dir=tmp_path, **{**ARGS, "points": POINTS + 2}).path,
    }
    assert base.path not in paths and len(paths) == 4
    assert not np.array_equal(get_table(other_dev, cache_dir=tmp_path, **ARGS).kem_N_per_A, base.kem_N_per_A)
    # A new schema version names a new file and rejects the old one even under the old name.
    monkeypatch.setattr(table_mod, "SCHEMA_VERSION", 99)
    monkeypatch.setattr(cache, "SCHEMA_VERSION", 99)
    new = get_table(dev, cache_dir=tmp_path, **ARGS)
    assert new.path != base.path and new.meta["schema_version"] == 99
    with pytest.raises(InputError, match=f"schema_version {base.meta['schema_version']}, expected 99"):
        read_table_file(base.path)


def _damage_truncate(p: Path):
    data = p.read_bytes()
    p.write_bytes(data[: len(data) // 2])


def _damage_garbage(p: Path):
    p.write_bytes(b"this is not an HDF5 file\n" * 50)


def _damage_foreign(p: Path):
    p.unlink()
    with h5py.File(p, "w") as f:
        f.create_dataset("x", data=np.arange(3.0))


def _damage_nan(p: Path):
    with h5py.File(p, "r+") as f:
        f["kem_N_per_A"][5] = np.nan


def _damage_shape(p: Path):
    with h5py.File(p, "r+") as f:
        del f["flux_Wb"]
        f.create_dataset("flux_Wb", data=np.zeros(7))


def _damage_identity(p: Path):
    with h5py.File(p, "r+") as f:
        f.attrs["identity"] = "0123456789abcdef0123"


def _damage_empty(p: Path):
    p.write_bytes(b"")


def _damage_scaled(p: Path):
    """Structurally valid, every check but the checksum passes: k_em and its slope x10."""
    with h5py.File(p, "r+") as f:
        f["kem_N_per_A"][...] = 10.0 * f["kem_N_per_A"][()]
        f["dkem_dz_N_per_A_m"][...] = 10.0 * f["dkem_dz_N_per_A_m"][()]


def _damage_no_checksum(p: Path):
    with h5py.File(p, "r+") as f:
        del f.attrs["arrays_sha256"]


@pytest.mark.parametrize("damage", [_damage_truncate, _damage_garbage, _damage_foreign, _damage_nan, _damage_shape,
                                    _damage_identity, _damage_empty, _damage_scaled, _damage_no_checksum])
def test_corrupted_file_is_reported_once_and_rebuilt(tmp_path, caplog, damage):
    good = get_table(paper_prototype(), cache_dir=tmp_path, **ARGS)
    damage(good.path)
    with caplog.at_level(logging.WARNING, logger="emfield.cache"):
        again = get_table(paper_prototype(), cache_dir=tmp_path, **ARGS)
    invalid = [r for r in caplog.records if "invalid" in r.getMessage() and "rebuilt" in r.getMessage()]
    assert len(invalid) == 1  # once, not once before and once under the lock
    assert again.path == good.path
    np.testing.assert_array_equal(again.kem_N_per_A, good.kem_N_per_A)
    reread = read_table_file(good.path)  # the file on disk is valid again
    np.testing.assert_array_equal(reread.flux_Wb, good.flux_Wb)


def test_read_table_file_rejects_foreign(tmp_path):
    p = tmp_path / "foreign.h5"
    with h5py.File(p, "w") as f:
        f.attrs["schema_version"] = 1
    with pytest.raises(InputError, match="not a valid fwnav k_em table"):
        read_table_file(p)


def _child_build(cache_dir: str, counter: str, barrier) -> None:
    original = cache.build_table

    def slow_counted_build(*a, **k):
        with open(counter, "a") as fh:
            fh.write("build\n")
        time.sleep(0.3)  # widen the window so the other process really waits on the lock
        return original(*a, **k)

    cache.build_table = slow_counted_build
    barrier.wait()
    tab = get_table(paper_prototype(), cache_dir=cache_dir, **ARGS)
    assert tab.path is not None


@pytest.mark.slow
def test_two_processes_build_once_and_end_with_one_valid_file(tmp_path):
    # spawn, not fork: the test process may already run numba's parallel threading layer (sweeps
    # with prange), which a forked child cannot use safely; real separate processes are what we test.
    ctx = mp.get_context("spawn")
    counter = tmp_path / "builds.txt"
    cdir = tmp_path / "cache"
    barrier = ctx.Barrier(2)
    procs = [ctx.Process(target=_child_build, args=(str(cdir), str(counter), barrier)) for _ in range(2)]
    for p in procs:
        p.start()
    for p in procs:
        p.join(timeout=120)
    assert [p.exitcode for p in procs] == [0, 0]
    tables = [n for n in _files(cdir) if n.endswith(".h5")]
    assert len(tables) == 1
    assert not [n for n in _files(cdir) if n.endswith(".tmp")]
    tab = read_table_file(cdir / tables[0], table_spec(paper_prototype(), **ARGS))
    assert np.all(np.isfinite(tab.kem_N_per_A))
    assert counter.read_text().count("build") == 1  # the second process loaded the first one's file


def test_cache_dir_resolution(tmp_path, monkeypatch):
    explicit = tmp_path / "explicit"
    assert cache.resolve_cache_dir(explicit) == explicit and explicit.is_dir()
    monkeypatch.setenv("FWNAV_CACHE", str(tmp_path / "env"))
    assert cache.resolve_cache_dir() == tmp_path / "env"
    monkeypatch.delenv("FWNAV_CACHE")
    repo = cache._repo_cache_dir()
    if repo is not None:  # running from the source tree
        assert (repo.parent / "pyproject.toml").is_file()
        assert cache.resolve_cache_dir() == repo
    monkeypatch.setattr(cache, "_repo_cache_dir", lambda: None)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache.resolve_cache_dir() == tmp_path / "xdg" / "fwnav"
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(InputError, match="cache directory"):
        cache.resolve_cache_dir(blocker / "sub")


def test_unwritable_cache_dir_still_gives_the_table(tmp_path, monkeypatch, caplog):
    def refuse(*a, **k):
        raise PermissionError("read-only file system")

    monkeypatch.setattr(cache, "write_table_file", refuse)
    with caplog.at_level(logging.WARNING, logger="emfield.cache"):
        tab = get_table(paper_prototype(), cache_dir=tmp_path, **ARGS)
    assert tab.path is None and np.all(np.isfinite(tab.kem_N_per_A))
    assert any("without caching" in r.getMessage() for r in caplog.records)


def test_list_and_clear(tmp_path):
    get_table(paper_prototype(), cache_dir=tmp_path, **ARGS)
    get_table(paper_prototype(), cache_dir=tmp_path, **{**ARGS, "quadrature": 1})
    (tmp_path / "kem_bogus.h5").write_bytes(b"junk")
    entries = cache.list_tables(tmp_path)
    assert [e.valid for e in entries].count(True) == 2 and [e.valid for e in entries].count(False) == 1
    with h5py.File(tmp_path / "kem_users.h5", "w") as f:  # the user's own HDF5 file, not a table
        f.create_dataset("x", data=np.arange(3.0))
    users = (tmp_path / "kem_users.h5").read_bytes()
    assert cache.clear_tables(tmp_path) == 2
    # only the files fwnav wrote go; the junk and the user's HDF5 file stay byte for byte
    assert sorted(n for n in os.listdir(tmp_path) if n.startswith("kem_")) == ["kem_bogus.h5", "kem_users.h5"]
    assert (tmp_path / "kem_bogus.h5").read_bytes() == b"junk"
    assert (tmp_path / "kem_users.h5").read_bytes() == users


def test_checksum_is_of_the_arrays_and_detects_a_single_changed_value(tmp_path):
    tab = get_table(paper_prototype(), cache_dir=tmp_path, **ARGS)
    with h5py.File(tab.path, "r") as f:
        stored = f.attrs["arrays_sha256"]
    h = hashlib.sha256()  # the documented recipe, written out independently
    for name in ("z_m", "kem_N_per_A", "dkem_dz_N_per_A_m", "flux_Wb"):
        a = np.ascontiguousarray(getattr(tab, name), "<f8")
        h.update(a.size.to_bytes(8, "little") + a.tobytes())
    assert stored == h.hexdigest()
    with h5py.File(tab.path, "r+") as f:
        f["flux_Wb"][3] = np.nextafter(f["flux_Wb"][3], np.inf)
    with pytest.raises(InputError, match="checksum"):
        read_table_file(tab.path)


def _enospc(*a, **k):
    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


def test_disk_full_warns_keeps_the_table_in_memory_and_leaves_nothing(tmp_path, monkeypatch, caplog):
    monkeypatch.setattr(cache.os, "write", _enospc)
    with caplog.at_level(logging.WARNING, logger="emfield.cache"):
        tab = get_table(paper_prototype(), cache_dir=tmp_path, **ARGS)
    assert tab.path is None and np.all(np.isfinite(tab.kem_N_per_A)) and tab.points == POINTS
    assert any("No space left on device" in r.getMessage() and "from memory" in r.getMessage()
               for r in caplog.records)
    assert not [n for n in _files(tmp_path) if n.endswith((".h5", ".tmp"))]
    monkeypatch.undo()
    stored = get_table(paper_prototype(), cache_dir=tmp_path, **ARGS)  # space again: stored, same numbers
    np.testing.assert_array_equal(stored.kem_N_per_A, tab.kem_N_per_A)


@pytest.fixture
def full_tmpfs(tmp_path):
    """A 1 MiB tmpfs with 24 KiB left: a table file starts to be written, then ENOSPC (needs root)."""
    mnt = tmp_path / "full"
    mnt.mkdir()
    if shutil.which("mount") is None or subprocess.run(["mount", "-t", "tmpfs", "-o", "size=1m", "tmpfs", str(mnt)],
                                                         capture_output=True).returncode != 0:
        pytest.skip("cannot mount a tmpfs here (needs root)")
    try:
        (mnt / "fill").write_bytes(b"\0" * (1000 * 1024))
        yield mnt
    finally:
        subprocess.run(["umount", str(mnt)], check=False)


@pytest.mark.slow
def test_real_full_disk_in_a_child_process(full_tmpfs):
    """The whole CLI on a really full file system: the table is printed, one warning, exit 0."""
    env = {**os.environ, "FWNAV_CACHE": str(full_tmpfs)}
    proc = subprocess.run([os.sys.executable, "-m", "fwnav.cli", "table", "build", "--quadrature", "1"],
                          capture_output=True, text=True, env=env, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "k_em at rest" in proc.stdout and "in memory only" in proc.stdout
    assert "No space left on device" in proc.stderr and "Traceback" not in proc.stderr
    assert not [p for p in full_tmpfs.iterdir() if p.name.endswith((".h5", ".tmp"))]


def test_cache_files_are_shareable_0644(tmp_path):
    old = os.umask(0o022)
    try:
        tab = get_table(paper_prototype(), cache_dir=tmp_path, **ARGS)
    finally:
        os.umask(old)
    assert stat.S_IMODE(tab.path.stat().st_mode) == 0o644


def test_orphan_temporaries_are_removed_unless_their_writer_is_alive(tmp_path):
    spec = table_spec(paper_prototype(), **ARGS)
    mine = tmp_path / f"kem_{spec.identity}.h5.dead01.tmp"      # a killed writer of this table
    other = tmp_path / "kem_0123456789abcdef0123.h5.dead02.tmp"  # of another table, lock free
    busy = tmp_path / "kem_fedcba9876543210fedc.h5.live03.tmp"   # of a table whose writer is alive
    for p in (mine, other, busy):
        p.write_bytes(b"partial")
    get_table(paper_prototype(), cache_dir=tmp_path, **ARGS)
    assert not mine.exists() and other.exists()
    from filelock import FileLock

    with FileLock(str(tmp_path / "kem_fedcba9876543210fedc.h5.lock")):
        cache.list_tables(tmp_path)
        assert not other.exists() and busy.exists()
    cache.list_tables(tmp_path)
    assert not busy.exists()


def test_clear_on_a_read_only_cache_is_one_clear_error(tmp_path, monkeypatch):
    get_table(paper_prototype(), cache_dir=tmp_path, **ARGS)

    def refuse(self, missing_ok=False):
        raise PermissionError(errno.EROFS, os.strerror(errno.EROFS), str(self))

    monkeypatch.setattr(Path, "unlink", refuse)
    with pytest.raises(InputError, match=r"cache directory .*: cannot remove kem_.*Read-only file system"):
        cache.clear_tables(tmp_path)


def test_a_held_lock_is_announced_with_the_holders_pid(tmp_path, monkeypatch, caplog):
    """After LOCK_NOTICE_S of waiting, one line names the other builder's pid; then the wait goes on."""
    import threading

    from filelock import FileLock

    monkeypatch.setattr(cache, "LOCK_NOTICE_S", 0.05)
    def build(device, spec, path, store):      # while it holds the lock, this process is the named holder
        return "built under the lock", int(Path(str(path) + cache.LOCK_SUFFIX + cache.HOLDER_SUFFIX).read_text())

    monkeypatch.setattr(cache, "_build", build)
    spec = table_spec(paper_prototype(), **ARGS)
    path = cache.table_path(spec, tmp_path)
    taken, announced = threading.Event(), threading.Event()

    class Announced(logging.Handler):
        def emit(self, record):
            if "waiting for another fwnav" in record.getMessage():
                announced.set()

    def other_builder():            # one thread takes, holds and releases the lock (filelock is per thread)
        with FileLock(str(path) + cache.LOCK_SUFFIX, timeout=5):
            Path(str(path) + cache.LOCK_SUFFIX + cache.HOLDER_SUFFIX).write_text("4242\n")
            taken.set()
            announced.wait(30)      # held until the waiter has said so, however slow the machine

    handler = Announced()
    logging.getLogger("emfield.cache").addHandler(handler)
    thread = threading.Thread(target=other_builder)
    thread.start()
    assert taken.wait(5)
    try:
        with caplog.at_level(logging.WARNING, logger="emfield.cache"):
            got = cache._get(paper_prototype(), spec, path)   # the build itself is not what this tests
    finally:
        announced.set()
        thread.join()
        logging.getLogger("emfield.cache").removeHandler(handler)
    waits = [r.getMessage() for r in caplog.records if "waiting for another fwnav" in r.getMessage()]
    assert waits == ["waiting for another fwnav building the same table (pid 4242)…"]
    assert got == ("built under the lock", os.getpid())
    assert not Path(str(path) + cache.LOCK_SUFFIX + cache.HOLDER_SUFFIX).exists()


@pytest.mark.parametrize("rekey", [False, True], ids=["checksum recomputed", "checksum and key recomputed"])
def test_edited_arrays_with_recomputed_checksums_are_rebuilt(tmp_path, caplog, rekey):
    """k_em x10 with arrays_sha256 (and even the geometry key) recomputed: never used."""
    dev = paper_prototype()
    good = get_table(dev, cache_dir=tmp_path, **ARGS)
    path = good.path
    with h5py.File(path, "r+") as f:
        f["kem_N_per_A"][...] = 10 * f["kem_N_per_A"][...]
        arrays = [f[name][()] for name in cache.DATASETS]
        f.attrs[cache.CHECKSUM_ATTR] = cache.arrays_checksum(*arrays)
        if rekey:
            meta = {k: cache._attr(v) for k, v in f.attrs.items()}
            f.attrs[cache.KEY_ATTR] = cache.geometry_key(meta, f.attrs[cache.CHECKSUM_ATTR])
    cache._LOADED.clear()
    with caplog.at_level(logging.WARNING, logger="emfield.cache"):
        again = get_table(dev, cache_dir=tmp_path, **ARGS)
    why = "recomputed from the device" if rekey else "geometry key"
    assert [r for r in caplog.records if why in r.getMessage()], [r.getMessage() for r in caplog.records]
    np.testing.assert_array_equal(again.kem_N_per_A, good.kem_N_per_A)   # rebuilt, not the edited file
    with h5py.File(path, "r") as f:                                   # and the file was replaced
        assert f.attrs[cache.KEY_ATTR] == cache.geometry_key({k: cache._attr(v) for k, v in f.attrs.items()},
                                                             cache._attr(f.attrs[cache.CHECKSUM_ATTR]))


def test_a_file_without_the_geometry_key_is_used_when_its_point_agrees(tmp_path, caplog):
    """Files of an older fwnav have no key: used as they are (not a rebuild of every cache)."""
    dev = paper_prototype()
    path = get_table(dev, cache_dir=tmp_path, **ARGS).path
    with h5py.File(path, "r+") as f:
        del f.attrs[cache.KEY_ATTR]
    cache._LOADED.clear()
    caplog.clear()
    with caplog.at_level(logging.INFO, logger="emfield.cache"):
        tab = get_table(dev, cache_dir=tmp_path, **ARGS)
    assert not [r.getMessage() for r in caplog.records if r.name == "emfield.cache"] and tab.path == path
    with h5py.File(path, "r") as f:
        assert cache.KEY_ATTR not in f.attrs                 # loaded, not rebuilt
