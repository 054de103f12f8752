"""Validated API (private): the input checks of drives and sweeps, one InputError naming the key."""

from __future__ import annotations

import math

import numpy as np

from emfield.errors import ArgumentTypeError, InputError

__all__ = ["finite_number", "finite_vector"]


def finite_number(where: str, name: str, value, positive: bool = False, nonneg: bool = False) -> float:
    """``value`` as a finite float (optionally > 0 or >= 0); InputError "where: name expected ..." otherwise."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise ArgumentTypeError(f"{where}: {name} expected a number, got {value!r}")
    x = float(value)
    if not math.isfinite(x):
        raise InputError(f"{where}: {name} expected a finite number, got {value!r}")
    if positive and x <= 0.0:
        raise InputError(f"{where}: {name} expected > 0, got {x:g}")
    if nonneg and x < 0.0:
        raise InputError(f"{where}: {name} expected >= 0, got {x:g}")
    return x


def finite_vector(where: str, name: str, values, positive: bool = False, nonneg: bool = False) -> np.ndarray:
    """``values`` as a non-empty finite 1-D float array (optionally all > 0 or all >= 0)."""
    try:
        a = np.atleast_1d(np.asarray(values, dtype=float))
    except (TypeError, ValueError):
        raise InputError(f"{where}: {name} expected a 1-D sequence of numbers, got {values!r}") from None
    if a.ndim != 1 or a.size == 0:
        raise InputError(f"{where}: {name} expected a non-empty 1-D sequence of numbers")
    if not np.all(np.isfinite(a)):
        raise InputError(f"{where}: {name} contains NaN or inf")
    if positive and np.any(a <= 0.0):
        raise InputError(f"{where}: {name} expected all > 0, got min {a.min():g}")
    if nonneg and np.any(a < 0.0):
        raise InputError(f"{where}: {name} expected all >= 0, got min {a.min():g}")
    return a


def plain(obj):
    """``obj`` with numpy scalars and arrays as Python values and non-finite floats as None (JSON has
    no NaN): the ``to_dict()`` form of every result."""
    if isinstance(obj, dict):
        return {str(k): plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [plain(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return plain(obj.tolist())
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        x = float(obj)
        return x if math.isfinite(x) else None
    return obj


def json_text(data, indent: int | None = 2) -> str:
    """JSON text of a ``to_dict()`` result (UTF-8 characters kept)."""
    import json

    return json.dumps(plain(data), indent=indent, ensure_ascii=False) + "\n"
