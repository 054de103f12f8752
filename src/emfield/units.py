"""The one number formatter of every printed quantity: significant digits and engineering prefixes.

Every layer prints through here (emfield's and resonator's terminal texts, fwnav's terminal lines and
pages), so ``92379.36e-6 W`` reads ``92.4 mW`` everywhere and a page number parses back. It lives in
the lowest package because the libraries' own ``table()`` / ``summary()`` texts use it too.

* :func:`format_number` — ``digits`` significant digits, positional in [1e-3, 1e6), else ``a×10ⁿ``;
* :func:`format_quantity` — an SI value with the engineering prefix chosen by its magnitude
  (``format_quantity(6.3751e-05, "m") == "63.8 µm"``);
* :func:`format_ratio` — an efficiency or share in %, numerical noise (below 1e-9) shown as 0;
* :func:`format_sigma` — a σ count or an uncertainty to 2 significant digits (the data's precision).
"""

from __future__ import annotations

import math

__all__ = ["format_number", "parse_number", "format_quantity", "scale_for", "format_ratio", "format_sigma",
           "NOISE_RATIO"]

_SUPERSCRIPT = str.maketrans("0123456789-", "⁰¹²³⁴⁵⁶⁷⁸⁹⁻")
_FROM_SUPERSCRIPT = str.maketrans("⁰¹²³⁴⁵⁶⁷⁸⁹⁻", "0123456789-")
# Positional notation inside this window, a×10ⁿ outside it (readable, and parseable back).
_POSITIONAL_MIN, _POSITIONAL_MAX = 1e-3, 1e6
# A ratio of two powers below this is the integrator's round-off, not a result (|η_m| ~ 1e-10 in steady state).
NOISE_RATIO = 1e-9

_PREFIXES = {-15: "f", -12: "p", -9: "n", -6: "µ", -3: "m", 0: "", 3: "k", 6: "M", 9: "G"}
# SI units that take a prefix, with the largest prefix exponent that still reads naturally
# (no kilometres of stroke, no kiloseconds of simulation); "kg" is prefixed as grams.
_PREFIXABLE = {"m": 0, "s": 0, "g": 0, "Hz": 6, "A": 0, "V": 3, "W": 3, "Ω": 6, "H": 0, "N": 0, "J": 0,
               "T": 0, "N/A": 0, "VA": 3, "F": 0, "V/A": 6}


def format_number(value: float, digits: int = 3) -> str:
    """``value`` with ``digits`` significant digits: positional in [1e-3, 1e6), else ``a×10ⁿ``.

    An integral value with at most ``digits`` digits is shown as an integer (``60``, not ``60.0``).
    ``−`` (U+2212) is used for the minus sign; :func:`parse_number` reads the text back.
    """
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"cannot display a non-finite number ({v!r})")
    if v == 0.0:
        return "0"
    a = abs(v)
    if a.is_integer() and a < _POSITIONAL_MAX and len(str(int(a))) <= digits:
        return ("−" if v < 0 else "") + str(int(a))  # a count or an exact integer: no trailing zeros
    rounded = float(f"{a:.{digits}g}")
    if _POSITIONAL_MIN <= rounded < _POSITIONAL_MAX:
        decimals = max(0, digits - 1 - math.floor(math.log10(rounded)))
        text = f"{rounded:.{decimals}f}"
    else:
        mantissa, exponent = f"{a:.{digits - 1}e}".split("e")
        text = f"{mantissa}×10{str(int(exponent)).translate(_SUPERSCRIPT)}"
    return ("−" if v < 0 else "") + text


def parse_number(text: str) -> float:
    """Inverse of :func:`format_number` (accepts ``−``, ``×10ⁿ``)."""
    t = text.strip().replace("−", "-").replace("\u2009", "")
    if "×10" in t:
        mantissa, exponent = t.split("×10")
        return float(mantissa) * 10.0 ** int(exponent.translate(_FROM_SUPERSCRIPT))
    return float(t)


def scale_for(value: float, unit: str, digits: int = 3) -> tuple[float, str]:
    """(factor, display unit) for an SI ``value`` in ``unit``: ``value / factor`` is shown in the display unit.

    The prefix is the engineering one (a power of 1000) of the value rounded to ``digits`` significant
    digits, so 999.96 µm reads 1.00 mm, not 1000 µm. A unit outside the prefixable set keeps factor 1.
    """
    base, scale = ("g", 1e-3) if unit == "kg" else (unit, 1.0)
    if base not in _PREFIXABLE:
        return 1.0, unit
    a = abs(float(value)) / scale
    if not math.isfinite(a) or a == 0.0:
        return 1.0, unit
    a = float(f"{a:.{digits}g}")
    exponent = 3 * math.floor(math.log10(a) / 3)
    exponent = max(-15, min(exponent, _PREFIXABLE[base]))
    return scale * 10.0 ** exponent, _PREFIXES[exponent] + base


def format_quantity(value: float, unit: str, digits: int = 3) -> str:
    """An SI ``value`` with its unit in the engineering prefix its magnitude calls for: ``"63.8 µm"``.

    ``unit`` is the SI unit (``"m"``, ``"W"``, ``"Ω"``, ``"kg"``, ...); a unit without prefixes
    (``"N/m³"``, ``"1/m²"``) keeps the value as it is. NaN reads ``"n/a"``.
    """
    v = float(value)
    if math.isnan(v):
        return "n/a"
    if math.isinf(v):
        return ("−" if v < 0 else "") + "∞" + (f" {unit}" if unit else "")
    factor, shown = scale_for(v, unit, digits)
    text = format_number(v / factor, digits)
    return f"{text} {shown}" if shown not in ("", "1") else text


def format_ratio(value: float, digits: int = 3) -> str:
    """An efficiency or share in %: ``0.399106 -> "39.9 %"``; |value| < :data:`NOISE_RATIO` is ``"0 %"``."""
    v = float(value)
    if math.isnan(v):
        return "n/a"
    if abs(v) < NOISE_RATIO:
        return "0 %"
    return f"{format_number(100.0 * v, digits)} %"


def format_sigma(value: float, digits: int = 2) -> str:
    """A σ count or an uncertainty: 2 significant digits (412045.5 -> ``"4.1×10⁵"``, 4.03 -> ``"4.0"``).

    A count below 10 keeps one decimal (``"4.0"``), so a rounded 4.0 σ does not read as an exact 4.
    """
    v = float(value)
    if not math.isfinite(v):
        return "n/a"
    if 1.0 <= abs(v) < 10.0:
        return f"{v:.1f}".replace("-", "−")
    if abs(v) >= 1e4:   # 412045.5 σ: the exponent says the size, no run of false zeros
        mantissa, exponent = f"{abs(v):.{digits - 1}e}".split("e")
        return ("−" if v < 0 else "") + f"{mantissa}×10{str(int(exponent)).translate(_SUPERSCRIPT)}"
    return format_number(v, digits)
