"""Edge: the one CSV writer of the result tables, and the file write that leaves no half-file.

A table is a mapping of column name (unit in the name) to a column of values. Each column is
formatted in one pass over all its cells, no per-row Python code (harmonic-balance sweeps of 1e5
rows are written; a column given as :class:`Indexed` is formatted once per distinct entry): the
printf formats %.Ne, %.Nf, %.Ng, %d and plain text by array arithmetic,
to the same bytes as Python's %-format (cells the arithmetic cannot decide are formatted by
Python), any other format with one %-format over the column. Text cells are quoted where the csv
module's reader needs it, and the file is built next to its target and renamed onto it, so it
appears complete or not at all.

The column names of the files that :mod:`resonator.diagnosis.measured` reads back as data are
defined here, next to the writer, so the writers and the reader share them.
"""

from __future__ import annotations

import os
import re
import tempfile
from contextlib import contextmanager
from itertools import chain
from pathlib import Path
from typing import Iterable, Iterator, Mapping, NamedTuple

import numpy as np

from resonator import _csv_kernels as csv_kernels

__all__ = ["SWEEP_COLUMNS", "TIME_SERIES_COLUMNS", "REPR", "Indexed", "csv_text", "write_csv",
           "atomic_write_text", "atomic_path", "umask"]

# A frequency sweep: frequency, the drive level, the response, then the optional columns.
SWEEP_COLUMNS = ("frequency_Hz", "current_rms_A", "amplitude_m", "sweep", "phase_rad", "offset_m", "converged")
# A driven time series: time, drive current, coil voltage, displacement.
TIME_SERIES_COLUMNS = ("time_s", "current_A", "voltage_V", "displacement_m")

REPR = "%r"                 # shortest text that reads back to the same double


class Indexed(NamedTuple):
    """A column given as ``values[rows]`` (a frequency grid repeated per sweep, one level per sweep):
    each entry of ``values`` is formatted once."""

    values: np.ndarray
    rows: np.ndarray

    def resolved(self) -> np.ndarray:
        return np.asarray(self.values)[self.rows]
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


# ----------------------------------------------------------------------------------------------
# Cells without per-cell Python: the bytes of printf's %.Ne, %.Nf, %.Ng (compiled, see
# resonator._csv_kernels), %d and plain text (array arithmetic), as a (width, rows) uint8 block
# padded with NUL bytes, which are left out when the rows are joined. A float whose correctly
# rounded digits the double arithmetic cannot decide (near a rounding tie, out of range, NaN, inf)
# is formatted by Python itself, so every cell is exactly the text of the %-format.
# ----------------------------------------------------------------------------------------------
_FLOAT_FORMAT = re.compile(r"%\.(\d{1,2})([efg])\Z")
_MAX_DIGITS = 12              # significant digits decided in double precision (e/g formats)
_POW10 = np.array([float(f"1e{k}") for k in range(-300, 301)])   # correctly rounded 10**k
_ZERO, _MINUS = csv_kernels.ZERO, csv_kernels.MINUS
_TENS = np.array([_ZERO + i // 10 for i in range(100)], dtype=np.uint8)   # digit pair i: tens, units
_UNITS = np.array([_ZERO + i % 10 for i in range(100)], dtype=np.uint8)


def _digits(d: np.ndarray, count: int) -> np.ndarray:
    """ASCII digits of the non-negative integers ``d``, zero-padded to ``count``: (count, rows) uint8."""
    out = np.empty((count, d.shape[0]), dtype=np.uint8)
    d = d.copy()
    r = np.empty_like(d)
    j = count
    while j >= 2:                   # two digits per integer division
        np.divmod(d, 100, out=(d, r))
        np.take(_TENS, r, out=out[j - 2])
        np.take(_UNITS, r, out=out[j - 1])
        j -= 2
    if j:
        np.remainder(d, 10, out=d)
        np.add(d, _ZERO, out=out[0], casting="unsafe")
    return out


def _unpadded(dig: np.ndarray) -> np.ndarray:
    """``dig`` with its leading zeros turned to padding (the last digit kept)."""
    lead = np.logical_and.accumulate(dig == _ZERO, axis=0)
    lead[-1] = False
    dig[lead] = 0
    return dig


def _float_block(values: np.ndarray, precision: int, style: str) -> tuple[np.ndarray, np.ndarray]:
    """(block, decided) of ``'%.{precision}{style}'`` for floats; cells not decided are left to Python."""
    n = values.shape[0]
    # widest cell: sign, 13 integer digits (f: below 2^40) or a 0.000 prefix (g), point, digits, e±ddd
    width = 1 + max(precision + 14, 6 + max(precision, 1) + 6)
    out = np.zeros((width, n), dtype=np.uint8)
    ok = np.empty(n, dtype=np.bool_)
    csv_kernels.float_cells(values, "efg".index(style), precision, _POW10, out, ok)
    return out, ok


def _int_block(values: np.ndarray) -> np.ndarray | None:
    """The block of ``'%d'`` of integers or booleans, or None (outside int64)."""
    if values.dtype.kind == "u" and values.size and values.max() > np.iinfo(np.int64).max:
        return None
    v = values.astype(np.int64)
    if v.size and v.min() == np.iinfo(np.int64).min:
        return None
    av = np.abs(v)
    width = len(str(int(av.max()))) if v.size else 1
    sign = np.where(v < 0, _MINUS, 0).astype(np.uint8)[None, :]
    return np.concatenate([sign, _unpadded(_digits(av, width))], axis=0)


_NEEDS_QUOTES = np.zeros(256, dtype=bool)
_NEEDS_QUOTES[[ord(q) for q in _QUOTE]] = True


def _text_block(values: np.ndarray) -> np.ndarray | None:
    """The block of unicode text cells, or None when a cell is not plain ASCII (NUL, non-ASCII) or
    needs the csv module's quoting."""
    n, width = values.shape[0], values.dtype.itemsize // 4
    if width == 0 or n == 0:
        return np.zeros((width, n), dtype=np.uint8)
    # numpy text is UCS-4: ASCII when every code point is < 128; padding is code point 0
    codes = np.ascontiguousarray(values).view(np.uint32).reshape(n, width)
    if (codes >= 128).any():
        return None
    block = codes.T.astype(np.uint8, order="C")
    if _NEEDS_QUOTES[block].any() or ((block[:-1] == 0) & (block[1:] != 0)).any():
        return None
    return block


def _block(values, fmt: str | None, nan: str | None) -> np.ndarray | None:
    """The cells of one column as a NUL-padded (width, rows) uint8 block, or None when the column
    is for :func:`_column` (other formats, quoted or non-ASCII text)."""
    block = _padded_block(values, fmt, nan)
    # byte positions that are padding in every cell (a sign of positive numbers, a third exponent
    # digit, unused %g slots) make the rows to join shorter when left out
    return None if block is None else block[block.any(axis=1)]


def _padded_block(values, fmt: str | None, nan: str | None) -> np.ndarray | None:
    values = np.asarray(values)
    if values.ndim != 1:
        return None
    kind = values.dtype.kind
    fmt = _default_format(values) if fmt is None else fmt
    if kind in "iub":
        return _int_block(values) if fmt == "%d" else None
    if kind == "U":
        return _text_block(values) if fmt == "%s" else None
    spec = _FLOAT_FORMAT.match(fmt) if kind == "f" else None
    # e/g: the significant digits a double decides; f: 10**precision within int64
    if spec is None or int(spec[1]) + (spec[2] == "e") > (_MAX_DIGITS if spec[2] != "f" else 15):
        return None
    values = values.astype(np.float64, copy=False)
    with np.errstate(over="ignore", invalid="ignore"):
        block, ok = _float_block(values, int(spec[1]), spec[2])
    rest = np.flatnonzero(~ok)
    if rest.size:
        # the cells the arithmetic did not decide: Python's own text
        text = [(nan if nan is not None and v != v else fmt % v).encode() for v in values[rest].tolist()]
        width = max(block.shape[0], max(map(len, text)))
        if width > block.shape[0]:
            block = np.concatenate([block, np.zeros((width - block.shape[0], block.shape[1]), np.uint8)], axis=0)
        block[:, rest] = 0
        for i, t in zip(rest.tolist(), text):
            block[:len(t), i] = np.frombuffer(t, dtype=np.uint8)
    return block


def _blocks(columns, names, per_column, nan) -> list[np.ndarray] | None:
    """The cell blocks of every column (those :func:`_block` leaves out from the cells of
    :func:`_column`), or None for the per-cell path (no columns, a cell with a NUL character)."""
    if not names:
        return None
    blocks = []
    for name in names:
        column = columns[name]
        if isinstance(column, Indexed):
            b = _block(column.values, per_column.get(name), nan)
            if b is not None and np.ndim(column.rows) == 1:
                blocks.append(b[:, column.rows])
                continue
            column = column.resolved()
        b = _block(column, per_column.get(name), nan)
        if b is None:
            values = np.asarray(column)
            if values.ndim != 1:
                return None
            fmt, cells = _column(values, per_column.get(name), nan)
            text = [fmt % (c,) for c in cells]
            if any("\0" in t for t in text):
                return None
            u = np.array(text, dtype=str) if text else np.zeros(0, dtype="U1")
            try:
                b8 = u.astype("S")
            except UnicodeEncodeError:
                b8 = np.array([t.encode("utf-8") for t in text], dtype="S")
            b = b8.view(np.uint8).reshape(len(text), b8.dtype.itemsize).T
        blocks.append(b)
    return blocks


def _row(n: int, byte: int) -> np.ndarray:
    return np.full((1, n), byte, dtype=np.uint8)


def _fast_rows(blocks: list[np.ndarray]) -> bytes:
    """The rows of equal-length cell blocks (UTF-8): cells joined by commas, NUL padding removed."""
    n = blocks[0].shape[1]
    parts = []
    for b in blocks:
        parts += [b, _row(n, ord(","))]
    parts[-1] = _row(n, ord("\n"))
    stacked = np.concatenate(parts, axis=0)
    out = np.empty(stacked.size, dtype=np.uint8)
    return out[:csv_kernels.join_cells(stacked, out)].tobytes()


def _table(columns, formats, comments, nan) -> str | bytes:
    """The CSV of :func:`csv_text`: UTF-8 bytes when every column has a cell block, else text."""
    names = list(columns)
    per_column = formats if isinstance(formats, Mapping) else {name: formats for name in names}
    head = "".join(f"# {line}\n" for comment in comments for line in comment.split("\n")) + ",".join(names) + "\n"
    blocks = _blocks(columns, names, per_column, nan)
    if blocks is not None:
        if len({b.shape[1] for b in blocks}) > 1:
            raise ValueError(f"CSV columns of different lengths: {dict(zip(names, (b.shape[1] for b in blocks)))}")
        return head.encode("utf-8") + (_fast_rows(blocks) if blocks[0].shape[1] else b"")
    plain = {name: c.resolved() if isinstance(c, Indexed) else c for name, c in columns.items()}
    fmts, cells = zip(*[_column(plain[name], per_column.get(name), nan) for name in names]) if names else ((), ())
    lengths = {len(c) for c in cells}
    if len(lengths) > 1:
        raise ValueError(f"CSV columns of different lengths: {dict(zip(names, map(len, cells)))}")
    nrow = lengths.pop() if lengths else 0
    # one %-format over all rows: no per-row Python code
    return head + ((",".join(fmts) + "\n") * nrow) % tuple(chain.from_iterable(zip(*cells)))


def csv_text(columns: Mapping[str, Iterable], formats: Mapping[str, str] | str | None = None, *,
             comments: Iterable[str] = (), nan: str | None = None) -> str:
    """CSV text: ``# `` comment lines, the header of column names, one row per value.

    Parameters
    ----------
    columns : mapping of str to 1-D array or :class:`Indexed`
        Column name (with its unit) to values, in the order written; all of one length.
    formats : str or mapping of str to str, optional
        printf-style format of every column, or per column name; a column without one gets ``%r``
        for floats (exact round trip), ``%d`` for integers and booleans, ``%s`` for text.
    comments : iterable of str
        Lines written before the header, each as ``# line``.
    nan : str, optional
        Text of NaN cells in float columns (None: as the format writes NaN, ``nan``).
    """
    table = _table(columns, formats, comments, nan)
    return table if isinstance(table, str) else table.decode("utf-8")


def write_csv(path: str | os.PathLike, columns: Mapping[str, Iterable], formats: Mapping[str, str] | str | None = None,
              *, comments: Iterable[str] = (), nan: str | None = None) -> Path:
    """Write :func:`csv_text` to ``path`` (UTF-8, ``\\n`` line ends) in one piece; returns the path.

    The parent folder must exist. Parameters as :func:`csv_text`.
    """
    table = _table(columns, formats, comments, nan)
    return _atomic_write_bytes(path, table.encode("utf-8") if isinstance(table, str) else table)


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` to ``path`` (UTF-8, line ends as given) in one piece; returns the path."""
    return _atomic_write_bytes(path, text.encode("utf-8"))


def _atomic_write_bytes(path, data: bytes) -> Path:
    path = Path(path)
    with _atomic_file(path) as (fd, _):
        with open(fd, "wb") as fh:     # the temporary's own descriptor: no second open by name
            fh.write(data)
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
    with _atomic_file(Path(path)) as (fd, tmp):
        os.close(fd)
        yield tmp


@contextmanager
def _atomic_file(path: Path) -> Iterator[tuple[int, Path]]:
    """(descriptor, path) of the temporary of :func:`atomic_path`; the block closes the descriptor."""
    fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    tmp = Path(tmp_name)
    try:
        yield fd, tmp
        os.chmod(tmp, 0o666 & ~umask())
        tmp.replace(path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
