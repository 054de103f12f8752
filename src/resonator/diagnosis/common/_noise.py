"""Validated API (private; numpy arrays): model-free noise of smooth curves: the third-difference estimate.

A third difference removes any locally quadratic curve, and the third difference of white noise of
standard deviation σ has variance 20 σ²; the median of its absolute value is 0.6745 of its standard
deviation. Used for the noise of measured sweeps, of ring-down envelopes and of binned sweeps.

Sweeps with jumps (:func:`branch_rel_noise`): a third difference is only taken over four
consecutive usable points of one branch. A removed point (a dropout or an outlier) ends a run, and
so does a jump: a step of log A beyond what the noise allows (JUMP_SIGMAS of a step's σ, and at
least JUMP_MIN_LOG_STEP) that is also JUMP_LOCAL_FACTOR times the typical step around it (a steep
but smooth flank has steps that grow gradually; a jump stands alone). The noise and the jumps are
found in turn, starting from the jumps by size alone (a noise read across them could hide them).
"""

from __future__ import annotations

import math
from typing import Iterable, Sequence

import numpy as np

__all__ = ["THIRD_DIFFERENCE_VARIANCE", "MEDIAN_ABS_TO_SD", "third_difference_sd", "branch_rel_noise", "resolution_sd",
           "jump_steps", "decay_extremum_sd"]

THIRD_DIFFERENCE_VARIANCE = 20.0  # var(Δ³ε) / σ² for white ε
MEDIAN_ABS_TO_SD = 0.6745         # median |x| / sd of a normal variable
JUMP_SIGMAS = 8.0                 # a jump step: beyond this many σ of a step of log A (√2 σ) ...
JUMP_MIN_LOG_STEP = math.log(1.1)  # ... beyond a 10 % change ...
JUMP_LOCAL_FACTOR = 3.0           # ... and this many times the median |step| of the steps around it
JUMP_LOCAL_HALF_WINDOW = 4        # (that many steps either side, its two neighbours left out)
NOISE_ITERATIONS = 4              # jumps found with the noise, the noise without the jumps, repeated


def third_difference_sd(series: Iterable[np.ndarray], min_points: int = 5) -> float | None:
    """σ of white noise on smooth curves, from the median absolute third difference of each series
    with at least ``min_points`` values, pooled; None when no series is long enough."""
    d = [np.diff(np.asarray(x, dtype=float), 3) for x in series if np.size(x) >= min_points]
    if not d:
        return None
    dd = np.concatenate(d)
    return float(np.median(np.abs(dd)) / MEDIAN_ABS_TO_SD / math.sqrt(THIRD_DIFFERENCE_VARIANCE))


def decay_extremum_sd(envelopes: Iterable[tuple[np.ndarray, np.ndarray]]) -> float | None:
    """Absolute σ of the extrema of free decays, model-free (the same σ for every extremum: the
    sensor's noise read through the same window at each peak).

    ``envelopes``: (|extrema|, half-cycle numbers) per decay. The third difference of log |e| over
    four consecutive half cycles removes any locally quadratic log envelope (an exponential is a
    line); its variance is Σ c_k² σ²/e_k² (c = 1, −3, 3, −1), so each is divided by
    √(Σ c_k²/e_k²) before the pooled median. Relative σ of log |e| would grow as the decay sinks: a
    single relative σ overweights the tail, where the noise is largest."""
    c2 = np.array([1.0, 9.0, 9.0, 1.0])
    z = []
    for e, k in envelopes:
        e = np.asarray(e, dtype=float)
        k = np.asarray(k)
        if e.size < 4:
            continue
        d3 = np.diff(np.log(e), 3)
        consecutive = np.convolve((np.diff(k) == 1).astype(np.int64), np.ones(3, dtype=np.int64), mode="valid") == 3
        w = np.sqrt(sum(c2[j] / e[j:e.size - 3 + j] ** 2 for j in range(4)))
        z.append((d3 / w)[consecutive])
    zz = np.concatenate(z) if z else np.zeros(0)
    if zz.size == 0:
        return None
    return float(np.median(np.abs(zz)) / MEDIAN_ABS_TO_SD)


def _sd_of(d3: list[np.ndarray]) -> float | None:
    dd = np.concatenate(d3) if d3 else np.zeros(0)
    dd = dd[np.isfinite(dd)]
    if dd.size == 0:
        return None
    return float(np.median(np.abs(dd)) / MEDIAN_ABS_TO_SD / math.sqrt(THIRD_DIFFERENCE_VARIANCE))


def jump_steps(log_a: np.ndarray, sigma: float) -> np.ndarray:
    """Boolean per step (log_a[k] -> log_a[k+1], NaN = a removed point): True where the step is a
    jump at white noise ``sigma`` of log A (see the module docstring)."""
    s = np.abs(np.diff(np.asarray(log_a, dtype=float)))
    n = s.size
    big = np.isfinite(s) & (s > max(JUMP_SIGMAS * math.sqrt(2.0) * sigma, JUMP_MIN_LOG_STEP))
    out = np.zeros(n, dtype=bool)
    w = JUMP_LOCAL_HALF_WINDOW
    for k in np.flatnonzero(big):
        around = np.concatenate([s[max(0, k - w):max(0, k - 1)], s[k + 2:k + 2 + w]])
        around = around[np.isfinite(around)]
        out[k] = around.size == 0 or s[k] > JUMP_LOCAL_FACTOR * float(np.median(around))
    return out


def _branch_d3(log_a: np.ndarray, sigma: float) -> np.ndarray:
    """Third differences of log A over four consecutive usable points with no jump between them."""
    d3 = np.diff(log_a, 3)
    if d3.size:
        j = jump_steps(log_a, sigma).astype(np.int64)
        # difference k spans steps k, k+1, k+2
        crossed = np.convolve(j, np.ones(3, dtype=np.int64), mode="valid") > 0
        d3 = np.where(crossed, np.nan, d3)
    return d3


def branch_rel_noise(amplitudes: Sequence[np.ndarray], valid: Sequence[np.ndarray] | None = None,
                     min_points: int = 5) -> float | None:
    """Relative (log A) white noise of sweeps with jumps and removed points, model-free.

    Parameters
    ----------
    amplitudes : sequence of ndarray
        Amplitudes of each sweep in measurement order (every row, removed ones included).
    valid : sequence of ndarray of bool, or None
        False for removed rows (dropouts, outliers; zero or negative readings count as removed
        too); None = every positive reading is usable.
    min_points : int
        Sweeps with fewer usable points are left out.

    Returns
    -------
    float or None
        σ of log A from the median absolute third difference inside runs of consecutive usable
        points of one branch (never across a removed point or a jump); None when no run has four
        points.
    """
    logs = []
    for i, a in enumerate(amplitudes):
        a = np.asarray(a, dtype=float)
        ok = a > 0
        if valid is not None:
            ok &= np.asarray(valid[i], dtype=bool)
        if np.count_nonzero(ok) < min_points:
            continue
        logs.append(np.where(ok, np.log(np.where(ok, a, 1.0)), np.nan))
    if not logs:
        return None
    # the first pass finds jumps by their size against the steps around them only (a noise read
    # across the jumps could hide them); each later pass with the noise of the one before
    sigma = 0.0
    for _ in range(NOISE_ITERATIONS):
        new = _sd_of([_branch_d3(x, sigma) for x in logs])
        if new is None or new == sigma:
            return new                                   # None: every run of four crosses a jump
        sigma = new
    return sigma


# the rounding of float64 arithmetic a noise estimate can never beat, relative to the values
FLOAT_NOISE = 1e3 * float(np.finfo(np.float64).eps)
_DECIMAL_EXPONENTS = range(6, -19, -1)        # resolutions 1e6 ... 1e-18 tried, coarsest first


def resolution_sd(values: np.ndarray) -> float:
    """The smallest noise the values can carry, absolute: the σ of their rounding (q/√12 for the
    coarsest decimal step q of which every value is a multiple: the digits the file was written
    with), and never below float precision relative to the largest value. A residual below it is
    exact arithmetic, not a measurement: σ counts divide by at least this."""
    x = np.asarray(values, dtype=float)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return 0.0
    top = float(np.max(np.abs(x)))
    if top == 0.0:
        return 0.0
    floor = FLOAT_NOISE * top
    for k in _DECIMAL_EXPONENTS:
        q = 10.0 ** k
        if q > top and top > 0:
            continue
        if q / math.sqrt(12.0) <= floor:
            break
        r = x / q
        # a multiple of q up to the rounding of the division itself
        if np.all(np.abs(r - np.round(r)) <= 1e-6 + 4.0 * np.finfo(np.float64).eps * np.abs(r)):
            return q / math.sqrt(12.0)
    return floor
