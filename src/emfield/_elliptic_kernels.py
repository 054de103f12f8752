"""Kernels: the complete elliptic integrals of the magnet model, apart from the geometry that uses them.

The one home of the special functions (as magpylib keeps ``special_cel.py`` apart):

* Bulirsch's general complete elliptic integral ``cel(kc, p, c, s)`` (quadratically convergent; the
  stopping tolerance ``sqrt(eps)`` on the AGM step gives full double precision), used for the flux
  and dB_r/dz of the magnet's current sheet (:mod:`emfield._sheet_kernels`);
* the mutual inductance of two coaxial circles (radii a, r, distance d), Maxwell's
  ``M/mu0 = sqrt(a r) [(2/k - k) K(k) - (2/k) E(k)]``, ``k^2 = 4 a r / beta^2``,
  ``beta^2 = (a + r)^2 + d^2``, ``alpha^2 = (a - r)^2 + d^2``, used for the closed-form k_em of a
  winding (:mod:`emfield.loop_kernels`) and the coil inductance (:mod:`emfield.inductance`).

M is evaluated with the arithmetic-geometric mean started at (beta, alpha):
``a_0 = beta, b_0 = alpha``, ``a_{n+1} = (a_n + b_n)/2``, ``b_{n+1} = sqrt(a_n b_n)``,
``c_{n+1} = (a_n - b_n)/2``, limit A. Legendre's K = pi beta / (2 A) and
E = K (1 - sum_{n>=0} 2^(n-1) c_n^2 / beta^2) turn Maxwell's bracket into a sum of positive terms::

    M / mu0 = pi / (4 A) * sum_{n>=1} 2^n c_n^2,   c_1 = 2 a r / (alpha + beta),

so nothing cancels (the bracket itself loses ~log10(16/k^4) digits for distant loops). c_1 comes
from that quotient, not from beta - alpha; the later c_n from differences, whose error is a few
ulp of a_n and so negligible in c_n^2. The last half step is free of square roots; what is left
after it is a series in y = (c_{N+1}/a_{N+1})^2 (Legendre's relations for the AGM restarted at
(a_{N+1}, b_{N+1}), modulus c_{N+1}/a_{N+1})::

    pi/(4A) = pi/(4 a_{N+1}) (1 + y/4 + 9y^2/64 + 25y^3/256 + 1225y^4/16384 + ...)
    sum_{m>=N+2} 2^m c_m^2 = 2^(N+1) a_{N+1}^2 (y^2/8 + y^3/16 + 41y^4/1024 + ...),

kept to y^4 and multiplied through by powers of a_{N+1} so one division remains (a^15 stays a
normal float for lengths from 1e-20 to 1e18 m). N square-root steps then leave a relative error of
order 0.1 eps_{N+1}^10, eps_n = c_n / a_n; :func:`agm_steps` picks N from the smallest k_c =
alpha/beta of a circle (d = 0), where the mean converges slowest. A fixed number of steps runs
without branches over a contiguous array of squared distances, which LLVM vectorises
(``error_model='numpy'``: no zero-division checks in the loop; IEEE sqrt and division, no fast-math).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["cel", "AGM_TOLERANCE", "agm_steps", "loop_mutual_per_mu0", "loop_mutual_per_mu0_array"]

_CEL_TOL = 1.5e-8  # ~sqrt(machine epsilon): one more quadratic step reaches full precision
_CEL_MAX_ITER = 60


@njit(cache=True, inline="always")
def _cel_pair(kc, p, c1, s1, c2, s2):
    """cel(kc, p, c1, s1) and cel(kc, p, c2, s2) in one pass (the iteration is linear in (c, s))."""
    k = abs(kc)
    pp = math.sqrt(p)
    cc1 = c1
    ss1 = s1 / pp
    cc2 = c2
    ss2 = s2 / pp
    em = 1.0
    f1 = cc1
    f2 = cc2
    cc1 = cc1 + ss1 / pp
    cc2 = cc2 + ss2 / pp
    g = k / pp
    ss1 = 2.0 * (ss1 + f1 * g)
    ss2 = 2.0 * (ss2 + f2 * g)
    pp = g + pp
    g = em
    em = k + em
    kk = k
    it = 0
    # the loop body repeats the first step above, as in Bulirsch's published algorithm (deliberate)
    while abs(g - k) > g * _CEL_TOL and it < _CEL_MAX_ITER:
        k = 2.0 * math.sqrt(kk)
        kk = k * em
        f1 = cc1
        f2 = cc2
        cc1 = cc1 + ss1 / pp
        cc2 = cc2 + ss2 / pp
        g = kk / pp
        ss1 = 2.0 * (ss1 + f1 * g)
        ss2 = 2.0 * (ss2 + f2 * g)
        pp = g + pp
        g = em
        em = k + em
        it += 1
    scale = 0.5 * math.pi / (em * (em + pp))
    return (ss1 + cc1 * em) * scale, (ss2 + cc2 * em) * scale


@njit(cache=True)
def cel(kc, p, c, s):
    """Bulirsch's cel(kc, p, c, s) = int_0^{pi/2} (c cos^2 + s sin^2) / ((cos^2 + p sin^2) sqrt(cos^2 + kc^2 sin^2)); p > 0, kc != 0."""
    # one channel of the pair; LLVM drops the unused second channel after inlining
    return _cel_pair(kc, p, c, s, 0.0, 0.0)[0]


# eps_{N+1} bound: the first neglected tail terms are ~0.1 eps^10 ~ 1e-19 relative.
AGM_TOLERANCE = 2.0 ** -6
_MAX_STEPS = 60


@njit(cache=True)
def agm_steps(kc):
    """Square-root steps N after which eps_{N+1} <= AGM_TOLERANCE, for modulus complement kc in (0, 1]."""
    e = (1.0 - kc) / (1.0 + kc)  # eps_1 (eps_0 = k)
    n = 1
    while e > AGM_TOLERANCE and n < _MAX_STEPS:
        t = e / (1.0 + math.sqrt((1.0 - e) * (1.0 + e)))
        e = t * t
        n += 1
    return max(1, n - 1)


@njit(cache=True, inline="always", error_model="numpy")
def _start(s2, t2, d2):
    """First AGM step from beta^2 = s2 + d2, alpha^2 = t2 + d2: (a_1, b_1, alpha + beta)."""
    beta = math.sqrt(s2 + d2)
    alpha = math.sqrt(t2 + d2)
    return 0.5 * (alpha + beta), math.sqrt(alpha * beta), alpha + beta


@njit(cache=True, inline="always", error_model="numpy")
def _step(a, b, rest, w):
    """One AGM step; rest accumulates 2^n c_n^2 (n >= 2), w = 2^(n-1) on entry."""
    c = 0.5 * (a - b)
    w = 2.0 * w
    return 0.5 * (a + b), math.sqrt(a * b), rest + w * c * c, w


@njit(cache=True, inline="always", error_model="numpy")
def _finish(ar, u, a, b, rest, w):
    """M/mu0 from the last square-root step: the free half step, then the tail as a series in c/a."""
    c = 0.5 * (a - b)
    w = 2.0 * w  # 2^(N+1)
    a = 0.5 * (a + b)
    c2 = c * c
    rest = rest + w * c2
    a2 = a * a
    a4 = a2 * a2
    a6 = a4 * a2
    c4 = c2 * c2
    c6 = c4 * c2
    c8 = c4 * c4
    # y = c^2/a^2: pi/(4A) = pi P(y)/(4a), sum_{m>=N+2} 2^m c_m^2 = 2^(N+1) a^2 Q(y); both to y^4,
    # multiplied through by powers of a so that one division remains
    p8 = a4 * a4 + 0.25 * a6 * c2 + (9.0 / 64.0) * a4 * c4 + (25.0 / 256.0) * a2 * c6 + (1225.0 / 16384.0) * c8
    q6 = w * (0.125 * a4 * c4 + 0.0625 * a2 * c6 + (41.0 / 1024.0) * c8)
    u2 = u * u
    return 0.25 * math.pi * (8.0 * ar * ar * a6 + u2 * (rest * a6 + q6)) * p8 / (u2 * a6 * a6 * a2 * a)


@njit(cache=True, inline="always", error_model="numpy")
def _mutual(ar, s2, t2, d2, steps):
    """M/mu0 at squared distance d2 with ``steps`` square-root steps (a constant here unrolls the loop)."""
    a, b, u = _start(s2, t2, d2)
    rest = 0.0
    w = 2.0
    for _ in range(steps - 1):
        a, b, rest, w = _step(a, b, rest, w)
    return _finish(ar, u, a, b, rest, w)


@njit(cache=True, inline="always", error_model="numpy")
def _map_steps(ar, s2, t2, d2, out, n, steps):
    for k in range(n):
        out[k] = _mutual(ar, s2, t2, d2[k], steps)


@njit(cache=True, error_model="numpy")
def _mutual_map(ar, s2, t2, steps, d2, out, n):
    """out[k] = M/mu0 at squared distances d2[k], k < n, with ``steps`` square-root steps (at least)."""
    # one loop per literal step count: unrolled, branch-free, vectorised
    if steps <= 1:
        _map_steps(ar, s2, t2, d2, out, n, 1)
    elif steps == 2:
        _map_steps(ar, s2, t2, d2, out, n, 2)
    elif steps == 3:
        _map_steps(ar, s2, t2, d2, out, n, 3)
    elif steps == 4:
        _map_steps(ar, s2, t2, d2, out, n, 4)
    elif steps == 5:
        _map_steps(ar, s2, t2, d2, out, n, 5)
    else:  # circles touching the magnet's rim to ~1e-12: a loop of steps in each element
        _map_steps(ar, s2, t2, d2, out, n, steps)


@njit(cache=True, error_model="numpy")
def _circle_mutuals(radius, r, d2, out, n):
    """M/mu0 of the magnet rim (radius) and a circle of radius r at squared distances d2[:n]."""
    sp = radius + r
    sm = radius - r
    _mutual_map(radius * r, sp * sp, sm * sm, agm_steps(abs(sm) / sp), d2, out, n)


@njit(cache=True, error_model="numpy")
def loop_mutual_per_mu0(a, r, d):
    """M/mu0 (m) of two coaxial circles of radii a, r (m) at axial distance d (m); a != r or d != 0."""
    s2 = (a + r) * (a + r)
    t2 = (a - r) * (a - r)
    d2 = d * d
    return _mutual(a * r, s2, t2, d2, agm_steps(math.sqrt((t2 + d2) / (s2 + d2))))


@njit(cache=True)
def loop_mutual_per_mu0_array(a, r, d):
    """:func:`loop_mutual_per_mu0` over equal-length float64 arrays of radii a, r and distances d (m)."""
    out = np.empty(d.shape[0])
    for j in range(d.shape[0]):
        out[j] = loop_mutual_per_mu0(a[j], r[j], d[j])
    return out
