"""The measured-data file format: the kinds of file and their columns, the records read from them, and
the one error naming the file, the line and the column."""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

import numpy as np

from emfield.errors import InputError
from resonator._csv import SWEEP_COLUMNS, TIME_SERIES_COLUMNS

SWEEP_DRIVE_COLUMNS = ("current_rms_A", "current_peak_A", "force_peak_N", "base_acceleration_peak_m_s2")
SERIES_DRIVE_COLUMNS = ("current_A", "force_N", "base_acceleration_m_s2")
MIN_SWEEP_POINTS = 5


# "# response_unit = strain" or "# drive_unit: V" before the header: uncalibrated sensor units
_UNIT_LINE = re.compile(r"^#\s*(response_unit|drive_unit)\s*[:=]\s*(\S.*)$", re.IGNORECASE)
# "# position = relative" before the header of a base-excited time series: what displacement_m holds
_POSITION_LINE = re.compile(r"^#\s*position\s*[:=]\s*(\S.*)$", re.IGNORECASE)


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


def _fail(path: str, line: int | None, column: str | None, message: str) -> MeasuredDataError:
    where = path + (f":{line}" if line is not None else "") + (f": column '{column}'" if column else "")
    return MeasuredDataError(f"{where}: {message}")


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


def _lines_text(lines: np.ndarray, limit: int = 8) -> str:
    items = [str(int(v)) for v in lines[:limit]]
    more = f" and {lines.size - limit} more" if lines.size > limit else ""
    return ", ".join(items) + more
