"""Layer 2 (validated API) + its CSV edge: measured data files for the diagnosis.

Four kinds of CSV file, told apart by their columns (SI units in every column name; ``#`` comment
lines are allowed before the header; blank lines are skipped):

* frequency sweep: ``frequency_Hz``, exactly one drive column (``current_rms_A``, ``current_peak_A``,
  ``force_peak_N`` or ``base_acceleration_peak_m_s2``), ``amplitude_m`` (half peak-to-peak);
  optional ``sweep`` (``up``/``down``, default ``up``; rows of one sweep in measurement order),
  ``phase_rad``, ``offset_m``. Levels are grouped by drive value.
* ring-down: ``time_s``, ``displacement_m`` (free decay).
* static stiffness: ``displacement_m``, ``force_N``.
* time series: ``time_s``, one drive column (``current_A``, ``force_N`` or
  ``base_acceleration_m_s2``), ``displacement_m``, optional ``voltage_V``.

Every structural problem raises :class:`MeasuredDataError` with one message naming the file, the
line and the column. Dropouts (exact zero readings) and isolated outliers are not used but never
silently: each is listed in the file's ``warnings`` (also logged) with the line and the reason.
"""

from __future__ import annotations

import csv
import dataclasses
import hashlib
import heapq
import logging
import math
import os
import re
import stat
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np

from emfield.device import NATURAL_FREQUENCY_RANGE_HZ
from emfield.errors import ArgumentTypeError, InputError, regular_file_stat
from resonator._csv import SWEEP_COLUMNS, TIME_SERIES_COLUMNS
from resonator.diagnosis.sweeps._binning import MAX_SWEEP_POINTS, SWEEP_BINS, bin_sweep
from resonator.diagnosis.common._noise import branch_rel_noise
from resonator.diagnosis.common.vocabulary import BASE_POSITIONS

__all__ = [
    "MeasuredDataError",
    "FrequencySweep",
    "RingDown",
    "StaticCurve",
    "TimeSeries",
    "MeasuredFile",
    "MeasuredSet",
    "read_measured",
    "read_measured_set",
    "SWEEP_DRIVE_COLUMNS",
    "SERIES_DRIVE_COLUMNS",
    "MIN_SWEEP_POINTS",
]

log = logging.getLogger(__name__)

SWEEP_DRIVE_COLUMNS = ("current_rms_A", "current_peak_A", "force_peak_N", "base_acceleration_peak_m_s2")
SERIES_DRIVE_COLUMNS = ("current_A", "force_N", "base_acceleration_m_s2")
MIN_SWEEP_POINTS = 5
# Reading bounds: a 5M-row file takes ~1.3 GB and a minute to read; anything larger is binned or
# split first. The first block is probed for NUL bytes (no CSV text has one).
MAX_DATA_FILE_BYTES = 512 * 2 ** 20
MAX_DATA_LINES = 5_000_000
BINARY_PROBE_BYTES = 64 * 1024
# No reading in any unit comes near this (an epoch time in ns is 1.7e18); amplitudes near 1e91 made
# the fits overflow float64 (1e50 still fitted): the bound keeps a wide margin to both.
MAX_ABS_VALUE = 1e30
MIN_PLAUSIBLE_FREQUENCY_HZ = 5.0   # a sweep entirely below this is most likely kHz written as Hz
# A device's natural frequency this many times outside the measured band is another unit or another device.
DEVICE_BAND_FACTOR = 100.0
# Sweep levels: one whose drive and whose amplitude per unit drive both stand this many times apart
# from the other levels' is a level written in another unit (mA as A); a nonlinearity changes the
# amplitude per drive by a few times, not by two decades while the drive also jumps two decades.
LEVEL_SCALE_FACTOR = 100.0
# "# response_unit = strain" or "# drive_unit: V" before the header: uncalibrated sensor units
_UNIT_LINE = re.compile(r"^#\s*(response_unit|drive_unit)\s*[:=]\s*(\S.*)$", re.IGNORECASE)
# "# position = relative" before the header of a base-excited time series: what displacement_m holds
_POSITION_LINE = re.compile(r"^#\s*position\s*[:=]\s*(\S.*)$", re.IGNORECASE)
# Without a device file: bounds beyond which a value is almost surely in the wrong unit for this
# device class (mm-scale magnet-in-coil actuators driven by tens of milliamperes).
GENERIC_MAX_DISPLACEMENT_M = 0.01
MAX_CURRENT_A = 10.0
# A sweep point is an outlier when it is this many times above (or below) both neighbours while
# the neighbours agree with each other within NEIGHBOUR_AGREEMENT (an isolated spike, not a jump
# or a resonance peak, which both have differing neighbours).
SPIKE_FACTOR = 3.0
NEIGHBOUR_AGREEMENT = 1.5
# ... unless the response rises to it and falls after it (two points each side, every step beyond
# this many sigmas of a step's noise and this log change): a resonance peak or a branch's end
SPIKE_TREND_SIGMAS = 3.0
SPIKE_TREND_MIN_LOG = math.log(1.05)
# Time-data outliers: deviation from the cubic through the four neighbouring samples beyond this
# many robust sigmas and beyond this fraction of the largest reading (the two samples at each end
# have no such prediction and are never flagged).
SERIES_OUTLIER_SIGMAS = 10.0
SERIES_OUTLIER_FRACTION = 0.1

_SWEEP_REQUIRED = {"frequency_Hz", "amplitude_m"}
_SERIES_REQUIRED = {"time_s", "displacement_m"}
# (required, optional) columns of each kind; the optional ones of sweeps and time series are what
# the simulated results write (resonator._csv) beyond the required and drive columns
_KIND_COLUMNS = {
    "frequency_sweep": (_SWEEP_REQUIRED, set(SWEEP_COLUMNS) - _SWEEP_REQUIRED - set(SWEEP_DRIVE_COLUMNS)),
    "ring_down": (_SERIES_REQUIRED, set()),
    "static_curve": ({"displacement_m", "force_N"}, set()),
    "time_series": (_SERIES_REQUIRED, set(TIME_SERIES_COLUMNS) - _SERIES_REQUIRED - set(SERIES_DRIVE_COLUMNS)),
}


class MeasuredDataError(InputError):
    """A measured-data file is malformed or implausible; the message names file, line and column."""


@dataclass(frozen=True)
class FrequencySweep:
    """One steady-state sweep at one drive level, rows in measurement order.

    Parameters
    ----------
    path : str
        Source file.
    drive_column : str
        Name of the drive column (its unit is in the name).
    drive : float
        Drive value of this level (A rms, A peak, N peak or m/s² peak, per ``drive_column``).
    direction : str
        ``"up"`` or ``"down"``.
    frequency_Hz, amplitude_m : ndarray
        Frequency, Hz, and half peak-to-peak displacement amplitude, m.
    phase_rad, offset_m : ndarray or None
        Optional phase, rad, and DC offset, m.
    lines : ndarray of int
        File line of every row (for messages).
    valid : ndarray of bool
        False for rows ignored (dropouts, outliers; see the file warnings).
    """

    path: str
    drive_column: str
    drive: float
    direction: str
    frequency_Hz: np.ndarray
    amplitude_m: np.ndarray
    phase_rad: np.ndarray | None
    offset_m: np.ndarray | None
    lines: np.ndarray
    valid: np.ndarray

    @property
    def drive_peak(self) -> float:
        """Drive amplitude (peak), in the SI unit of the column (rms converted with √2)."""
        return self.drive * math.sqrt(2.0) if self.drive_column == "current_rms_A" else self.drive

    @property
    def label(self) -> str:
        """Human label, e.g. ``'80 mA rms up'``."""
        return f"{_format_drive(self.drive_column, self.drive)} {self.direction}"


@dataclass(frozen=True)
class RingDown:
    """Free decay: displacement versus time (``valid`` False marks ignored samples)."""

    path: str
    time_s: np.ndarray
    displacement_m: np.ndarray
    lines: np.ndarray
    valid: np.ndarray


@dataclass(frozen=True)
class StaticCurve:
    """Static force–displacement curve (``valid`` False marks ignored points)."""

    path: str
    displacement_m: np.ndarray
    force_N: np.ndarray
    lines: np.ndarray
    valid: np.ndarray


@dataclass(frozen=True)
class TimeSeries:
    """Driven time series: drive, displacement and optional coil voltage versus time."""

    path: str
    drive_column: str
    time_s: np.ndarray
    drive: np.ndarray
    displacement_m: np.ndarray
    voltage_V: np.ndarray | None
    lines: np.ndarray
    valid: np.ndarray
    position: str = "relative"   # base-excited: displacement relative to the base or absolute (_series_position)


@dataclass(frozen=True)
class MeasuredFile:
    """One validated file: its kind, row count, contents and the warnings raised while reading."""

    path: str
    kind: str
    rows: int
    sweeps: tuple[FrequencySweep, ...] = ()
    ring_down: RingDown | None = None
    static: StaticCurve | None = None
    series: TimeSeries | None = None
    warnings: tuple[str, ...] = ()
    units: dict = field(default_factory=dict)   # declared sensor units: 'response_unit', 'drive_unit'
    sha256: str = ""                            # of the file's bytes: one measurement given twice is refused


@dataclass(frozen=True)
class MeasuredSet:
    """All files of one diagnosis, with their data grouped by kind."""

    files: tuple[MeasuredFile, ...]
    warnings: tuple[str, ...] = field(default=())
    units: dict = field(default_factory=dict)   # declared sensor units of the set (see MeasuredFile)

    @property
    def sweeps(self) -> list[FrequencySweep]:
        return [s for f in self.files for s in f.sweeps]

    @property
    def ring_downs(self) -> list[RingDown]:
        return [f.ring_down for f in self.files if f.ring_down is not None]

    @property
    def statics(self) -> list[StaticCurve]:
        return [f.static for f in self.files if f.static is not None]

    @property
    def series(self) -> list[TimeSeries]:
        return [f.series for f in self.files if f.series is not None]

    def levels(self) -> list[float]:
        """Distinct sweep drive values (peak, SI), ascending."""
        return sorted({_level_key(s.drive_peak) for s in self.sweeps})

    def level_index(self, sweep: FrequencySweep) -> int:
        """Index of the sweep's drive level in :meth:`levels`."""
        return self.levels().index(_level_key(sweep.drive_peak))


def _level_key(x: float) -> float:
    # Group drive values equal to 9 significant digits (CSV round trips).
    return float(f"{x:.9g}")


def _format_drive(column: str, value: float) -> str:
    if column.startswith("current"):
        kind = "rms" if column.endswith("rms_A") else "peak"
        return f"{value * 1e3:.4g} mA {kind}"
    if column.startswith("force"):
        return f"{value * 1e3:.4g} mN"
    return f"{value:.4g} m/s²"


# ---------------------------------------------------------------------------------------------
# reading


def _fail(path: str, line: int | None, column: str | None, message: str) -> MeasuredDataError:
    where = path + (f":{line}" if line is not None else "") + (f": column '{column}'" if column else "")
    return MeasuredDataError(f"{where}: {message}")


def _read_lines(path: Path) -> list[str]:
    """The lines of a data file (see :func:`_read_bytes`)."""
    return _lines_of(path, _read_bytes(path))


def _read_bytes(path: Path) -> bytes:
    """The bytes of a data file, read with bounds: only a regular file, at most MAX_DATA_FILE_BYTES and
    MAX_DATA_LINES, no NUL byte in the first block (a device such as /dev/zero, a pipe or a binary
    file never reaches the parser, nor fills the memory)."""
    st = regular_file_stat(path, "data file", MeasuredDataError, expected="CSV data file")
    if st.st_size > MAX_DATA_FILE_BYTES:
        raise MeasuredDataError(f"{path}: {st.st_size / 2 ** 20:.0f} MiB is larger than the "
                                f"{MAX_DATA_FILE_BYTES / 2 ** 20:.0f} MiB a data file may have; bin or split it")
    try:
        # O_NONBLOCK: a file replaced by a pipe between stat and open must not hang the open
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
        with os.fdopen(fd, "rb") as fh:
            if not stat.S_ISREG(os.fstat(fh.fileno()).st_mode):
                raise MeasuredDataError(f"{path}: is not a regular file; expected a CSV data file")
            first = fh.read(BINARY_PROBE_BYTES)
            if b"\0" in first:
                raise MeasuredDataError(f"{path}: binary content (NUL bytes) in its first "
                                        f"{BINARY_PROBE_BYTES // 1024} KiB; expected a CSV text file")
            # a file that grows while it is read is still bounded
            data = first + fh.read(MAX_DATA_FILE_BYTES + 1 - len(first))
    except OSError as exc:
        raise MeasuredDataError(f"{path}: cannot read data file: {exc}") from exc
    if len(data) > MAX_DATA_FILE_BYTES:
        raise MeasuredDataError(f"{path}: larger than the {MAX_DATA_FILE_BYTES / 2 ** 20:.0f} MiB a data file may "
                                f"have; bin or split it")
    n_lines = data.count(b"\n")
    if n_lines > MAX_DATA_LINES:
        raise MeasuredDataError(f"{path}: {n_lines} lines, more than the {MAX_DATA_LINES} a data file may have; "
                                f"bin or split it")
    return data


def _lines_of(path: Path, data: bytes) -> list[str]:
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise MeasuredDataError(f"{path}: cannot read data file: not UTF-8 text ({exc})") from None
    return text.splitlines()


def _read_header(path: Path, lines: list[str]) -> tuple[list[str], int, dict[str, str]]:
    """Header, its line number and the units declared in ``# response_unit = ...`` /
    ``# drive_unit = ...`` comment lines before it."""
    units: dict[str, str] = {}
    unit_lines: dict[str, int] = {}
    for lineno, raw in enumerate(lines, start=1):
        stripped = raw.strip()
        if not stripped:
            continue
        if stripped.startswith("#"):
            m = _UNIT_LINE.match(stripped)
            if m:
                key, value = m.group(1).lower(), m.group(2).strip()
                if key in units:
                    # which one the author meant is not ours to guess
                    raise _fail(str(path), lineno, None, f"{key} is declared twice ({units[key]} on line "
                                f"{unit_lines[key]}, {value} here); declare it once")
                units[key], unit_lines[key] = value, lineno
            continue
        header = [c.strip() for c in next(csv.reader([raw]))]
        if len(header) == 1 and (";" in raw or "\t" in raw):
            sep = "semicolons" if ";" in raw else "tabs"
            raise _fail(str(path), lineno, None, f"the header is one column {header[0]!r}: the file looks "
                        f"separated by {sep}; fwnav reads comma-separated values with '.' decimals "
                        f"(a spreadsheet's CSV export with a comma separator)")
        return header, lineno, units
    raise MeasuredDataError(f"{path}: no header line found (expected a CSV header after the # comments)")


def _data_rows(path: str, lines: list[str], header_line: int) -> list[tuple[int, list[str]]]:
    """The rows after the header with their line numbers, cell by cell (the exact path)."""
    rows: list[tuple[int, list[str]]] = []
    for lineno in range(header_line + 1, len(lines) + 1):
        raw = lines[lineno - 1]
        stripped = raw.strip()
        if not stripped:
            continue
        if stripped.startswith("#"):
            raise _fail(path, lineno, None, "comment lines are allowed only before the header")
        rows.append((lineno, [c.strip() for c in next(csv.reader([raw]))]))
    return rows


def _parse_fast(header: list[str], lines: list[str], header_line: int):
    """The numeric block parsed at once: the result of :func:`_parse_table` for a well-formed file,
    or None at the first sign of anything the exact path must judge (it then names the line)."""
    body = lines[header_line:]
    blank = [i for i, s in enumerate(body) if not s or s.isspace()]
    if blank:
        keep = np.ones(len(body), dtype=bool)
        keep[blank] = False
        numbers = np.nonzero(keep)[0] + header_line + 1
        body = [body[i] for i in np.nonzero(keep)[0]]
    else:
        numbers = np.arange(header_line + 1, header_line + 1 + len(body), dtype=np.int64)
    if not body:
        return None
    commas = len(header) - 1
    if any(s.count(",") != commas or '"' in s for s in body):
        return None                       # cell counts, quoting: the exact path names the line
    numeric = [i for i, c in enumerate(header) if c != "sweep"]
    try:
        table = np.loadtxt(body, delimiter=",", usecols=numeric, comments=None, ndmin=2, dtype=float)
        words = (np.loadtxt(body, delimiter=",", usecols=[header.index("sweep")], comments=None, dtype=str,
                            ndmin=1) if "sweep" in header else None)
    except ValueError:
        return None
    finite = np.isfinite(table)
    if not finite.all() and not ("converged" in header and not np.isinf(table).any()):
        return None
    sweep_col = None
    if words is not None:
        words = np.char.lower(np.char.strip(words)) if not np.isin(words, ("up", "down")).all() else words
        words = np.where(words == "", "up", words)
        if not np.isin(words, ("up", "down")).all():
            return None
        sweep_col = words
    values = {header[j]: np.ascontiguousarray(table[:, k]) for k, j in enumerate(numeric)}
    return values, sweep_col, numbers.astype(np.int64)


def _classify(path: str, header: list[str], line: int) -> tuple[str, str | None]:
    """Kind of the file and its drive column from the header."""
    seen: set[str] = set()
    for name in header:
        if name == "":
            raise _fail(path, line, None, "empty column name in the header")
        if name in seen:
            raise _fail(path, line, name, "column appears twice in the header")
        seen.add(name)
    cols = set(header)
    series_drives = [c for c in header if c in SERIES_DRIVE_COLUMNS]
    if "frequency_Hz" in cols:
        kind, allowed_drives = "frequency_sweep", SWEEP_DRIVE_COLUMNS
        drives = [c for c in header if c in SWEEP_DRIVE_COLUMNS]
    elif "time_s" in cols and series_drives:
        # force_N with time_s is a drive (time series); without time_s it is a static curve
        kind, drives, allowed_drives = "time_series", series_drives, SERIES_DRIVE_COLUMNS
    elif "time_s" in cols:
        kind, drives, allowed_drives = "ring_down", [], ()
    elif "force_N" in cols:
        kind, drives, allowed_drives = "static_curve", [], ()
    else:
        raise _fail(path, line, None, _unknown_columns_message(header))
    if len(drives) > 1:
        raise _fail(path, line, drives[1], f"two drive columns ({', '.join(drives)}); a file must have exactly one")
    if allowed_drives and not drives:
        raise _fail(path, line, None, f"a {kind.replace('_', ' ')} needs one drive column, one of "
                    f"{', '.join(allowed_drives)}; got columns {', '.join(header)}")
    required, optional = _KIND_COLUMNS[kind]
    missing = sorted(required - cols)
    if missing:
        raise _fail(path, line, missing[0], f"a {kind.replace('_', ' ')} needs column(s) {', '.join(missing)}; "
                    f"got {', '.join(header)}")
    extra = [c for c in header if c not in required | optional and c not in drives]
    if extra:
        raise _fail(path, line, extra[0], f"unknown column for a {kind.replace('_', ' ')} "
                    f"(expected {', '.join(sorted(required | optional))} and one drive column); "
                    + _unknown_columns_message(header))
    return kind, (drives[0] if drives else None)


def _unknown_columns_message(header: list[str]) -> str:
    return (f"unknown column set {', '.join(header)}; expected one of: frequency sweep (frequency_Hz, "
            f"one of {'/'.join(SWEEP_DRIVE_COLUMNS)}, amplitude_m [, sweep, phase_rad, offset_m]); "
            "ring-down (time_s, displacement_m); static stiffness (displacement_m, force_N); "
            f"time series (time_s, one of {'/'.join(SERIES_DRIVE_COLUMNS)}, displacement_m [, voltage_V])")


def _parse_table(path: str, header: list[str], rows: list[tuple[int, list[str]]]):
    """Numeric columns as float arrays (strings for ``sweep``) and the line numbers."""
    n = len(rows)
    numeric = [c for c in header if c != "sweep"]
    values = {c: np.empty(n) for c in numeric}
    sweep_col = [] if "sweep" in header else None
    lines = np.empty(n, dtype=np.int64)
    for r, (lineno, cells) in enumerate(rows):
        lines[r] = lineno
        if len(cells) != len(header):
            # more cells than columns on a numeric row is the mark of decimal commas
            hint = ("; decimal commas? (write 1.5, not 1,5: the comma separates the columns)"
                    if len(cells) > len(header) else "")
            raise _fail(path, lineno, None, f"expected {len(header)} cells (one per header column), got "
                        f"{len(cells)}{hint}")
        for name, cell in zip(header, cells):
            if name == "sweep":
                word = cell.lower()
                if word == "":
                    word = "up"
                if word not in ("up", "down"):
                    raise _fail(path, lineno, name, f"expected 'up' or 'down', got {cell!r}")
                sweep_col.append(word)
                continue
            try:
                x = float(cell)
            except ValueError:
                raise _fail(path, lineno, name, f"expected a number, got {cell!r}") from None
            if not math.isfinite(x) and not (math.isnan(x) and "converged" in header):
                raise _fail(path, lineno, name, f"expected a finite number, got {cell!r}")
            values[name][r] = x
    _check_converged(path, values, lines)
    return values, sweep_col, lines


def _check_converged(path, values, lines):
    if "converged" in values:
        # simulated sweeps write unconverged points as NaN with converged = 0; nowhere else
        conv = values["converged"]
        bad = np.nonzero((conv != 0.0) & (conv != 1.0))[0]
        if bad.size:
            raise _fail(path, int(lines[bad[0]]), "converged", f"expected 0 or 1, got {conv[bad[0]]:g}")
        for name in values:
            nan = np.nonzero(np.isnan(values[name]) & (conv == 1.0))[0]
            if nan.size:
                raise _fail(path, int(lines[nan[0]]), name, "expected a finite number on a converged row, got nan")


def _check_magnitude(path, values, lines):
    for name, x in values.items():
        big = np.nonzero(np.abs(x) > MAX_ABS_VALUE)[0]
        if big.size:
            i = big[0]
            raise _fail(path, int(lines[i]), name, f"expected a number of magnitude at most {MAX_ABS_VALUE:g} "
                        f"(no reading comes near it; much larger ones overflow the fit's arithmetic), got {x[i]:g}")


def _check_sign(path, values, lines, column, strict, what):
    x = values[column]
    bad = np.nonzero(x <= 0.0)[0] if strict else np.nonzero(x < 0.0)[0]
    if bad.size:
        i = bad[0]
        expect = "> 0" if strict else ">= 0"
        raise _fail(path, int(lines[i]), column, f"{what} must be {expect}, got {x[i]:g}")


def _check_increasing(path, t, lines, column, other=None):
    d = np.diff(t)
    bad = np.nonzero(d <= 0.0)[0]
    if bad.size:
        i = bad[0] + 1
        hint = ""
        if other is not None and other.size > 2 and np.all(np.diff(other) > 0):
            hint = ("; the displacement_m column increases from row to row like a time: are the time_s and "
                    "displacement_m columns exchanged (the header names in the wrong order)?")
        raise _fail(path, int(lines[i]), column, f"time must increase from row to row, got {t[i]:g} s "
                    f"after {t[i - 1]:g} s (line {int(lines[i - 1])}){hint}")


def _check_swapped_sweep(path, values, lines, drive_col, header_line):
    """Columns of a sweep file exchanged (header names in the wrong order) are named as such: a
    frequency column of amplitude-sized values next to an amplitude column of frequencies, or a
    drive column that changes on every row next to an amplitude column in a few constant groups."""
    f, a, u = values["frequency_Hz"], values["amplitude_m"], values[drive_col]
    n = f.size
    if np.all(np.abs(f) < GENERIC_MAX_DISPLACEMENT_M) and np.all(a > MIN_PLAUSIBLE_FREQUENCY_HZ):
        raise _fail(path, header_line, None, f"the frequency_Hz column holds {np.min(f):g} .. {np.max(f):g} (sizes "
                    f"of a displacement in m) and amplitude_m holds {np.min(a):g} .. {np.max(a):g} (a band in Hz): "
                    f"the two columns look exchanged; swap their names in the header")
    if n >= 2 * MIN_SWEEP_POINTS:
        # a drive changes between sweeps only, a response from row to row
        drive_changes, amp_changes = np.mean(np.diff(u) != 0), np.mean(np.diff(a) != 0)
        if drive_changes > 0.5 and amp_changes < 1.0 / MIN_SWEEP_POINTS:
            raise _fail(path, header_line, None, f"the drive column {drive_col} changes on {drive_changes:.0%} of the "
                        f"rows while amplitude_m changes on {amp_changes:.0%}: a drive is constant over a sweep and "
                        f"the response is not, so {drive_col} and amplitude_m look exchanged; swap their names in "
                        f"the header")


def _unit_hint(value: float, limit: float, si: str, prefixes=(("milli", 1e-3), ("micro", 1e-6))) -> str:
    for name, scale in prefixes:
        if abs(value) * scale <= limit:
            return f"the values look like {name}{si} written as {si}s (divide by {1 / scale:g})"
    return "check the unit of the column"


class _Plausibility:
    """Device-based bounds; errors with a device file, warnings without."""

    def __init__(self, device, warnings: list[str]):
        self.device = device
        self.warnings = warnings
        coil = getattr(device, "coil", None) if device is not None else None
        self.max_disp_m = coil.height_m if coil is not None else GENERIC_MAX_DISPLACEMENT_M
        self.bound_name = (f"the coil height {self.max_disp_m:g} m of the device file" if coil is not None
                           else f"{GENERIC_MAX_DISPLACEMENT_M:g} m (no coil in the device)")
        self.strict = device is not None

    def _report(self, path, line, column, message):
        if self.strict:
            raise _fail(path, line, column, message)
        text = f"{path}:{line}: column '{column}': {message} (a warning only: no device file given)"
        self.warnings.append(text)

    def displacement(self, path, x, lines, column):
        if x.size == 0:
            return
        i = int(np.argmax(np.abs(x)))
        limit = self.max_disp_m if self.strict else GENERIC_MAX_DISPLACEMENT_M
        if abs(x[i]) > limit:
            bound = self.bound_name if self.strict else f"{GENERIC_MAX_DISPLACEMENT_M:g} m, plausible for this device class"
            self._report(path, int(lines[i]), column,
                         f"displacement {x[i]:g} m is larger than {bound}; "
                         + _unit_hint(x[i], limit, "metre"))

    def frequency(self, path, f, lines):
        """A band entirely above any natural frequency a device file may have (a unit slip) is named;
        with a device, a band two decades or more away from its natural frequency is refused."""
        lo_f, hi_f = float(np.min(f)), float(np.max(f))
        mech = getattr(self.device, "mechanics", None) if self.device is not None else None
        if mech is not None:
            f0 = math.sqrt(mech.stiffness_N_per_m / mech.mass_kg) / (2.0 * math.pi)
            if not lo_f / DEVICE_BAND_FACTOR <= f0 <= hi_f * DEVICE_BAND_FACTOR:
                i = int(np.argmin(f)) if f0 < lo_f else int(np.argmax(f))
                raise _fail(path, int(lines[i]), "frequency_Hz",
                            f"the sweeps span {lo_f:g} .. {hi_f:g} Hz, but the device's natural frequency "
                            f"sqrt(stiffness_N_per_m/mass_kg)/(2 pi) is {f0:.4g} Hz ({self.device.source}), "
                            f"{max(lo_f / f0, f0 / hi_f):.3g} times outside the band: the frequencies are in "
                            f"another unit, or the device file describes another device")
        elif lo_f > NATURAL_FREQUENCY_RANGE_HZ[1]:
            self.warnings.append(f"{path}: column 'frequency_Hz': every frequency is above "
                                 f"{NATURAL_FREQUENCY_RANGE_HZ[1]:g} Hz (smallest {lo_f:g}), beyond any natural "
                                 f"frequency a device file may have; check the unit of the column — the diagnosis "
                                 f"reads them as Hz")

    def current(self, path, x, lines, column):
        if x.size == 0:
            return
        i = int(np.argmax(np.abs(x)))
        if abs(x[i]) > MAX_CURRENT_A:
            self._report(path, int(lines[i]), column,
                         f"a drive current of {x[i]:g} A{' (kiloamperes)' if abs(x[i]) >= 1e3 else ''} is "
                         f"implausible for a coil of this class (above {MAX_CURRENT_A:g} A); "
                         + _unit_hint(x[i], MAX_CURRENT_A, "ampere"))


def _branch_end(la: np.ndarray, suspect: np.ndarray) -> np.ndarray:
    """Per point of consecutive usable log amplitudes ``la``: True where its two neighbours on each
    side bracket a maximum (the response rises to it and falls after it, each step beyond
    SPIKE_TREND_SIGMAS of a step's noise, measured without the ``suspect`` points): the peak of a
    sharp resonance sampled once, or an upper branch's last point before its jump. An isolated high
    reading there is what the physics gives, so the spike rules keep it."""
    n = la.size
    out = np.zeros(n, dtype=bool)
    if n < 5:
        return out
    sigma = branch_rel_noise([np.exp(la)], [~suspect]) or 0.0
    thr = max(SPIKE_TREND_SIGMAS * math.sqrt(2.0) * sigma, SPIKE_TREND_MIN_LOG)
    out[2:-2] = ((la[1:-3] - la[:-4]) > thr) & ((la[3:-1] - la[4:]) > thr)
    return out


def _sweep_spikes(a: np.ndarray) -> np.ndarray:
    """Indices of isolated spikes among positive amplitudes (see SPIKE_FACTOR); zeros (removed
    readings) are skipped, so a spike's neighbours are the nearest usable points. A high point whose
    neighbours bracket a maximum (:func:`_branch_end`) is no spike."""
    pos = np.flatnonzero(a > 0)
    if pos.size < 3:
        return np.zeros(0, dtype=np.int64)
    b = a[pos]
    lo, mid, hi = b[:-2], b[1:-1], b[2:]
    small, big = np.minimum(lo, hi), np.maximum(lo, hi)
    agree = big <= NEIGHBOUR_AGREEMENT * small
    high = agree & (mid > SPIKE_FACTOR * big)
    if high.any():
        high &= ~_branch_end(np.log(b), np.concatenate([[False], high, [False]]))[1:-1]
    spike = agree & (high | (mid < small / SPIKE_FACTOR))
    return pos[np.nonzero(spike)[0] + 1].astype(np.int64)


def _series_flags(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Dropout and outlier indices of a sampled displacement record."""
    n = x.size
    big = np.max(np.abs(x)) if n else 0.0
    # A true zero crossing has neighbours of opposite sign; a dropout sits inside same-sign data.
    if n > 1:
        prev = np.concatenate([[x[1]], x[:-1]])
        nxt = np.concatenate([x[1:], [prev[-1]]])
        drop = np.nonzero((x == 0.0) & (prev * nxt > 0.0) & (np.minimum(np.abs(prev), np.abs(nxt)) > 0.05 * big))[0]
    else:
        drop = np.zeros(0, dtype=np.int64)
    drop = drop.astype(np.int64)
    if n < 7:
        return drop, np.zeros(0, dtype=np.int64)
    y = x.copy()
    y[drop] = np.nan
    # prediction of each interior sample from its four neighbours (cubic through them): the error on
    # a smooth oscillation sampled >= 10 times per period is < 2 % of its amplitude; a spike stands out
    def deviations(v):
        dev = np.full(n, np.nan)
        dev[2:-2] = np.abs(v[2:-2] - (-v[:-4] + 4.0 * v[1:-3] + 4.0 * v[3:-1] - v[4:]) / 6.0)
        return dev

    dev = deviations(y)
    finite = np.isfinite(dev)
    sigma = 1.4826 * np.median(dev[finite]) if finite.any() else 0.0
    thresh = max(SERIES_OUTLIER_SIGMAS * sigma, SERIES_OUTLIER_FRACTION * big)
    # remove the worst sample and look again: a spike also spoils its neighbours' predictions. Only
    # the five deviations around a removed sample change, so a heap with stale entries skipped keeps
    # this greedy loop at O(n log n) (it was a full recomputation per spike)
    heap = [(-d, i) for i, d in enumerate(dev) if np.isfinite(d) and d > thresh]
    heapq.heapify(heap)
    found = []
    limit = max(n // 10, 1)
    while heap and len(found) < limit:
        d, j = heapq.heappop(heap)
        if -d != dev[j] or not dev[j] > thresh:
            continue                      # stale (its neighbourhood changed) or no longer an outlier
        found.append(j)
        y[j] = np.nan
        for i in range(max(j - 2, 2), min(j + 3, n - 2)):
            dev[i] = abs(y[i] - (-y[i - 2] + 4.0 * y[i - 1] + 4.0 * y[i + 1] - y[i + 2]) / 6.0)
            if np.isfinite(dev[i]) and dev[i] > thresh:
                heapq.heappush(heap, (-dev[i], i))
    outl = np.asarray(sorted(found), dtype=np.int64)
    return drop, outl


def _lines_text(lines: np.ndarray, limit: int = 8) -> str:
    items = [str(int(v)) for v in lines[:limit]]
    more = f" and {lines.size - limit} more" if lines.size > limit else ""
    return ", ".join(items) + more


def read_measured(path: str | Path, device=None) -> MeasuredFile:
    """Read and validate one measured-data CSV file.

    Parameters
    ----------
    path : str or Path
        The CSV file.
    device : emfield.Device or None
        Device description used for plausibility bounds (coil height for displacements); without it
        implausible values only produce warnings.

    Returns
    -------
    MeasuredFile
        Kind, rows, data and warnings (each also logged at WARNING level).

    Raises
    ------
    MeasuredDataError
        One message naming file, line and column of the first problem.
    """
    p = Path(path)
    spath = str(p)
    raw = _read_bytes(p)
    digest = hashlib.sha256(raw).hexdigest()    # one measurement given twice is refused by its bytes
    text_lines = _lines_of(p, raw)
    del raw
    header, header_line, units = _read_header(p, text_lines)
    kind, drive_col = _classify(spath, header, header_line)
    position = _series_position(spath, text_lines, header_line, kind, drive_col)
    parsed = _parse_fast(header, text_lines, header_line)
    if parsed is None:
        rows = _data_rows(spath, text_lines, header_line)
        if not rows:
            raise _fail(spath, header_line, None, "the file has a header but no data rows")
        parsed = _parse_table(spath, header, rows)
    else:
        _check_converged(spath, parsed[0], parsed[2])
    del text_lines
    values, sweep_col, lines = parsed
    _check_magnitude(spath, values, lines)
    n_rows = lines.size
    warnings: list[str] = []
    plaus = _Plausibility(device if not units else None, warnings)
    if "response_unit" in units:
        u = units["response_unit"]
        warnings.append(f"{spath}: the response (amplitude_m / displacement_m) is declared in {u} (uncalibrated "
                        f"sensor units): the diagnosis works in {u}: its sentences print amplitudes in µ{u} (10⁻⁶ {u}), "
                        f"the values of the JSON keys ending in _m are in {u}, and k_nl/k is per {u}²; no absolute SI "
                        f"value follows")
    if "drive_unit" in units:
        u = units["drive_unit"]
        warnings.append(f"{spath}: the drive column is declared in {u} (uncalibrated): the gain and the force per "
                        f"unit mass are per {u}, and with three levels or more a drive not proportional to {u} "
                        f"(drive_exponent) is among the candidates")
    out: dict = {}
    if kind == "frequency_sweep":
        _check_swapped_sweep(spath, values, lines, drive_col, header_line)
        _check_sign(spath, values, lines, "frequency_Hz", True, "frequency")
        _check_sign(spath, values, lines, "amplitude_m", False, "amplitude")
        _check_sign(spath, values, lines, drive_col, False, "drive amplitude")
        if np.max(values["frequency_Hz"]) < MIN_PLAUSIBLE_FREQUENCY_HZ:
            warnings.append(f"{spath}: column 'frequency_Hz': every frequency is below {MIN_PLAUSIBLE_FREQUENCY_HZ:g} Hz "
                            f"(largest {np.max(values['frequency_Hz']):g}); if these are kHz, multiply by 1000 — "
                            f"the diagnosis reads them as Hz")
        plaus.frequency(spath, values["frequency_Hz"], lines)
        plaus.displacement(spath, values["amplitude_m"], lines, "amplitude_m")
        if drive_col.startswith("current"):
            plaus.current(spath, values[drive_col], lines, drive_col)
        out["sweeps"] = tuple(_split_sweeps(spath, values, sweep_col, lines, drive_col, warnings))
    elif kind == "ring_down":
        _check_increasing(spath, values["time_s"], lines, "time_s", values["displacement_m"])
        plaus.displacement(spath, values["displacement_m"], lines, "displacement_m")
        valid = _flag_series(spath, values["displacement_m"], lines, "displacement_m", warnings)
        out["ring_down"] = RingDown(spath, values["time_s"], values["displacement_m"], lines, valid)
    elif kind == "static_curve":
        plaus.displacement(spath, values["displacement_m"], lines, "displacement_m")
        if n_rows < MIN_SWEEP_POINTS:
            raise _fail(spath, int(lines[0]), None, f"a static curve needs at least {MIN_SWEEP_POINTS} points, "
                        f"got {n_rows}")
        valid = _flag_static(spath, values["displacement_m"], values["force_N"], lines, warnings)
        out["static"] = StaticCurve(spath, values["displacement_m"], values["force_N"], lines, valid)
    else:
        _check_increasing(spath, values["time_s"], lines, "time_s", values["displacement_m"])
        plaus.displacement(spath, values["displacement_m"], lines, "displacement_m")
        if drive_col == "current_A":
            plaus.current(spath, values[drive_col], lines, drive_col)
        valid = _flag_series(spath, values["displacement_m"], lines, "displacement_m", warnings)
        if drive_col == "base_acceleration_m_s2" and position is None:
            warnings.append(f"{spath}: no '# position = relative' line before the header: displacement_m is read as the "
                            f"position relative to the base, along the axis of base_acceleration_m_s2")
        out["series"] = TimeSeries(spath, drive_col, values["time_s"], values[drive_col],
                                   values["displacement_m"], values.get("voltage_V"), lines, valid,
                                   position or "relative")
    for w in warnings:
        log.warning(w)
    return MeasuredFile(spath, kind, n_rows, warnings=tuple(warnings), units=units, sha256=digest, **out)


def _series_position(path: str, lines: list[str], header_line: int, kind: str, drive_col: str | None) -> str | None:
    """The ``# position = relative | absolute`` key of a base-excited time series (None: not given).

    Relative: the magnet's position relative to the base, along the axis of the base acceleration
    (fitted as m·x'' + internal force = −m·a_base). Absolute: in the room, along the same axis (the
    base's displacement is integrated from its acceleration). The key is an error on any other kind
    of file."""
    found = None
    for lineno, raw in enumerate(lines[:header_line - 1], start=1):
        m = _POSITION_LINE.match(raw.strip())
        if m is None:
            continue
        if kind != "time_series" or drive_col != "base_acceleration_m_s2":
            raise _fail(path, lineno, None, "'# position = ...' applies only to a time series driven by "
                        "base_acceleration_m_s2")
        value = m.group(1).strip().lower()
        if value not in BASE_POSITIONS:
            raise _fail(path, lineno, None, f"position: expected one of {', '.join(BASE_POSITIONS)}, got "
                        f"{m.group(1).strip()!r}")
        found = value
    return found


def _split_sweeps(path, values, sweep_col, lines, drive_col, warnings) -> list[FrequencySweep]:
    n = lines.size
    down = np.asarray(sweep_col) == "down" if sweep_col is not None else np.zeros(n, dtype=bool)
    drive = values[drive_col]
    # one sweep per (drive level, direction), in order of first appearance
    distinct, inverse = np.unique(drive, return_inverse=True)
    level_of = np.array([_level_key(d) for d in distinct])
    levels, level_index = np.unique(level_of, return_inverse=True)
    code = level_index[inverse.reshape(-1)] * 2 + down
    codes, first = np.unique(code, return_index=True)
    sweeps = []
    for c in codes[np.argsort(first)]:
        idx = np.nonzero(code == c)[0].astype(np.int64)
        level, way = float(levels[c // 2]), ("down" if c % 2 else "up")
        f = values["frequency_Hz"][idx]
        a = values["amplitude_m"][idx]
        ln = lines[idx]
        label = f"{_format_drive(drive_col, level)} {way} sweep"
        if idx.size < MIN_SWEEP_POINTS:
            raise _fail(path, int(ln[0]), "frequency_Hz", f"the {label} has {idx.size} point(s); "
                        f"a sweep needs at least {MIN_SWEEP_POINTS}")
        d = np.diff(f)
        bad = np.nonzero(d <= 0.0)[0] if way == "up" else np.nonzero(d >= 0.0)[0]
        if bad.size:
            i = bad[0] + 1
            trend = "increase" if way == "up" else "decrease"
            raise _fail(path, int(ln[i]), "frequency_Hz", f"rows of the {label} are in measurement order, so the "
                        f"frequency must {trend}: got {f[i]:g} Hz after {f[i - 1]:g} Hz (line {int(ln[i - 1])})")
        valid = np.ones(idx.size, dtype=bool)
        if "converged" in values:
            unsolved = np.nonzero(values["converged"][idx] == 0.0)[0]
            if unsolved.size:
                valid[unsolved] = False
                a = np.where(valid, a, 0.0)
                warnings.append(f"{path}: ignored {unsolved.size} unconverged simulated point(s) of the {label} "
                                f"(lines {_lines_text(ln[unsolved])}, converged = 0)")
        zeros = np.nonzero((a == 0.0) & valid)[0]
        if zeros.size:
            valid[zeros] = False
            warnings.append(f"{path}: ignored {zeros.size} zero amplitude reading(s) of the {label} as dropouts "
                            f"(lines {_lines_text(ln[zeros])})")
        spikes = _sweep_spikes(np.where(valid, a, 0.0))
        if spikes.size:
            valid[spikes] = False
            warnings.append(f"{path}: ignored {spikes.size} outlier(s) of the {label} (more than {SPIKE_FACTOR:g}x "
                            f"away from both neighbours, which agree): lines {_lines_text(ln[spikes])}")
        if valid.sum() < MIN_SWEEP_POINTS:
            raise _fail(path, int(ln[0]), "amplitude_m", f"the {label} keeps {int(valid.sum())} usable point(s) "
                        f"after ignoring dropouts/outliers; a sweep needs at least {MIN_SWEEP_POINTS}")
        phase = values["phase_rad"][idx] if "phase_rad" in values else None
        offset = values["offset_m"][idx] if "offset_m" in values else None
        sweeps.append(FrequencySweep(path, drive_col, float(drive[idx[0]]), str(way), f, a, phase, offset, ln, valid))
    return sweeps


def _flag_series(path, x, lines, column, warnings) -> np.ndarray:
    valid = np.ones(x.size, dtype=bool)
    drop, outl = _series_flags(x)
    if drop.size:
        valid[drop] = False
        warnings.append(f"{path}: column '{column}': ignored {drop.size} zero reading(s) inside same-sign data as "
                        f"dropouts (lines {_lines_text(lines[drop])})")
    if outl.size:
        valid[outl] = False
        warnings.append(f"{path}: column '{column}': ignored {outl.size} outlier sample(s) far from the cubic "
                        f"through their neighbours (lines {_lines_text(lines[outl])})")
    return valid


def _flag_static(path, z, f, lines, warnings) -> np.ndarray:
    valid = np.ones(z.size, dtype=bool)
    if z.size >= 8 and np.ptp(z) > 0:
        coef = np.polyfit(z, f, 3)
        r = f - np.polyval(coef, z)
        sigma = 1.4826 * np.median(np.abs(r - np.median(r)))
        scale = max(sigma, 1e-12 * max(np.max(np.abs(f)), 1e-300))
        bad = np.nonzero(np.abs(r) > 8.0 * scale)[0]
        if bad.size and bad.size <= z.size // 4:
            valid[bad] = False
            warnings.append(f"{path}: column 'force_N': ignored {bad.size} outlier(s) more than 8 robust sigmas off "
                            f"a cubic through the curve (lines {_lines_text(lines[bad])})")
    return valid


def _updown_outliers(sweeps: Sequence[FrequencySweep], warnings: list[str]) -> None:
    """Flag points of a sweep that stand SPIKE_FACTOR above (or below) both neighbours and the other
    direction's sweep of the same level at the same frequency, where the neighbours agree with the
    other sweep within NEIGHBOUR_AGREEMENT (no hysteresis there). Near a resonance the neighbours
    of a point differ too much for the one-sweep rule; the other direction tells a spike from a
    sharp peak (a resonance is measured by both sweeps)."""
    by_level: dict[float, dict[str, FrequencySweep]] = {}
    for s in sweeps:
        by_level.setdefault(_level_key(s.drive), {})[s.direction] = s
    for pair in by_level.values():
        if "up" not in pair or "down" not in pair:
            continue
        for me, other in ((pair["up"], pair["down"]), (pair["down"], pair["up"])):
            ov = other.valid
            fo, ao = other.frequency_Hz[ov], other.amplitude_m[ov]
            order = np.argsort(fo)
            fo, ao = fo[order], ao[order]
            bad = _updown_spikes(me, fo, ao)
            if bad.size:
                me.valid[bad] = False
                label = f"{_format_drive(me.drive_column, me.drive)} {me.direction} sweep"
                warnings.append(f"{me.path}: ignored {bad.size} outlier(s) of the {label} (more than "
                                f"{SPIKE_FACTOR:g}x away from both neighbours and from the {other.direction} sweep "
                                f"at the same frequency, which agree): lines {_lines_text(me.lines[bad])}")
                log.warning(warnings[-1])


def _updown_spikes(me: FrequencySweep, fo: np.ndarray, ao: np.ndarray) -> np.ndarray:
    """Rows of ``me`` that the other direction (frequencies ``fo`` ascending, amplitudes ``ao``)
    shows to be isolated spikes (see :func:`_updown_outliers`)."""
    idx = np.nonzero(me.valid)[0]
    if idx.size < 3 or fo.size < 2:
        return np.zeros(0, dtype=np.int64)
    i, lo, hi = idx[1:-1], idx[:-2], idx[2:]
    a, al, ah = me.amplitude_m[i], me.amplitude_m[lo], me.amplitude_m[hi]
    f = me.frequency_Hz[i]
    j = np.searchsorted(fo, f)
    jc = np.clip(j, 1, fo.size - 1)
    same = (j > 0) & (j < fo.size) & np.isclose(fo[jc], f, rtol=1e-9, atol=0.0)
    ref = ao[jc]
    up_next = j + 1 < fo.size
    before, after = ao[jc - 1], ao[np.minimum(jc + 1, fo.size - 1)]

    def close(x, y):
        return np.maximum(x, y) < NEIGHBOUR_AGREEMENT * np.minimum(x, y)

    positive = np.minimum(np.minimum(al, ah), ref) > 0
    # an upper branch's last point before its jump has its own previous point on that branch (the
    # rule needs both neighbours low, beside the other direction): only a one-point branch could be
    # called, and the Duffing response has none 3x above both neighbours (tests/resonator/diagnosis/test_jump_rules.py)
    spike = (a > SPIKE_FACTOR * np.maximum(np.maximum(al, ah), ref)) | \
        (a < np.minimum(np.minimum(al, ah), ref) / SPIKE_FACTOR)
    # the neighbours of a down sweep are mirrored; accept either order
    agree = up_next & ((close(al, before) & close(ah, after)) | (close(al, after) & close(ah, before)))
    return i[same & positive & spike & agree].astype(np.int64)


def _bin_dense(f: MeasuredFile, max_points: int, warnings: list[str]) -> MeasuredFile:
    """The file with each sweep of more than ``max_points`` usable points binned (and said)."""
    if not any(int(s.valid.sum()) > max_points for s in f.sweeps):
        return f
    sweeps, notes = [], []
    for s in f.sweeps:
        v = s.valid
        if int(v.sum()) <= max_points:
            sweeps.append(s)
            continue
        b = bin_sweep(s.frequency_Hz[v], s.amplitude_m[v], SWEEP_BINS)
        sweeps.append(FrequencySweep(
            s.path, s.drive_column, s.drive, s.direction, b.frequency_Hz, b.values(s.amplitude_m[v], positive=True),
            None if s.phase_rad is None else b.values(s.phase_rad[v]),
            None if s.offset_m is None else b.values(s.offset_m[v]),
            s.lines[v][b.start], np.ones(b.start.size, dtype=bool)))
        cut = f", cut at {b.jumps.size} jump(s)" if b.jumps.size else ""
        notes.append(f"{s.path}: the {s.label} sweep has {int(v.sum())} usable points: the diagnosis fits "
                     f"{b.start.size} bins of about {int(np.median(b.count))} consecutive points each (mean "
                     f"frequency, mean response corrected for its curvature across the bin{cut}; raw noise "
                     f"{b.noise_rel:.2%} per point), which bounds the fitting cost")
    for w in notes:
        log.warning(w)
    warnings.extend(notes)
    return dataclasses.replace(f, sweeps=tuple(sweeps), warnings=f.warnings + tuple(notes))


def _check_level_scales(sweeps: Sequence[FrequencySweep]) -> None:
    """Refuse a sweep level written in another unit (see LEVEL_SCALE_FACTOR), naming it and its lines:
    otherwise the fit of all levels fails and blames the resonance."""
    by_level: dict[float, list[FrequencySweep]] = {}
    for s in sweeps:
        by_level.setdefault(_level_key(s.drive_peak), []).append(s)
    if len(by_level) < 2:
        return
    drives = np.array(list(by_level))
    if not np.all(drives > 0):
        return                             # a zero drive is named where the fit needs the drive
    peak = np.array([max(float(np.max(s.amplitude_m[s.valid], initial=0.0)) for s in group)
                     for group in by_level.values()])
    if not np.all(peak > 0):
        return
    log_drive, log_gain = np.log10(drives), np.log10(peak / drives)
    limit = math.log10(LEVEL_SCALE_FACTOR)
    groups = list(by_level.values())
    for i, group in enumerate(groups):
        others = np.arange(drives.size) != i
        d_drive = log_drive[i] - np.median(log_drive[others])
        d_gain = log_gain[i] - np.median(log_gain[others])
        if abs(d_drive) < limit or abs(d_gain) < limit:
            continue
        s = group[0]
        decades = round(d_drive / 3) * 3
        hint = (f"{s.drive_column} = {s.drive:g} looks like milli-units (mA, mN) written in the column's unit: "
                f"divide this level by 1000" if decades == 3 and abs(d_gain + 3) < 1
                else f"this level looks {10 ** abs(d_drive):.3g} times off (another unit?)")
        if drives.size == 2:
            t = groups[1 - i][0]
            raise _fail(s.path, int(s.lines[0]), s.drive_column,
                        f"the levels {_format_drive(s.drive_column, s.drive)} and "
                        f"{_format_drive(t.drive_column, t.drive)} disagree: their drives differ "
                        f"{10 ** abs(d_drive):.3g} times and their amplitudes per unit drive "
                        f"{10 ** abs(d_gain):.3g} times; one of them is in another unit")
        raise _fail(s.path, int(s.lines[0]), s.drive_column,
                    f"the {_format_drive(s.drive_column, s.drive)} level (lines {min(int(g.lines.min()) for g in group)}–"
                    f"{max(int(g.lines.max()) for g in group)}) "
                    f"disagrees with the other levels: its drive is {10 ** abs(d_drive):.3g} times "
                    f"{'larger' if d_drive > 0 else 'smaller'} and its amplitude per unit drive "
                    f"{10 ** abs(d_gain):.3g} times {'larger' if d_gain > 0 else 'smaller'}; {hint}")


def _distinct_paths(paths) -> list:
    """``paths`` as a list, refusing one file named twice (also through another spelling or a link):
    a measurement counted twice would halve its noise and double its weight."""
    if isinstance(paths, (str, bytes, Path)):
        raise ArgumentTypeError(f"read_measured_set: paths expected a sequence of file paths, got the single "
                        f"{type(paths).__name__} {paths!r}; pass [{paths!r}] (or use read_measured for one file)")
    try:
        paths = list(paths)
    except TypeError:
        raise ArgumentTypeError(f"read_measured_set: paths expected a sequence of file paths, got "
                        f"{type(paths).__name__}") from None
    seen: dict[tuple[int, int], str] = {}
    for p in paths:
        if not isinstance(p, (str, Path)):
            raise ArgumentTypeError(f"read_measured_set: paths expected str or Path items, got {type(p).__name__} {p!r}")
        try:
            st = os.stat(p)
        except OSError:
            continue                      # read_measured names the missing file
        key = (st.st_dev, st.st_ino)
        if key in seen:
            same = "" if str(seen[key]) == str(p) else f" (as {seen[key]})"
            raise MeasuredDataError(f"{p}: the same file is given twice{same}; each measurement counts once: "
                                    f"give it once")
        seen[key] = p
    return paths


def _check_distinct_contents(files) -> None:
    """Two files with the same bytes are one measurement copied (independent noise never repeats)."""
    first: dict[str, str] = {}
    for f in files:
        if f.sha256 and first.setdefault(f.sha256, f.path) != f.path:
            raise MeasuredDataError(f"{f.path}: the same contents as {first[f.sha256]} (a copy of one measurement); "
                                    f"each measurement counts once: give it once")


def read_measured_set(paths: Sequence[str | Path], device=None,
                      max_sweep_points: int | None = MAX_SWEEP_POINTS) -> MeasuredSet:
    """Read several files (any mix of kinds) into one :class:`MeasuredSet`.

    Parameters
    ----------
    paths : sequence of str or Path
        The CSV files (at least one).
    device : emfield.Device or None
        See :func:`read_measured`.
    max_sweep_points : int or None
        A sweep with more usable points is binned (:mod:`resonator.diagnosis.sweeps._binning`) into about
        ``SWEEP_BINS`` points, said in the warnings; None keeps every point.
    """
    if not paths:
        raise MeasuredDataError("no measured-data files given")
    files = tuple(read_measured(p, device) for p in _distinct_paths(paths))
    _check_distinct_contents(files)
    warnings = [w for f in files for w in f.warnings]
    _updown_outliers([s for f in files for s in f.sweeps], warnings)
    if max_sweep_points is not None:
        files = tuple(_bin_dense(f, max_sweep_points, warnings) for f in files)
    columns = {s.drive_column for f in files for s in f.sweeps}
    if len(columns) > 1:
        raise MeasuredDataError("the sweep files use different drive columns (" + ", ".join(sorted(columns))
                                + "); one diagnosis needs one kind of drive")
    _check_level_scales([s for f in files for s in f.sweeps])
    units: dict[str, str] = {}
    for f in files:
        for k, v in f.units.items():
            if units.setdefault(k, v) != v:
                raise MeasuredDataError(f"{f.path}: {k} = {v}, but another file declares {units[k]}; one diagnosis "
                                        f"needs one unit per quantity")
    if device is None:
        msg = ("no device file given: plausibility of amplitudes and currents is only checked against generic "
               "bounds, and every parameter comes from the data")
        log.warning(msg)
        warnings.append(msg)
    return MeasuredSet(files, tuple(warnings), units)
