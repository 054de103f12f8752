"""Validated API (private; numpy arrays, no objects): binning of dense frequency sweeps, so the fitting
cost stays bounded.

A sweep of 10⁵ points costs the fits 10⁵ harmonic-balance solutions per evaluation while its
information is that of a few hundred well-averaged points. The usable points (measurement order)
are cut into runs of consecutive points, never across a jump (a step of the log amplitude far
beyond what the noise of the points either side allows), and each run becomes one
point: the mean frequency, and the mean of each response column corrected for the curvature of
the response across the bin (from the neighbouring bin means; a bin mean of a curved response is
biased by y''·var(f)/2, which near a sharp resonance would exceed the averaged noise).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from resonator.diagnosis.common._noise import branch_rel_noise

__all__ = ["SweepBins", "bin_sweep", "relative_noise", "MAX_SWEEP_POINTS", "SWEEP_BINS"]

MAX_SWEEP_POINTS = 2000       # a sweep with more usable points than this is binned
SWEEP_BINS = 300              # ... into about this many bins (more where jumps cut it)
MAX_BINS_FACTOR = 3.0         # ... and at most this many times SWEEP_BINS after halving curved bins
SPLIT_NOISE_FRACTION = 0.5    # a bin is halved while its curvature correction exceeds this many of its sigmas
MAX_SPLIT_ROUNDS = 12
SPLIT_PER_ROUND = 0.25        # ... the worst of them, at most this fraction of SWEEP_BINS a round
MIN_BIN_POINTS = 4
MIN_NOISE_REL = 1e-4          # noise floor of the halving rule (a noise-free record still stops)
JUMP_WINDOW = 16              # a jump: the mean log amplitude of this many points either side differs
JUMP_SIGMAS = 8.0             # ... by more than this many sigmas of that difference
JUMP_MIN_LOG_STEP = math.log(1.1)   # ... and by more than a 10 % change


@dataclass(frozen=True)
class SweepBins:
    """Bins of one sweep.

    Parameters
    ----------
    start : ndarray of int
        Index of the first usable point of each bin.
    count : ndarray of int
        Points in each bin.
    frequency_Hz : ndarray
        Mean frequency of each bin, Hz.
    jumps : ndarray of int
        Indices of the points where a jump starts a new bin.
    noise_rel : float
        Relative point-to-point noise of the raw amplitudes.
    """

    start: np.ndarray
    count: np.ndarray
    frequency_Hz: np.ndarray
    jumps: np.ndarray
    noise_rel: float
    raw_frequency_Hz: np.ndarray
    segment: np.ndarray

    def values(self, y: np.ndarray, positive: bool = False) -> np.ndarray:
        """Curvature-corrected bin means of ``y`` (one value per usable point, measurement order);
        with ``positive`` a bin whose correction would reach zero keeps its plain mean."""
        mean, corrected = _corrected_means(y, self.start, self.count, self.raw_frequency_Hz, self.frequency_Hz,
                                           self.segment)
        return np.where(corrected > 0, corrected, mean) if positive else corrected


def relative_noise(a: np.ndarray) -> float:
    """σ of log A between neighbouring points, from third differences (robust to the smooth curve),
    none of them across a jump or a removed (non-positive) reading."""
    sd = branch_rel_noise([a], min_points=8)
    return 0.0 if sd is None else sd


def _jumps(a: np.ndarray, noise_rel: float) -> np.ndarray:
    """Indices i where a jump lies between points i-1 and i: the mean log amplitude of the
    JUMP_WINDOW points after i differs from that of the points before by more than the noise of
    those means allows and by more than JUMP_MIN_LOG_STEP (one cut per such stretch, at its largest
    difference)."""
    n = a.size
    w = JUMP_WINDOW
    if n < 2 * w + 1:
        return np.zeros(0, dtype=np.int64)
    la = np.log(np.maximum(a, np.min(a[a > 0])))
    c = np.concatenate([[0.0], np.cumsum(la)])
    i = np.arange(w, n - w + 1)
    d = np.abs((c[i + w] - c[i]) - (c[i] - c[i - w])) / w
    thr = max(JUMP_SIGMAS * noise_rel * math.sqrt(2.0 / w), JUMP_MIN_LOG_STEP)
    over = d > thr
    if not over.any():
        return np.zeros(0, dtype=np.int64)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], over.astype(np.int8), [0]])))
    return np.asarray([i[s0 + int(np.argmax(d[s0:s1]))] for s0, s1 in zip(edges[::2], edges[1::2])],
                      dtype=np.int64)


def bin_sweep(frequency_Hz: np.ndarray, amplitude_m: np.ndarray, bins: int = SWEEP_BINS) -> SweepBins:
    """Bins of the usable points of one sweep (see the module docstring).

    Parameters
    ----------
    frequency_Hz : ndarray
        Frequencies of the usable points, Hz, measurement order.
    amplitude_m : ndarray
        Their amplitudes, m (> 0).
    bins : int
        Target number of bins.
    """
    n = frequency_Hz.size
    noise = relative_noise(amplitude_m)
    jumps = _jumps(amplitude_m, noise)
    per_bin = n / bins
    cuts = np.concatenate([[0], jumps, [n]])
    starts, seg = [], []
    for k, (s0, s1) in enumerate(zip(cuts[:-1], cuts[1:])):
        nb = max(1, int(round((s1 - s0) / per_bin)))
        edges = s0 + np.round(np.linspace(0, s1 - s0, nb + 1)).astype(np.int64)
        starts.append(edges[:-1])
        seg.append(np.full(nb, k))
    start, segment = np.concatenate(starts), np.concatenate(seg)
    # where the curvature correction is not small against the averaged noise (a resonance narrow
    # against the bins), halve the bins: the error left after the correction falls ~16-fold
    noise_floor = max(noise, MIN_NOISE_REL)
    for _ in range(MAX_SPLIT_ROUNDS):
        count = np.diff(np.concatenate([start, [n]]))
        f_mean = np.add.reduceat(frequency_Hz, start) / count
        mean, corrected = _corrected_means(amplitude_m, start, count, frequency_Hz, f_mean, segment)
        sigma = noise_floor * np.abs(mean) / np.sqrt(count)
        split = (np.abs(corrected - mean) > SPLIT_NOISE_FRACTION * sigma) & (count >= 2 * MIN_BIN_POINTS)
        room = min(int(MAX_BINS_FACTOR * bins) - start.size, max(1, int(SPLIT_PER_ROUND * bins)))
        if not split.any() or room <= 0:
            break
        chosen = np.flatnonzero(split)
        chosen = chosen[np.argsort(-np.abs(corrected - mean)[chosen] / sigma[chosen])][:room]
        start = np.concatenate([start, start[chosen] + count[chosen] // 2])
        segment = np.concatenate([segment, segment[chosen]])
        order = np.argsort(start, kind="stable")
        start, segment = start[order], segment[order]
    count = np.diff(np.concatenate([start, [n]]))
    f_mean = np.add.reduceat(frequency_Hz, start) / count
    return SweepBins(start, count, f_mean, jumps, noise, frequency_Hz, segment)


def _corrected_means(y, start, count, f, fc, seg) -> np.ndarray:
    mean = np.add.reduceat(y, start) / count
    var_f = np.add.reduceat(f * f, start) / count - fc * fc
    var_f = np.maximum(var_f, 0.0)
    # second derivative from each bin and its neighbours within one jump-free segment
    m = mean.size
    d2 = np.zeros(m)
    if m >= 3:
        x0, x1, x2 = fc[:-2], fc[1:-1], fc[2:]
        y0, y1, y2 = mean[:-2], mean[1:-1], mean[2:]
        inner = 2.0 * ((y2 - y1) / (x2 - x1) - (y1 - y0) / (x1 - x0)) / (x2 - x0)
        same = (seg[:-2] == seg[1:-1]) & (seg[1:-1] == seg[2:])
        d2[1:-1] = np.where(same, inner, 0.0)
        # end bins of a segment take the curvature of their inner neighbour in the same segment
        for k in range(m):
            if d2[k] == 0.0:
                for j in (k + 1, k - 1):
                    if 1 <= j < m - 1 and same[j - 1] and seg[j] == seg[k]:
                        d2[k] = d2[j]
                        break
    return mean, mean - 0.5 * d2 * var_f
