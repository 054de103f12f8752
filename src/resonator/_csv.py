"""Edge: the one CSV writer of the result tables, and the file write that leaves no half-file.

A table is a mapping of column name (unit in the name) to a column of values. Each column is
formatted in one pass over all its cells (no per-row Python code: harmonic-balance sweeps of
1e5 rows are written), text cells are quoted where the csv module's reader needs it, and the file
is built next to its target and renamed onto it, so it appears complete or not at all.

The column names of the files that :mod:`resonator.diagnosis.measured` reads back as data are
defined here, next to the writer, so the writers and the reader share them.
"""

from __future__ import annotations

import os
import tempfile
from contextlib import contextmanager
from itertools import chain
from pathlib import Path
from typing import Iterable, Iterator, Mapping

import numpy as np

__all__ = ["SWEEP_COLUMNS", "TIME_SERIES_COLUMNS", "REPR", "csv_text", "write_csv", "atomic_write_text",
           "atomic_path", "umask"]

# A frequency sweep: frequency, the drive level, the response, then the optional columns.
SWEEP_COLUMNS = ("frequency_Hz", "current_rms_A", "amplitude_m", "sweep", "phase_rad", "offset_m", "converged")
# A driven time series: time, drive current, coil voltage, displacement.
TIME_SERIES_COLUMNS = ("time_s", "current_A", "voltage_V", "displacement_m")

REPR = "%r"                 # shortest text that reads back to the same double
_QUOTE = (",", '"', "\n", "\r")


def _default_format(values: np.ndarray) -> str:
    kind = values.dtype.kind
    if kind == "f":
        return REPR
    if kind in "iub":
        return "%d"
    return "%s"


def _column(values, fmt: str | None, nan: str | None) -> tuple[str, list]:
    """(printf format, cell values) of one column: cells that need more than the format (NaN
    written as ``nan``, text quoted for the csv module's reader) are given as finished text."""
    values = np.asarray(values)
    if values.ndim != 1:
        raise ValueError(f"a CSV column must be one-dimensional, got shape {values.shape}")
    fmt = _default_format(values) if fmt is None else fmt
    cells = values.tolist()
    if nan is not None and values.dtype.kind == "f":
        where = np.flatnonzero(np.isnan(values))
        if where.size:
            text = np.array(list(map(fmt.__mod__, cells)), dtype=object)
            text[where] = nan
            return "%s", text.tolist()
    if values.dtype.kind in "OUS":
        if not (values.dtype.kind == "U" and fmt == "%s"):
            cells = list(map(fmt.__mod__, cells))
            fmt = "%s"
        joined = "".join(cells)
        if any(q in joined for q in _QUOTE):
            # the csv module's minimal quoting, decided once per distinct text
            unique, inverse = np.unique(np.array(cells, dtype=object), return_inverse=True)
            quoted = ['"' + u.replace('"', '""') + '"' if any(q in u for q in _QUOTE) else u for u in unique.tolist()]
            cells = np.array(quoted, dtype=object)[inverse].tolist()
    return fmt, cells


def csv_text(columns: Mapping[str, Iterable], formats: Mapping[str, str] | str | None = None, *,
             comments: Iterable[str] = (), nan: str | None = None) -> str:
    """CSV text: ``# `` comment lines, the header of column names, one row per value.

    Parameters
    ----------
    columns : mapping of str to 1-D array
        Column name (with its unit) to values, in the order written; all of one length.
    formats : str or mapping of str to str, optional
        printf-style format of every column, or per column name; a column without one gets ``%r``
        for floats (exact round trip), ``%d`` for integers and booleans, ``%s`` for text.
    comments : iterable of str
        Lines written before the header, each as ``# line``.
    nan : str, optional
        Text of NaN cells in float columns (None: as the format writes NaN, ``nan``).
    """
    names = list(columns)
    per_column = formats if isinstance(formats, Mapping) else {name: formats for name in names}
    fmts, cells = zip(*[_column(columns[name], per_column.get(name), nan) for name in names]) if names else ((), ())
    lengths = {len(c) for c in cells}
    if len(lengths) > 1:
        raise ValueError(f"CSV columns of different lengths: {dict(zip(names, map(len, cells)))}")
    nrow = lengths.pop() if lengths else 0
    head = "".join(f"# {line}\n" for comment in comments for line in comment.split("\n"))
    # one %-format over all rows: no per-row Python code
    return head + ",".join(names) + "\n" + ((",".join(fmts) + "\n") * nrow) % tuple(chain.from_iterable(zip(*cells)))


def write_csv(path: str | os.PathLike, columns: Mapping[str, Iterable], formats: Mapping[str, str] | str | None = None,
              *, comments: Iterable[str] = (), nan: str | None = None) -> Path:
    """Write :func:`csv_text` to ``path`` (UTF-8, ``\\n`` line ends) in one piece; returns the path.

    The parent folder must exist. Parameters as :func:`csv_text`.
    """
    return atomic_write_text(path, csv_text(columns, formats, comments=comments, nan=nan))


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` to ``path`` (UTF-8, line ends as given) in one piece; returns the path."""
    path = Path(path)
    with atomic_path(path) as tmp:
        tmp.write_bytes(text.encode("utf-8"))
    return path


def umask() -> int:
    """The process's file-creation mask."""
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """A temporary file next to ``path`` (``.NAME.<random>.tmp``) to write; renamed onto ``path`` when
    the block succeeds (with the usual permissions, 0666 minus the umask), removed otherwise."""
    path = Path(path)
    fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        yield tmp
        os.chmod(tmp, 0o666 & ~umask())
        tmp.replace(path)
    finally:
        tmp.unlink(missing_ok=True)
