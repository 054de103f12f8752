"""Validated API: coil drives — current sources (the paper's flow source Sf) and voltage sources (Se).

Every drive packs into the float64 array ``d`` read by :func:`resonator._integrator_kernels.drive_value`:

* :class:`CurrentSine` / :class:`VoltageSine` — ``u(t) = sqrt(2)·rms·sin(2π f t + phase) + offset``;
* :class:`CurrentMultisine` / :class:`VoltageMultisine` — a sum of sines (peak amplitudes);
* :class:`CurrentWaveform` / :class:`VoltageWaveform` — samples on a uniform time grid, linear in
  between, the end values held outside (a battery step is a two-sample waveform).

``quantity`` is ``"current"`` (u in A: the current is imposed, the coil voltage follows) or
``"voltage"`` (u in V: the current is a state, L di/dt = U − R_b i − k_em ż).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from emfield.errors import InputError
from resonator import layout
from resonator._checks import finite_number as _finite
from resonator._checks import finite_vector as _vector

__all__ = [
    "CurrentSine",
    "CurrentMultisine",
    "CurrentWaveform",
    "VoltageSine",
    "VoltageMultisine",
    "VoltageWaveform",
    "Drive",
]

SQRT2 = math.sqrt(2.0)


def _pack_multisine(peak, freq_hz, phase, offset) -> np.ndarray:
    n = peak.shape[0]
    d = np.empty(3 + 3 * n)
    d[0] = layout.D_MULTISINE
    d[1] = n
    d[2] = offset
    d[3::3] = peak
    d[4::3] = 2.0 * math.pi * freq_hz
    d[5::3] = phase
    return d


def _pack_waveform(t, u) -> np.ndarray:
    d = np.empty(4 + u.shape[0])
    d[0] = layout.D_SAMPLED
    d[1] = u.shape[0]
    d[2] = t[0]
    d[3] = t[1] - t[0]
    d[4:] = u
    return d


def _check_waveform(where: str, t, u) -> None:
    if t.shape != u.shape:
        raise InputError(f"{where}: time_s and the values must have the same length ({t.size} vs {u.size})")
    if t.size < 2:
        raise InputError(f"{where}: expected at least 2 samples, got {t.size}")
    dt = np.diff(t)
    if np.any(dt <= 0.0):
        raise InputError(f"{where}: time_s must be strictly increasing")
    if np.max(np.abs(dt - dt[0])) > 1e-9 * abs(dt[0]) + 1e-12 * np.max(np.abs(t)):
        raise InputError(f"{where}: time_s must be uniformly spaced (resample the waveform first)")


class _Sine:
    """Mixin for the single sines: validation, period and packing driven by the subclass field names
    (``_RMS``, ``_OFFSET``), so current and voltage share one implementation."""

    _RMS: str
    _OFFSET: str

    def __post_init__(self) -> None:
        w = type(self).__name__
        object.__setattr__(self, self._RMS, _finite(w, self._RMS, getattr(self, self._RMS), nonneg=True))
        object.__setattr__(self, "frequency_Hz", _finite(w, "frequency_Hz", self.frequency_Hz, positive=True))
        object.__setattr__(self, "phase_rad", _finite(w, "phase_rad", self.phase_rad))
        object.__setattr__(self, self._OFFSET, _finite(w, self._OFFSET, getattr(self, self._OFFSET)))

    @property
    def period_s(self) -> float:
        """Period of the sinusoid, s (used to choose steps and sample rates)."""
        return 1.0 / self.frequency_Hz

    @property
    def peak(self) -> float:
        """Peak amplitude of the sinusoid, A (current) or V (voltage)."""
        return SQRT2 * getattr(self, self._RMS)

    def pack(self) -> np.ndarray:
        return _pack_multisine(np.array([self.peak]), np.array([self.frequency_Hz]),
                               np.array([self.phase_rad]), getattr(self, self._OFFSET))


class _Multisine:
    """Mixin for the sums of sines (field names ``_PEAK``, ``_OFFSET``)."""

    _PEAK: str
    _OFFSET: str

    def __post_init__(self) -> None:
        w = type(self).__name__
        peak = _vector(w, self._PEAK, getattr(self, self._PEAK))
        freq = _vector(w, "frequency_Hz", self.frequency_Hz, positive=True)
        phase = np.zeros_like(freq) if self.phase_rad is None else _vector(w, "phase_rad", self.phase_rad)
        if not (peak.shape == freq.shape == phase.shape):
            raise InputError(f"{w}: {self._PEAK}, frequency_Hz and phase_rad must have the same length "
                             f"({peak.size}, {freq.size}, {phase.size})")
        for name, arr in ((self._PEAK, peak), ("frequency_Hz", freq), ("phase_rad", phase)):
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        object.__setattr__(self, self._OFFSET, _finite(w, self._OFFSET, getattr(self, self._OFFSET)))

    def pack(self) -> np.ndarray:
        return _pack_multisine(getattr(self, self._PEAK), self.frequency_Hz, self.phase_rad,
                               getattr(self, self._OFFSET))


class _Waveform:
    """Mixin for the sampled waveforms (value field name ``_VALUES``)."""

    _VALUES: str

    def __post_init__(self) -> None:
        w = type(self).__name__
        t = _vector(w, "time_s", self.time_s)
        u = _vector(w, self._VALUES, getattr(self, self._VALUES))
        _check_waveform(w, t, u)
        object.__setattr__(self, "time_s", t)
        object.__setattr__(self, self._VALUES, u)

    def pack(self) -> np.ndarray:
        return _pack_waveform(self.time_s, getattr(self, self._VALUES))


# Current and voltage classes are deliberate twins: each field carries its own unit (current_rms_A,
# voltage_rms_V); what they do is written once, in the base classes above.
@dataclass(frozen=True)
class CurrentSine(_Sine):
    """Sinusoidal coil current i(t) = sqrt(2)·current_rms_A·sin(2π·frequency_Hz·t + phase_rad) + offset_A.

    Parameters
    ----------
    current_rms_A : float
        RMS value of the sinusoid, A (>= 0).
    frequency_Hz : float
        Frequency, Hz (> 0).
    phase_rad : float
        Phase at t = 0, rad.
    offset_A : float
        DC offset, A.
    """

    current_rms_A: float
    frequency_Hz: float
    phase_rad: float = 0.0
    offset_A: float = 0.0
    quantity = "current"
    _RMS = "current_rms_A"
    _OFFSET = "offset_A"


@dataclass(frozen=True)
class VoltageSine(_Sine):
    """Sinusoidal terminal voltage U(t) = sqrt(2)·voltage_rms_V·sin(2π f t + phase_rad) + offset_V.

    Parameters
    ----------
    voltage_rms_V : float
        RMS value, V (>= 0).
    frequency_Hz : float
        Frequency, Hz (> 0).
    phase_rad : float
        Phase at t = 0, rad.
    offset_V : float
        DC offset (battery voltage), V.
    """

    voltage_rms_V: float
    frequency_Hz: float
    phase_rad: float = 0.0
    offset_V: float = 0.0
    quantity = "voltage"
    _RMS = "voltage_rms_V"
    _OFFSET = "offset_V"


@dataclass(frozen=True, eq=False)
class CurrentMultisine(_Multisine):
    """Sum of sines i(t) = offset_A + Σ current_peak_A[c]·sin(2π frequency_Hz[c] t + phase_rad[c]).

    Parameters
    ----------
    current_peak_A : array
        Peak amplitude of each component, A.
    frequency_Hz : array
        Frequency of each component, Hz (> 0).
    phase_rad : array or None
        Phase of each component, rad (None = all 0).
    offset_A : float
        DC offset, A.
    """

    current_peak_A: np.ndarray
    frequency_Hz: np.ndarray
    phase_rad: np.ndarray | None = None
    offset_A: float = 0.0
    quantity = "current"
    _PEAK = "current_peak_A"
    _OFFSET = "offset_A"


@dataclass(frozen=True, eq=False)
class VoltageMultisine(_Multisine):
    """Sum of sines U(t) = offset_V + Σ voltage_peak_V[c]·sin(2π frequency_Hz[c] t + phase_rad[c]).

    Parameters
    ----------
    voltage_peak_V : array
        Peak amplitude of each component, V.
    frequency_Hz : array
        Frequency of each component, Hz (> 0).
    phase_rad : array or None
        Phase of each component, rad (None = all 0).
    offset_V : float
        DC offset, V.
    """

    voltage_peak_V: np.ndarray
    frequency_Hz: np.ndarray
    phase_rad: np.ndarray | None = None
    offset_V: float = 0.0
    quantity = "voltage"
    _PEAK = "voltage_peak_V"
    _OFFSET = "offset_V"


@dataclass(frozen=True, eq=False)
class CurrentWaveform(_Waveform):
    """Sampled coil current on a uniform time grid (linear interpolation, end values held).

    Parameters
    ----------
    time_s : array
        Uniformly spaced, strictly increasing sample times, s.
    current_A : array
        Current at each sample time, A.
    """

    time_s: np.ndarray
    current_A: np.ndarray
    quantity = "current"
    _VALUES = "current_A"


@dataclass(frozen=True, eq=False)
class VoltageWaveform(_Waveform):
    """Sampled terminal voltage on a uniform time grid (linear interpolation, end values held).

    Parameters
    ----------
    time_s : array
        Uniformly spaced, strictly increasing sample times, s.
    voltage_V : array
        Voltage at each sample time, V.
    """

    time_s: np.ndarray
    voltage_V: np.ndarray
    quantity = "voltage"
    _VALUES = "voltage_V"


Drive = (CurrentSine, CurrentMultisine, CurrentWaveform, VoltageSine, VoltageMultisine, VoltageWaveform)


def highest_frequency_Hz(drive) -> float | None:
    """Highest frequency content of a periodic drive, Hz; None for a sampled waveform."""
    if isinstance(drive, (CurrentSine, VoltageSine)):
        return drive.frequency_Hz
    if isinstance(drive, (CurrentMultisine, VoltageMultisine)):
        return float(np.max(drive.frequency_Hz))
    return None
