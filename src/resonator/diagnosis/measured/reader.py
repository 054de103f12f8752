"""Reading measured-data CSV files: bounded reads, the header, the numeric block, the structural checks,
and the set of files of one diagnosis (:func:`read_measured`, :func:`read_measured_set`)."""

from __future__ import annotations

import csv
import dataclasses
import hashlib
import logging
import math
import os
import stat
from pathlib import Path
from typing import Sequence

import numpy as np

from emfield.errors import ArgumentTypeError, regular_file_stat
from resonator.diagnosis.sweeps._binning import MAX_SWEEP_POINTS, SWEEP_BINS, bin_sweep
from resonator.diagnosis.common.vocabulary import BASE_POSITIONS
from resonator.diagnosis.measured.schema import (
    FrequencySweep,
    MIN_SWEEP_POINTS,
    MeasuredDataError,
    MeasuredFile,
    MeasuredSet,
    RingDown,
    StaticCurve,
    TimeSeries,
    _POSITION_LINE,
    _UNIT_LINE,
    _classify,
    _fail,
    _format_drive,
    _level_key,
    _lines_text,
)
from resonator.diagnosis.measured.plausibility import (
    GENERIC_MAX_DISPLACEMENT_M,
    MIN_PLAUSIBLE_FREQUENCY_HZ,
    SPIKE_FACTOR,
    _Plausibility,
    _check_level_scales,
    _flag_series,
    _flag_static,
    _sweep_spikes,
    _updown_outliers,
)

__all__ = ["read_measured", "read_measured_set"]

log = logging.getLogger(__name__)


# Reading bounds: a 5M-row file takes ~1.3 GB and a minute to read; anything larger is binned or
# split first. The first block is probed for NUL bytes (no CSV text has one).
MAX_DATA_FILE_BYTES = 512 * 2 ** 20
MAX_DATA_LINES = 5_000_000
BINARY_PROBE_BYTES = 64 * 1024
# No reading in any unit comes near this (an epoch time in ns is 1.7e18); amplitudes near 1e91 made
# the fits overflow float64 (1e50 still fitted): the bound keeps a wide margin to both.
MAX_ABS_VALUE = 1e30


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
