"""Model-free noise of smooth curves: the third-difference estimate.

A third difference removes any locally quadratic curve, and the third difference of white noise of
standard deviation σ has variance 20 σ²; the median of its absolute value is 0.6745 of its standard
deviation. Used for the noise of measured sweeps, of ring-down envelopes and of binned sweeps.
"""

from __future__ import annotations

import math
from typing import Iterable

import numpy as np

__all__ = ["THIRD_DIFFERENCE_VARIANCE", "MEDIAN_ABS_TO_SD", "third_difference_sd"]

THIRD_DIFFERENCE_VARIANCE = 20.0  # var(Δ³ε) / σ² for white ε
MEDIAN_ABS_TO_SD = 0.6745         # median |x| / sd of a normal variable


def third_difference_sd(series: Iterable[np.ndarray], min_points: int = 5) -> float | None:
    """σ of white noise on smooth curves, from the median absolute third difference of each series
    with at least ``min_points`` values, pooled; None when no series is long enough."""
    d = [np.diff(np.asarray(x, dtype=float), 3) for x in series if np.size(x) >= min_points]
    if not d:
        return None
    dd = np.concatenate(d)
    return float(np.median(np.abs(dd)) / MEDIAN_ABS_TO_SD / math.sqrt(THIRD_DIFFERENCE_VARIANCE))
