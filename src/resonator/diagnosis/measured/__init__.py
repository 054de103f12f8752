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

The package is the public import path; its modules are :mod:`~resonator.diagnosis.measured.schema`
(the kinds of file, their columns and records), :mod:`~resonator.diagnosis.measured.reader` (reading
and structural checks) and :mod:`~resonator.diagnosis.measured.plausibility` (bounds, dropouts and
outliers).
"""

# The bounds stay importable from the package, as from the one module they were in; each is read
# in its own module (monkeypatch it there).
from resonator.diagnosis.measured.plausibility import (
    DEVICE_BAND_FACTOR,
    GENERIC_MAX_DISPLACEMENT_M,
    LEVEL_SCALE_FACTOR,
    MAX_CURRENT_A,
    MIN_PLAUSIBLE_FREQUENCY_HZ,
    NEIGHBOUR_AGREEMENT,
    SERIES_OUTLIER_FRACTION,
    SERIES_OUTLIER_SIGMAS,
    SPIKE_FACTOR,
    SPIKE_TREND_MIN_LOG,
    SPIKE_TREND_SIGMAS,
)
from resonator.diagnosis.measured.reader import (
    BINARY_PROBE_BYTES,
    MAX_ABS_VALUE,
    MAX_DATA_FILE_BYTES,
    MAX_DATA_LINES,
    read_measured,
    read_measured_set,
)
from resonator.diagnosis.measured.schema import (
    MIN_SWEEP_POINTS,
    SERIES_DRIVE_COLUMNS,
    SWEEP_DRIVE_COLUMNS,
    FrequencySweep,
    MeasuredDataError,
    MeasuredFile,
    MeasuredSet,
    RingDown,
    StaticCurve,
    TimeSeries,
)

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
