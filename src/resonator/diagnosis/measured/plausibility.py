"""Plausibility of measured data against the device (or generic bounds), and the readings the diagnosis
does not use: dropouts, isolated spikes and outliers, each said with its lines."""

from __future__ import annotations

import heapq
import logging
import math
from typing import Sequence

import numpy as np

from emfield.device import NATURAL_FREQUENCY_RANGE_HZ
from resonator.diagnosis.common._noise import branch_rel_noise
from resonator.diagnosis.measured.schema import FrequencySweep, _fail, _format_drive, _level_key, _lines_text

log = logging.getLogger(__name__)

MIN_PLAUSIBLE_FREQUENCY_HZ = 5.0   # a sweep entirely below this is most likely kHz written as Hz
# A device's natural frequency this many times outside the measured band is another unit or another device.
DEVICE_BAND_FACTOR = 100.0
# Sweep levels: one whose drive and whose amplitude per unit drive both stand this many times apart
# from the other levels' is a level written in another unit (mA as A); a nonlinearity changes the
# amplitude per drive by a few times, not by two decades while the drive also jumps two decades.
LEVEL_SCALE_FACTOR = 100.0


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
