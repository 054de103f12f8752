"""Kernels: the bytes of CSV cells and rows (the compiled part of :mod:`resonator.csvwriter`).

``float_cells`` writes printf's %.Ne, %.Nf or %.Ng text of a float64 column into a (width, rows)
uint8 block, from the first byte of each cell, NUL-padded; where the double-precision arithmetic
does not decide the correctly rounded digits (within MARGIN of a rounding tie, NaN, inf, out of
range) it flags the cell for Python's own formatting. ``join_cells`` joins the rows of a stacked
block, leaving the NUL padding out.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["float_cells", "join_cells", "MARGIN", "ZERO", "MINUS"]

MARGIN = 1e-3                 # distance from a tie (in units of the last digit) that is decided
ZERO, MINUS, _DOT, _PLUS, _E = 48, 45, 46, 43, 101
_LOG10_2 = 0.30102999566398120


@njit(cache=True, inline="always")      # inlined: no array reference counting per cell
def _put_digits(out, pos, i, d, count):
    """Write the ``count`` decimal digits of d >= 0 (zero-padded) at rows pos.. of cell i; new pos."""
    t = np.uint64(d)                 # unsigned: division by 10 without the sign corrections
    for j in range(count - 1, -1, -1):
        out[pos + j, i] = t % np.uint64(10) + np.uint64(ZERO)
        t //= np.uint64(10)
    return pos + count


@njit(cache=True, inline="always")
def _put_exponent(out, pos, i, e):
    out[pos, i] = _E
    out[pos + 1, i] = MINUS if e < 0 else _PLUS
    ae = -e if e < 0 else e
    return _put_digits(out, pos + 2, i, ae, 3 if ae >= 100 else 2)


@njit(cache=True, inline="always")
def _put_scientific(out, pos, i, dig, last, e):
    """d.ddd (digits 0..last; no point when last = 0) and the exponent e±XX of cell i."""
    out[pos, i] = ZERO + dig[0]
    pos += 1
    if last >= 1:
        out[pos, i] = _DOT
        pos += 1
        for j in range(1, last + 1):
            out[pos, i] = ZERO + dig[j]
            pos += 1
    return _put_exponent(out, pos, i, e)


@njit(cache=True)
def float_cells(x, style, precision, pow10, out, ok):
    """Cells of ``'%.{precision}{style}'`` (style 0 e, 1 f, 2 g) of x, written from row 0 of column i
    of the zeroed ``out``; ok[i] False where the double arithmetic does not decide the digits."""
    after = precision if style != 2 else max(precision, 1) - 1
    lo = 10.0 ** after
    hi = 10.0 ** (after + 1)
    unit = 10 ** precision
    top = 10 ** (after + 1)
    dig = np.empty(after + 1, dtype=np.uint8)
    for i in range(x.shape[0]):
        v = x[i]
        ax = abs(v)
        pos = 0
        if math.copysign(1.0, v) < 0.0:
            out[0, i] = MINUS
            pos = 1
        if style == 1:
            m = ax * pow10[precision + 300]
            if not (m < 2.0 ** 40):                  # NaN, inf, or beyond the decided range
                ok[i] = False
                continue
            fl = math.floor(m)
            frac = m - fl
            if abs(frac - 0.5) <= MARGIN:
                ok[i] = False
                continue
            d = np.int64(fl) + (1 if frac > 0.5 else 0)
            whole = d // unit
            width = 1
            while whole >= 10 ** width:
                width += 1
            pos = _put_digits(out, pos, i, whole, width)
            if precision:
                out[pos, i] = _DOT
                pos = _put_digits(out, pos + 1, i, d % unit, precision)
            ok[i] = True
            continue
        if ax == 0.0:
            d = np.int64(0)
            e = 0
        else:
            if not (ax >= 1e-290 and ax <= 1.7976931348623157e308):
                ok[i] = False
                continue
            # decimal exponent from the binary one (no log10): floor((b-1)·log10 2) is e or e-1
            e = int(math.floor((math.frexp(ax)[1] - 1) * _LOG10_2))
            if e >= 300:                             # 10**(e+1) beyond the table: Python's text
                ok[i] = False
                continue
            if ax >= pow10[e + 301]:
                e += 1
            k = after - e
            if k < -300 or k > 300:
                ok[i] = False
                continue
            m = ax * pow10[k + 300]
            fl = math.floor(m)
            frac = m - fl
            if not (m >= lo and m < hi) or abs(frac - 0.5) <= MARGIN:
                ok[i] = False
                continue
            d = np.int64(fl) + (1 if frac > 0.5 else 0)
            if d == top:                             # 9.99…95 rounded up to 10.0…0
                d = np.int64(top // 10)
                e += 1
        ok[i] = True
        t = np.uint64(d)
        j = after
        while j >= 1:                                # two digits per division
            r = t % np.uint64(100)
            t //= np.uint64(100)
            dig[j] = r % np.uint64(10)
            dig[j - 1] = r // np.uint64(10)
            j -= 2
        if j == 0:
            dig[0] = t % np.uint64(10)
        if style == 0:
            _put_scientific(out, pos, i, dig, after, e)
            continue
        # %g: fixed notation when -4 <= X < P, else exponential; trailing zeros (and a bare point) dropped
        last = after
        while last > 0 and dig[last] == 0:
            last -= 1
        if -4 <= e <= after:
            if e >= 0:
                for j in range(0, e + 1):
                    out[pos, i] = ZERO + dig[j]
                    pos += 1
                first = e + 1
            else:
                out[pos, i] = ZERO
                out[pos + 1, i] = _DOT
                pos += 2
                for j in range(-e - 1):
                    out[pos, i] = ZERO
                    pos += 1
                first = 0
            if last >= first:
                if e >= 0:
                    out[pos, i] = _DOT
                    pos += 1
                for j in range(first, last + 1):
                    out[pos, i] = ZERO + dig[j]
                    pos += 1
        else:
            _put_scientific(out, pos, i, dig, last, e)


@njit(cache=True)
def join_cells(stacked, out):
    """The bytes of the rows of ``stacked`` (byte position, row), NUL padding left out, into ``out``;
    returns their length."""
    pos = 0
    for i in range(stacked.shape[1]):
        for k in range(stacked.shape[0]):
            c = stacked[k, i]
            if c != 0:
                out[pos] = c
                pos += 1
    return pos
