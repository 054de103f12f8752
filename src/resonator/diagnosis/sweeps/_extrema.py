"""Validated API (private; numpy arrays, no objects): the signed extremum of every half cycle of a measured free decay.

Half cycles are cut at zero crossings with hysteresis: the sign changes only when the signal
passes beyond ±HYSTERESIS_SIGMAS noise sigmas, so noise near a crossing (many sign flips when
the record is sampled much faster than it oscillates) does not split a half cycle. Each extremum
is the vertex of a least-squares parabola through the samples within ±PEAK_WINDOW_PERIODS of a
period around the middle of the half cycle (the three samples around it when fewer than
MIN_WINDOW_SAMPLES fall within that window), re-centred on its vertex. The window is placed from
the crossings, not at the largest sample: the largest of many noisy samples is biased upwards by
the noise (20-30 % at ten noise sigmas on a record sampled 75 times a period), a bias that grows
as the decay sinks and reads as amplitude-dependent damping.

A clipped record (a sensor or an amplifier at its limit) has flat tops: runs of samples at the
record's extreme value where a sinusoid through that peak would change by more than the data's
resolution. Those half cycles are left out (:class:`RingDownExtrema` counts them).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from resonator.diagnosis.common._noise import resolution_sd

__all__ = ["half_cycle_extrema", "ringdown_extrema", "RingDownExtrema", "HYSTERESIS_SIGMAS", "CUTOFF_SIGMAS"]

HYSTERESIS_SIGMAS = 5.0       # a crossing: the signal goes beyond ± this many noise sigmas
CUTOFF_SIGMAS = 10.0          # extrema stop where they sink below this many noise sigmas
PEAK_WINDOW_PERIODS = 1.0 / 12.0   # parabola over ±30° of phase around a peak
MIN_WINDOW_SAMPLES = 2        # fewer samples in that half window: the three-sample parabola
CENTRING_STEPS = 3            # window re-centred on its vertex at most this often
FLAT_RUN = 3                  # this many consecutive samples at the extreme value: a flat top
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


@dataclass(frozen=True)
class RingDownExtrema:
    """The usable half-cycle extrema of one free decay and what was left out on the way."""

    t_s: np.ndarray               # times of the extrema, s
    extrema_m: np.ndarray         # signed values, m
    index: np.ndarray             # half-cycle number of each (from 0): a gap in time skips numbers
    clipped_half_cycles: int      # half cycles left out for their flat tops
    clip_levels_m: tuple          # the extreme values the record is clipped at (empty: not clipped)
    gaps_s: tuple                 # (start, end) of each stretch of time without samples, s


def _stretches(t: np.ndarray) -> list[tuple[int, int]]:
    """[start, stop) of the runs of regularly spaced samples: a step beyond HALF_PERIOD_TOLERANCE
    times the median sample interval is a gap in the record."""
    d = np.diff(t)
    if d.size == 0:
        return [(0, t.size)]
    cut = np.flatnonzero(d > HALF_PERIOD_TOLERANCE * float(np.median(d))) + 1
    bounds = np.concatenate([[0], cut, [t.size]])
    return [(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:])]


def _clip_levels(x: np.ndarray, segs, omega: float, dt: float) -> dict[int, float]:
    """Sign -> level of a clipped record: a run of FLAT_RUN samples at the record's extreme value
    (within half the resolution step) where a sinusoid through that peak would move by more than a
    step between neighbours."""
    step = resolution_sd(x) * math.sqrt(12.0)
    tol = max(0.5 * step, 4.0 * np.finfo(np.float64).eps * float(np.max(np.abs(x))))
    out = {}
    for sign in (1, -1):
        level = float(np.max(sign * x)) * sign
        if abs(level) * (1.0 - math.cos(omega * dt)) <= step:
            continue                  # oversampled beyond the resolution: flat tops are the rounding
        at = np.abs(x - level) <= tol
        for a, b, s in segs:
            if s != sign:
                continue
            run = np.diff(np.flatnonzero(np.diff(np.concatenate([[0], at[a:b].astype(np.int8), [0]]))))[::2]
            if run.size and run.max() >= FLAT_RUN:
                out[sign] = level
                break
    return out


def ringdown_extrema(t: np.ndarray, x: np.ndarray, valid: np.ndarray) -> RingDownExtrema:
    """Signed extrema of each complete half cycle, stopping where they sink into the noise.

    Parameters
    ----------
    t : ndarray
        Sample times, s (increasing; a gap in time is bridged by counting the half cycles in it).
    x : ndarray
        Displacement, m.
    valid : ndarray of bool
        Samples to use (dropouts and outliers excluded).
    """
    t, x = t[valid], x[valid]
    noise = _noise(x)
    h = HYSTERESIS_SIGMAS * noise
    parts = [(a, b, _segments(x[a:b], h)) for a, b in _stretches(t)]
    empty = RingDownExtrema(np.zeros(0), np.zeros(0), np.zeros(0, dtype=np.int64), 0, (), ())
    starts = [t[a + sa] for a, _, segs in parts for sa, _, _ in segs]
    if not starts:
        return empty
    # half period from the crossings within a stretch; the parabola window from it
    steps = np.concatenate([np.diff([t[a + sa] for sa, _, _ in segs]) for a, _, segs in parts if len(segs) > 1]
                           or [np.zeros(0)])
    half = float(np.median(steps)) if steps.size else float(t[-1] - t[0])
    dt = float(np.median(np.diff(t))) if t.size > 1 else 0.0
    omega = math.pi / half if half > 0 else 0.0
    hw = int(round(PEAK_WINDOW_PERIODS * 2.0 * half / dt)) if dt > 0 else 1
    hw = hw if hw >= MIN_WINDOW_SAMPLES else 1
    gaps = tuple((float(t[a - 1]), float(t[a])) for a, _, _ in parts[1:])
    all_segs = [(a + sa, a + sb, sg) for a, _, segs in parts for sa, sb, sg in segs]
    clip = _clip_levels(x, all_segs, omega, dt) if all_segs else {}
    tol = max(0.5 * resolution_sd(x) * math.sqrt(12.0), 4.0 * np.finfo(np.float64).eps * float(np.max(np.abs(x))))
    tt, ee, kk = [], [], []
    clipped = 0
    ended = False
    for a, b, segs in parts:
        ts, xs = t[a:b], x[a:b]
        for sa, sb, sg in segs:
            if sg in clip and np.any(np.abs(xs[sa:sb] - clip[sg]) <= tol):
                clipped += 1
                continue
            v = _centred_vertex(ts, xs, sa, sb, sg, hw, omega)
            if v is None:
                if not ee:
                    continue
                ended = True             # no peak of the right curvature: the decay is in the noise
                break
            tt.append(v[0])
            ee.append(v[1])
        if ended:
            break
    if not ee:
        return RingDownExtrema(np.zeros(0), np.zeros(0), np.zeros(0, dtype=np.int64), clipped,
                               tuple(sorted(clip.values())), gaps)
    tt, ee = np.asarray(tt), np.asarray(ee)
    # half-cycle numbers: consecutive within a stretch; across a gap (or a skipped or clipped half
    # cycle) the nearest count of half periods whose parity matches the signs
    kk = [0]
    for i in range(1, tt.size):
        n = max(int(round((tt[i] - tt[i - 1]) / half)), 1)
        if (n % 2 == 1) != (np.sign(ee[i]) != np.sign(ee[i - 1])):
            n += 1 if (tt[i] - tt[i - 1]) / half >= n else -1
            n = max(n, 1)
        kk.append(kk[-1] + n)
    kk = np.asarray(kk, dtype=np.int64)
    keep = np.abs(ee) > CUTOFF_SIGMAS * noise
    if ee.size > 1:
        per = np.diff(tt) / np.diff(kk)
        keep[1:] &= (per < HALF_PERIOD_TOLERANCE * half) & (per > half / HALF_PERIOD_TOLERANCE)
    # the decay is usable up to its first extremum in the noise (or an irregular half cycle)
    first = int(np.argmax(keep)) if keep.any() else keep.size
    rest = keep[first:]
    last = first + (int(np.argmin(rest)) if not rest.all() else rest.size)
    return RingDownExtrema(tt[first:last], ee[first:last], kk[first:last] - (kk[first] if last > first else 0),
                           clipped, tuple(sorted(clip.values())), gaps)


def _centred_vertex(t, x, a, b, sign, hw, omega):
    """The vertex of the half cycle [a, b): the window starts at the middle of the half cycle (the
    crossings' timing, not the noise at the peak) and is re-centred on its vertex."""
    i = (a + b - 1) // 2
    v = None
    for _ in range(CENTRING_STEPS):
        v = _vertex(t, x, i, hw, omega)
        if v is None:
            return None
        j = int(np.clip(np.searchsorted(t, v[0]), 1, t.size - 1))
        j = j if abs(t[j] - v[0]) < abs(t[j - 1] - v[0]) else j - 1
        if j == i:
            break
        i = j
    return v if v is not None and np.sign(v[1]) == sign else None


def half_cycle_extrema(t: np.ndarray, x: np.ndarray, valid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Times, s, and signed values, m, of the usable extrema (:func:`ringdown_extrema`)."""
    r = ringdown_extrema(t, x, valid)
    return r.t_s, r.extrema_m
