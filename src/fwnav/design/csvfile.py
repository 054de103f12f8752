"""Edge: designs as CSV (designs.csv, pareto.csv and the stored chunks), exact round trip.

Floats are written with ``repr`` (shortest text that reads back to the same double), so a file
read back is bit-identical to the arrays written; NaN (a quantity the design does not have) is an
empty cell. Chunk files start with one comment line naming the format version and the space
fingerprint, so a chunk of another space is never mixed in, and the SHA-256 of its rows with that
fingerprint (:func:`table_digest`), so a hand-edited chunk is detected on resume.
"""

from __future__ import annotations

import csv
import hashlib
import io
import math
from pathlib import Path

import numpy as np

from fwnav.design.evaluate import COLUMNS, DesignTable
from fwnav.design.space import SpaceError
from resonator import csvwriter

__all__ = ["CHUNK_SCHEMA_VERSION", "write_csv", "read_csv", "concat", "take", "table_digest"]

CHUNK_SCHEMA_VERSION = 2   # 2: the header carries the sha256 of the rows with the space fingerprint
_INT = {"design_id", "turns_per_layer", "turns", "layers"}
_STR = {"material", "reason"}
_BOOL = {"feasible"}


def write_csv(table: DesignTable, path: str | Path, header: str | None = None) -> Path:
    """Write all columns of :data:`COLUMNS`, atomically (temporary file, then rename)."""
    def column(name):
        col = table.columns[name]
        if name in _BOOL:
            return np.where(np.asarray(col, dtype=bool), "true", "false")
        if name in _STR:
            return np.asarray(col, dtype=object)
        return np.asarray(col) if name in _INT else np.asarray(col, dtype=np.float64)

    return csvwriter.write_csv(path, {name: column(name) for name in COLUMNS}, dict.fromkeys(_INT, "%d"),
                          comments=() if header is None else (header,), nan="")


def table_digest(table: DesignTable, salt: str) -> str:
    """SHA-256 (hex) of every column of the rows, after ``salt`` (the space fingerprint): what a
    chunk was computed from and what it holds. NaN hashes as one value (the CSV keeps no payload)."""
    h = hashlib.sha256(salt.encode("utf-8"))
    for name in COLUMNS:
        col = table.columns[name]
        h.update(name.encode("ascii") + b"\0")
        if name in _STR:
            h.update("\0".join(str(v) for v in col).encode("utf-8"))
        elif name in _BOOL:
            h.update(np.asarray(col, dtype=bool).astype(np.uint8).tobytes())
        elif name in _INT:
            h.update(np.ascontiguousarray(col, dtype="<i8").tobytes())
        else:
            a = np.asarray(col, dtype=np.float64)
            h.update(np.ascontiguousarray(np.where(np.isnan(a), np.nan, a), dtype="<f8").tobytes())
    return h.hexdigest()


def read_csv(path: str | Path) -> tuple[DesignTable, str | None]:
    """(table, header comment or None) of a file written by :func:`write_csv`."""
    path = Path(path)
    text = path.read_text(encoding="utf-8")
    header = None
    if text.startswith("# "):
        first, _, text = text.partition("\n")
        header = first[2:]
    rows = list(csv.reader(io.StringIO(text)))
    if not rows or tuple(rows[0]) != COLUMNS:
        raise SpaceError(f"{path}: not a designs CSV of this version (expected the columns {', '.join(COLUMNS)})")
    body = rows[1:]
    cols = {}
    for j, name in enumerate(COLUMNS):
        vals = [r[j] for r in body]
        if name in _STR:
            cols[name] = np.array(vals, dtype=object)
        elif name in _BOOL:
            cols[name] = np.array([v == "true" for v in vals], dtype=bool)
        elif name in _INT:
            cols[name] = np.array([int(v) for v in vals], dtype=np.int64)
        else:
            cols[name] = np.array([float(v) if v else math.nan for v in vals], dtype=np.float64)
    return DesignTable(cols, "ok", f"{len(body)} designs from {path}"), header


def concat(tables: list[DesignTable]) -> DesignTable:
    """One table of all rows, in the given order."""
    if not tables:
        return DesignTable({c: np.empty(0, dtype=object if c in _STR else (np.int64 if c in _INT else
                                                                              (bool if c in _BOOL else np.float64)))
                            for c in COLUMNS}, "ok", "0 designs")
    cols = {c: np.concatenate([t.columns[c] for t in tables]) for c in COLUMNS}
    return DesignTable(cols, "ok", f"{len(cols['design_id'])} designs")


def take(table: DesignTable, index) -> DesignTable:
    """The rows at ``index`` (array of positions or a boolean mask)."""
    return DesignTable({c: v[index] for c, v in table.columns.items()}, table.status, table.message)
