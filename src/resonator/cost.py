"""Validated API: the cost model of the steady-state engines: a conservative wall time of a sweep before it runs.

Measured on a 2-core machine class under load (hb ~45 µs, time ~210 µs per point, paper
prototype with its k_em table) and rounded up, then scaled with the harmonics (hb, squared: the
Newton system) or the RK4 steps per period (time) beyond their defaults.
"""

from __future__ import annotations

__all__ = ["SECONDS_PER_POINT", "sweep_seconds"]

SECONDS_PER_POINT = {"hb": 100e-6, "time": 500e-6}


def sweep_seconds(method: str, points: int, levels: int, directions: int, options: dict) -> float:
    """Conservative wall time of ``steady.sweep``, s.

    Parameters
    ----------
    method : {'hb', 'time'}
        The engine.
    points, levels, directions : int
        Frequencies, drive levels and sweep directions.
    options : dict
        The engine options given (``harmonics`` for hb, ``steps_per_period`` for time); absent = default.
    """
    from resonator.hb import DEFAULT_HARMONICS as HB_HARMONICS
    from resonator.steady import DEFAULT_STEPS_PER_PERIOD

    per = SECONDS_PER_POINT[method]
    if method == "hb":
        per *= max(options.get("harmonics", HB_HARMONICS) / HB_HARMONICS, 1.0) ** 2
    else:
        per *= max(options.get("steps_per_period", DEFAULT_STEPS_PER_PERIOD) / DEFAULT_STEPS_PER_PERIOD, 1.0)
    return per * points * levels * directions
