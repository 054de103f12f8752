"""Validated API (private; numpy arrays, no objects): the signed extremum of every half cycle of a measured free decay.

Half cycles are cut at zero crossings with hysteresis: the sign changes only when the signal
passes beyond ±HYSTERESIS_SIGMAS noise sigmas, so noise near a crossing (many sign flips when
the record is sampled much faster than it oscillates) does not split a half cycle. Each extremum
is the vertex of a least-squares parabola through the samples within ±PEAK_WINDOW_PERIODS of a
period around the largest sample (the three samples around it when fewer than
MIN_WINDOW_SAMPLES fall within that window), which
averages the noise instead of picking its largest excursion.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["half_cycle_extrema", "HYSTERESIS_SIGMAS", "CUTOFF_SIGMAS"]

HYSTERESIS_SIGMAS = 5.0       # a crossing: the signal goes beyond ± this many noise sigmas
CUTOFF_SIGMAS = 10.0          # extrema stop where they sink below this many noise sigmas
PEAK_WINDOW_PERIODS = 1.0 / 12.0   # parabola over ±30° of phase around a peak
MIN_WINDOW_SAMPLES = 8        # fewer samples in that half window: the three-sample parabola
# a half cycle whose duration is off the median by more than this factor ends the usable record
HALF_PERIOD_TOLERANCE = 1.5


def _noise(x: np.ndarray) -> float:
    """Sample noise σ from the running second difference (var = 6σ² for white noise)."""
    return float(np.median(np.abs(np.diff(x, 2))) / math.sqrt(6.0)) if x.size > 3 else 0.0


def _segments(x: np.ndarray, h: float) -> list[tuple[int, int, int]]:
    """(start, stop, sign) of each complete half cycle: runs of one sign with hysteresis ±h."""
    n = x.size
    state = np.where(x > h, 1, np.where(x < -h, -1, 0))
    last = np.maximum.accumulate(np.where(state != 0, np.arange(n), -1))
    filled = np.where(last >= 0, state[np.maximum(last, 0)], 0)
    cuts = np.flatnonzero(np.diff(filled)) + 1
    bounds = np.concatenate([[0], cuts, [n]])
    segs = [(int(a), int(b), int(filled[a])) for a, b in zip(bounds[:-1], bounds[1:])]
    # the first and last half cycles may be cut by the record; a run before the first crossing has no sign
    return [s for s in segs[1:-1] if s[2] != 0]


def _vertex(t: np.ndarray, x: np.ndarray, i: int, hw: int, omega: float) -> tuple[float, float] | None:
    """Time and value of the peak at sample i from a parabola through samples i-hw .. i+hw."""
    if i - hw < 0 or i + hw >= x.size:
        return None
    if hw == 1:
        y0, y1, y2 = x[i - 1], x[i], x[i + 1]
        den = y0 - 2 * y1 + y2
        d = 0.5 * (y0 - y2) / den if den != 0 else 0.0
        d = float(np.clip(d, -0.5, 0.5))
        return t[i] + d * (t[i + 1] - t[i - 1]) / 2, y1 - 0.25 * (y0 - y2) * d
    tau = t[i - hw:i + hw + 1] - t[i]
    y = x[i - hw:i + hw + 1]
    c2, c1, c0 = np.polyfit(tau, y, 2)
    if c2 == 0.0 or np.sign(c2) == np.sign(y[hw]):
        return None                         # not a peak: no vertex of the right curvature
    tv = -c1 / (2.0 * c2)
    if abs(tv) > tau[-1]:
        return None
    # a parabola fitted to a cosine over ±w rad has its vertex w⁴/280 low (relative): undone here
    w = omega * tau[-1]
    return t[i] + tv, (c0 - c1 * c1 / (4.0 * c2)) / (1.0 - w ** 4 / 280.0)


def half_cycle_extrema(t: np.ndarray, x: np.ndarray, valid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Signed extrema of each complete half cycle, stopping where they sink into the noise.

    Parameters
    ----------
    t : ndarray
        Sample times, s (increasing).
    x : ndarray
        Displacement, m.
    valid : ndarray of bool
        Samples to use (dropouts and outliers excluded).

    Returns
    -------
    t_s, extrema_m : ndarray
        Times, s, and signed values, m, of the extrema in time order.
    """
    t, x = t[valid], x[valid]
    empty = (np.zeros(0), np.zeros(0))
    noise = _noise(x)
    segs = _segments(x, HYSTERESIS_SIGMAS * noise)
    if not segs:
        return empty
    peaks = [a + int(np.argmax(s * x[a:b])) for a, b, s in segs]
    # half period from the crossings; the parabola window from it
    half = float(np.median(np.diff(t[[a for a, _, _ in segs]]))) if len(segs) > 1 else t[-1] - t[0]
    dt = float(np.median(np.diff(t)))
    omega = math.pi / half if half > 0 else 0.0
    hw = int(round(PEAK_WINDOW_PERIODS * 2.0 * half / dt)) if dt > 0 else 1
    hw = hw if hw >= MIN_WINDOW_SAMPLES else 1
    tt, ee = [], []
    for i in peaks:
        v = _vertex(t, x, i, hw, omega)
        if v is None:
            break
        tt.append(v[0])
        ee.append(v[1])
    tt, ee = np.asarray(tt), np.asarray(ee)
    if ee.size == 0:
        return empty
    keep = np.abs(ee) > CUTOFF_SIGMAS * noise
    if ee.size > 1:
        gaps = np.diff(tt)
        regular = (gaps < HALF_PERIOD_TOLERANCE * half) & (gaps > half / HALF_PERIOD_TOLERANCE)
        keep[1:] &= regular
    last = int(np.argmin(keep)) if not keep.all() else keep.size
    return tt[:last], ee[:last]
