"""Edge: evaluate designs on Dask, storing each finished chunk in DIR/chunks/ (resumable).

:class:`Engine` owns a Dask client (a ``distributed.LocalCluster`` of one single-threaded process
per core by default, or ``scheduler="tcp://host:8786"``; ``workers=0`` evaluates in this process)
and a chunk store. ``Engine.evaluate(ids)`` returns the rows of those design ids: ids already
stored (this run or an interrupted one) are read back, the others are split into chunks of
``chunk_size`` ids, sent to the workers and written to ``DIR/chunks/chunk_NNNNNN.csv`` as they
arrive (atomic rename: a killed run leaves only whole chunks). Each design's numbers depend only
on the design and the space, and the CSV round trip is exact, so the results are bit-identical
whatever the number of workers or the interruptions.
"""

from __future__ import annotations

import json
import logging
import os
import signal
import sys
import time
from pathlib import Path

import numpy as np

from fwnav._interrupt import check_interrupt
from fwnav._outputs import write_text, writing
from fwnav.design.csvfile import CHUNK_SCHEMA_VERSION, concat, read_csv, table_digest, take, write_csv
from fwnav.design.evaluate import KERNEL_BATCH, DesignTable, evaluate_ids
from fwnav.design.space import DesignSpace, SpaceError

__all__ = ["Engine", "MANIFEST", "default_workers", "usable_cores", "SMALL_MACHINE_CORES", "SMALL_SPACE_DESIGNS",
           "DASK_LOGGERS"]

MANIFEST = "run.json"
CHUNK_DIR = "chunks"
# The in-process default: fresh Dask workers cost ~18 s to start (and each loads the kernels), so a
# local cluster pays only with more than two cores and a space that keeps them busy for longer than
# that (~100 000 designs at a few thousand designs/s per core). On 2 cores it was 2.6x slower.
SMALL_MACHINE_CORES = 2
SMALL_SPACE_DESIGNS = 100_000
DASK_TASK_DESIGNS = 2 * KERNEL_BATCH   # designs per Dask task: the bar moves per task, not per chunk
PROGRESS_INTERVAL_S = 0.5              # at most ~2 bar updates per second
DASK_LOGGERS = ("distributed", "dask", "tornado", "bokeh")
_SILENT = logging.CRITICAL + 1


def usable_cores() -> int:
    """Cores this process may run on (its CPU affinity, which a container or taskset narrows)."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def default_workers(designs: int, cores: int | None = None) -> int:
    """Local cluster size when --workers is not given: 0 (in this process) on a machine of at most
    :data:`SMALL_MACHINE_CORES` usable cores or for at most :data:`SMALL_SPACE_DESIGNS` designs, else the cores."""
    cores = usable_cores() if cores is None else cores
    return 0 if cores <= SMALL_MACHINE_CORES or designs <= SMALL_SPACE_DESIGNS else cores


def _evaluate_chunk(space: DesignSpace, ids: np.ndarray) -> DesignTable:
    # module-level so Dask workers import it by name
    return evaluate_ids(space, ids)


CLUSTER_START_TIMEOUT_S = 120.0


class _ClusterProcess:
    """A local cluster in a child process of its own session (:mod:`fwnav.design._cluster`)."""

    def __init__(self, workers: int, dashboard: bool, quiet: bool) -> None:
        import selectors
        import subprocess

        self.proc = subprocess.Popen(
            [sys.executable, "-m", "fwnav.design._cluster", str(workers), str(int(dashboard)), str(int(quiet))],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL if quiet else None, text=True,
            start_new_session=True)
        sel = selectors.DefaultSelector()
        sel.register(self.proc.stdout, selectors.EVENT_READ)
        t0 = time.perf_counter()
        try:
            while not sel.select(timeout=0.1):     # a Ctrl-C (recorded) ends the wait within 0.1 s
                check_interrupt()
                if self.proc.poll() is not None or time.perf_counter() - t0 > CLUSTER_START_TIMEOUT_S:
                    raise SpaceError(f"--workers {workers}: the local Dask cluster did not start "
                                     f"(exit {self.proc.poll()}); use --workers 0 to run in this process")
            line = self.proc.stdout.readline().split()
        except BaseException:
            self.close()
            raise
        finally:
            sel.close()
        if not line:
            self.close()
            raise SpaceError(f"--workers {workers}: the local Dask cluster did not start; use --workers 0")
        self.address = line[0]
        self.dashboard_link = line[1] if len(line) > 1 else None

    def close(self) -> None:
        import subprocess

        try:
            self.proc.stdin.close()          # the cluster closes itself
            self.proc.wait(timeout=20)
        except (OSError, subprocess.TimeoutExpired):
            os.killpg(self.proc.pid, signal.SIGTERM)
            self.proc.wait()
        finally:
            self.proc.stdout.close()


def _silence_dask(level: int) -> None:
    for name in DASK_LOGGERS:
        logging.getLogger(name).setLevel(level)


class Engine:
    """Chunked, resumable evaluation of design ids (use as a context manager).

    Parameters
    ----------
    space : DesignSpace
        The space (its fingerprint guards the chunk store).
    out_dir : str or Path
        Output directory; chunks go to ``out_dir/chunks``.
    scheduler : str, optional
        Address of a running Dask scheduler (``tcp://host:8786``); default a local cluster.
    workers : int, optional
        Local cluster size (default: :func:`default_workers`); 0 = no cluster, in this process.
    progress : bool
        Show a tqdm bar with designs/s on stderr.
    expected_total : int, optional
        Length of the progress bar (designs this run will ask for).
    quiet : bool
        Silence Dask's logs entirely (else only its errors are shown).
    dashboard : bool
        Start the Dask dashboard of a local cluster (its address is logged).
    """

    def __init__(self, space: DesignSpace, out_dir, scheduler: str | None = None, workers: int | None = None,
                 progress: bool = False, expected_total: int | None = None, quiet: bool = False,
                 dashboard: bool = False) -> None:
        self.space = space
        self.out_dir = Path(out_dir)
        self.scheduler = scheduler
        self.workers = default_workers(expected_total or space.size) if workers is None else int(workers)
        if self.workers < 0:
            raise SpaceError(f"--workers: expected an integer >= 0, got {workers}")
        self.progress = progress
        self.quiet = quiet
        self.dashboard = dashboard
        self.expected_total = expected_total
        self.evaluated = 0
        self.reused = 0
        self.elapsed_s = 0.0
        self._client = None
        self._cluster = None
        self._bar = None
        self._tables: list[DesignTable] = []
        self._row: dict[int, tuple[int, int]] = {}
        self._seq = 0
        self._all = None
        self._offsets = None

    # -- store -------------------------------------------------------------------------------
    @property
    def chunk_dir(self) -> Path:
        return self.out_dir / CHUNK_DIR

    def _header(self) -> str:
        return f"fwnav design chunk, schema_version {CHUNK_SCHEMA_VERSION}, space {self.space.fingerprint()}"

    def _open_store(self) -> None:
        with writing("--out", self.chunk_dir):
            self.chunk_dir.mkdir(parents=True, exist_ok=True)
        manifest = self.out_dir / MANIFEST
        mine = {"schema_version": CHUNK_SCHEMA_VERSION, "space_fingerprint": self.space.fingerprint(),
                "space_source": self.space.source}
        if manifest.is_file():
            try:
                theirs = json.loads(manifest.read_text(encoding="utf-8"))
            except (OSError, ValueError) as exc:
                raise SpaceError(f"{manifest}: unreadable run manifest ({exc}); remove {self.out_dir} or use another --out") from exc
            if theirs.get("space_fingerprint") != mine["space_fingerprint"] or \
                    theirs.get("schema_version") != CHUNK_SCHEMA_VERSION:
                raise SpaceError(f"{self.out_dir}: holds the results of another design space "
                                 f"({theirs.get('space_source')}); use another --out, or --fresh to discard them")
        else:
            write_text("--out", manifest, json.dumps(mine, indent=2))
        for tmp in self.chunk_dir.glob("*.tmp"):
            tmp.unlink()  # a write that was interrupted before its rename
        for path in sorted(self.chunk_dir.glob("chunk_*.csv")):
            table, header = read_csv(path)
            mine, _, digest = (header or "").partition(", sha256 ")
            if mine != self._header():
                raise SpaceError(f"{path}: chunk of another space or format ({header!r}); use --fresh")
            if digest != table_digest(table, self.space.fingerprint()):
                raise SpaceError(f"{path}: the rows do not match the chunk's sha256 (the file was edited or damaged); "
                                 f"remove it to recompute its designs, or use --fresh")
            self._add(table)
            self._seq = max(self._seq, int(path.stem.split("_")[1]) + 1)

    def _add(self, table: DesignTable) -> None:
        t = len(self._tables)
        self._tables.append(table)
        self._all = None
        for k, i in enumerate(table.columns["design_id"]):
            self._row.setdefault(int(i), (t, k))

    def stored(self) -> DesignTable:
        """Every design stored so far, one row per id, sorted by id."""
        ids = np.array(sorted(self._row), dtype=np.int64)
        return self._rows(ids)

    def _rows(self, ids: np.ndarray) -> DesignTable:
        if self._all is None:
            self._all = concat(self._tables)
            self._offsets = np.cumsum([0] + [len(t) for t in self._tables])
        pos = np.array([self._offsets[t] + k for t, k in (self._row[int(i)] for i in ids)], dtype=np.int64)
        return take(self._all, pos)

    # -- execution ---------------------------------------------------------------------------
    def __enter__(self) -> Engine:
        self._open_store()
        return self

    def _start_bar(self) -> None:
        # after the cluster is up, so the rate is designs/s of evaluation, not of cluster start-up
        if self.progress and self._bar is None:
            from tqdm import tqdm

            self._bar = tqdm(total=self.expected_total, unit="designs", file=sys.stderr, dynamic_ncols=True,
                             desc="evaluating", smoothing=0.1, mininterval=PROGRESS_INTERVAL_S)

    def __exit__(self, exc_type, exc, tb) -> None:
        if self._bar is not None:
            self._bar.close()
        if exc_type is not None and issubclass(exc_type, KeyboardInterrupt):
            _silence_dask(_SILENT)     # an interrupted shutdown logs the workers' ends: never a traceback
        for closing in (self._client, self._cluster):
            if closing is None:
                continue
            try:
                closing.close()
            except Exception:  # noqa: BLE001 - already ending on an interrupt or an error of the run
                if exc_type is None:
                    raise

    def _connect(self):
        if self._client is not None or (self.workers == 0 and self.scheduler is None):
            return self._client
        import distributed  # noqa: F401 - its import sets its loggers' levels: set ours after it
        from distributed import Client

        _silence_dask(_SILENT if self.quiet else logging.ERROR)
        if self.scheduler is not None:
            try:
                self._client = Client(self.scheduler, timeout="20s")
            except (OSError, TimeoutError, ValueError) as exc:
                raise SpaceError(f"--scheduler {self.scheduler}: cannot connect ({exc})") from exc
        else:
            self._cluster = _ClusterProcess(self.workers, self.dashboard, self.quiet)
            self._client = Client(self._cluster.address, timeout="20s")
            if self.dashboard:
                logging.getLogger("fwnav").info("Dask dashboard: %s", self._cluster.dashboard_link)
        return self._client

    def evaluate(self, ids) -> DesignTable:
        """Rows of these design ids, in this order (stored ones reused, the rest computed and stored)."""
        ids = np.asarray(ids, dtype=np.int64)
        unique = np.unique(ids)
        missing = np.array([i for i in unique if int(i) not in self._row], dtype=np.int64)
        self.reused += int(unique.size - missing.size)
        if missing.size:
            self._connect()
        self._start_bar()
        if self._bar is not None and unique.size > missing.size:
            self._bar.update(int(unique.size - missing.size))
        if missing.size:
            t0 = time.perf_counter()
            client = self._connect()
            # a stored chunk per chunk_size designs in this process, per Dask task on a cluster: smaller
            # tasks move the bar (each design's numbers depend on the design only, so no bit changes)
            size = self.space.search.chunk_size if client is None else min(self.space.search.chunk_size,
                                                                             DASK_TASK_DESIGNS)
            chunks = [missing[lo:lo + size] for lo in range(0, missing.size, size)]
            if client is None:
                tick = None if self._bar is None else self._bar.update
                for c in chunks:
                    check_interrupt()
                    self._store(evaluate_ids(self.space, c, on_batch=tick), counted=tick is not None)
            else:
                self._gather(client, chunks)
            self.elapsed_s += time.perf_counter() - t0
        return self._rows(ids)

    def _gather(self, client, chunks) -> None:
        """Submit the chunks and store each as it arrives, polling so that a recorded Ctrl-C
        (:func:`fwnav._interrupt.deferred_interrupt`) ends the wait within a tenth of a second."""
        from distributed import as_completed

        space_f = client.scatter(self.space, broadcast=True)
        done = as_completed([client.submit(_evaluate_chunk, space_f, c, pure=False) for c in chunks])
        while not done.is_empty():
            check_interrupt()
            if not done.has_ready():
                time.sleep(0.1)
                continue
            for fut in done.next_batch(block=False):
                try:
                    table = fut.result()
                except Exception:
                    check_interrupt()     # a worker that a Ctrl-C ended: the interrupt, not its error
                    raise
                self._store(table)
                fut.release()

    def _store(self, table: DesignTable, counted: bool = False) -> None:
        path = self.chunk_dir / f"chunk_{self._seq:06d}.csv"
        with writing("--out", path):        # a full disk: one clear error; the chunks so far stay whole
            write_csv(table, path, header=f"{self._header()}, sha256 {table_digest(table, self.space.fingerprint())}")
        self._seq += 1
        self._add(table)
        self.evaluated += len(table)
        if self._bar is not None and not counted:
            self._bar.update(len(table))
