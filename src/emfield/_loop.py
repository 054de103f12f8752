"""Layer 1 (kernels): closed-form k_em of a winding, from coaxial-loop mutual inductances.

The axially magnetized cylinder (radius a, height h, polarization J) is a current sheet K = J/mu0
on its side (:mod:`emfield._sheet`). The force on it from a coaxial filament of radius r carrying
i is the force between the filament and that sheet; integrating dM/dz over the sheet leaves its two
ends::

    F_z / i = (J/mu0) [M(d_top) - M(d_bottom)],   d_top = z - h/2,  d_bottom = z + h/2,

with z the filament height relative to the magnet centre and M(d) the mutual inductance of two
coaxial circles (radii a, r, distance d), Maxwell's
``M/mu0 = sqrt(a r) [(2/k - k) K(k) - (2/k) E(k)]``, ``k^2 = 4 a r / beta^2``,
``beta^2 = (a + r)^2 + d^2``, ``alpha^2 = (a - r)^2 + d^2``.

It is evaluated with the arithmetic-geometric mean started at (beta, alpha):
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
alpha/beta of a circle (d = 0), where the mean converges slowest.

The winding kernel evaluates a fixed number of steps without branches over a contiguous array of
squared face distances, which LLVM vectorises (``error_model='numpy'``: no zero-division checks in
the loop; IEEE sqrt and division, no fast-math). Per circle radius (layer and cross-section node)
the terms (a +/- r)^2 and a r are computed once; per cross-section node the squared distances are
computed once for all layers. On a uniform offset grid whose spacing shares a lattice with the turn
pitch and the magnet height (:func:`shared_lattice`), every face distance is base + q g with
integer q, and :func:`winding_kem_grid_into` evaluates each distinct one once.

Sign convention as :mod:`emfield.coupling`: k_em = sum_q w_q 2 pi r_q B_r(r_q, z_q - s), which this
equals. A winding is passed as its parameters, in the convention of :mod:`emfield.geometry` (turn
centres at ``first_radius + pitch*layer`` and ``(i - (n_axial-1)/2) * pitch``) plus the unit-disc
cross-section rule ``(dx, dy, weight)`` of :func:`emfield.geometry.cross_section_rule`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["AGM_TOLERANCE", "agm_steps", "loop_mutual_per_mu0", "winding_kem", "winding_kem_into",
           "winding_kem_grid", "winding_kem_grid_into", "winding_workspace", "shared_lattice"]

# eps_{N+1} bound: the first neglected tail terms are ~0.1 eps^10 ~ 1e-19 relative.
AGM_TOLERANCE = 2.0 ** -6
_MAX_STEPS = 60
# A shared lattice g = step/D is looked for with D up to this; commensurate means within this
# relative tolerance (a few ulp: decimal inputs such as 60e-6 / 10e-6 are not exact in binary).
_LATTICE_MAX_DIVISOR = 8
_LATTICE_TOLERANCE = 64 * 2.220446049250313e-16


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
def winding_workspace(n_positions, n_axial):
    """Scratch arrays (squared distances, mutual inductances) for :func:`winding_kem_into`."""
    size = 2 * n_positions * n_axial
    return np.empty(size), np.empty(size)


@njit(cache=True, error_model="numpy")
def winding_kem_into(s, radius, height, polarization, first_radius, pitch, n_axial, layers, wire_radius,
                     dx, dy, weight, out, d2buf, mbuf):
    """k_em (N/A) at offsets s[j] written to out[j]; scratch from :func:`winding_workspace`.

    Parameters as :func:`winding_kem`; ``out`` has at least ``s.shape[0]`` elements.
    """
    _winding_prepare(s.shape[0], out)
    n_pos = s.shape[0]
    n = n_axial
    block = 2 * n
    size = n_pos * block
    half = 0.5 * height
    z_first = -0.5 * (n - 1) * pitch
    for q in range(weight.shape[0]):
        # squared face distances, per position: the n top faces, then the n bottom faces
        for j in range(n_pos):
            base = z_first + wire_radius * dy[q] - s[j]
            o = j * block
            for i in range(n):
                z = base + i * pitch
                dt = z - half
                db = z + half
                d2buf[o + i] = dt * dt
                d2buf[o + n + i] = db * db
        wq = weight[q] * polarization
        for layer in range(layers):
            _circle_mutuals(radius, first_radius + pitch * layer + wire_radius * dx[q], d2buf, mbuf, size)
            for j in range(n_pos):
                o = j * block
                acc0 = 0.0
                acc1 = 0.0
                i = 0
                while i + 1 < n:  # two chains: half the add latency, fixed order
                    acc0 += mbuf[o + i] - mbuf[o + n + i]
                    acc1 += mbuf[o + i + 1] - mbuf[o + n + i + 1]
                    i += 2
                if i < n:
                    acc0 += mbuf[o + i] - mbuf[o + n + i]
                out[j] += wq * (acc0 + acc1)


@njit(cache=True)
def winding_kem(s, radius, height, polarization, first_radius, pitch, n_axial, layers, wire_radius,
                dx, dy, weight):
    """k_em (N/A) of a winding at magnet offsets s[j] (m, magnet centre minus coil centre).

    Parameters
    ----------
    s : float64 array
        Magnet offsets, m.
    radius, height, polarization : float
        Magnet radius (m), height (m), polarization (T).
    first_radius, pitch : float
        Radius of the innermost turn centres and turn pitch, m.
    n_axial, layers : int
        Turns per layer and number of layers.
    wire_radius : float
        Bare wire radius, m (scales the cross-section offsets).
    dx, dy, weight : float64 arrays
        Cross-section rule on the unit disc (weights sum to 1).
    """
    out = np.empty(s.shape[0])
    d2buf, mbuf = winding_workspace(s.shape[0], n_axial)
    winding_kem_into(s, radius, height, polarization, first_radius, pitch, n_axial, layers, wire_radius,
                     dx, dy, weight, out, d2buf, mbuf)
    return out


@njit(cache=True)
def _winding_prepare(n_pos, out):
    for j in range(n_pos):
        out[j] = 0.0


@njit(cache=True)
def shared_lattice(step, pitch, height):
    """(D, P, H) with step = D g, pitch = P g, height = H g for one g (D <= 8), or (0, 0, 0).

    When they exist, every face distance of a uniform offset grid (spacing ``step``) lies on
    ``base + q g`` with integer q, so each distinct distance is evaluated once.
    """
    for dd in range(1, _LATTICE_MAX_DIVISOR + 1):
        g = step / dd
        p = pitch / g
        h = height / g
        pr = round(p)
        hr = round(h)
        if pr >= 1 and abs(p - pr) <= _LATTICE_TOLERANCE * p and abs(h - hr) <= _LATTICE_TOLERANCE * max(h, 1.0):
            return dd, int(pr), int(hr)
    return 0, 0, 0


@njit(cache=True, error_model="numpy")
def winding_kem_grid_into(s, s_step, radius, height, polarization, first_radius, pitch, n_axial, layers,
                          wire_radius, dx, dy, weight, out, d2buf, mbuf):
    """As :func:`winding_kem_into` for a uniform grid ``s[j] = s[0] + j s_step``, reusing repeated distances.

    When the grid spacing, the turn pitch and the magnet height share a lattice
    (:func:`shared_lattice`) and that needs fewer distances than the 2 n_axial x positions
    pairs, M is evaluated once per lattice distance and each pair reads its two values; otherwise
    this is :func:`winding_kem_into`. The lattice distances differ from the directly computed ones
    by rounding only (relative <= ~1e-14 of the winding length).
    """
    n_pos = s.shape[0]
    n = n_axial
    dd, pp, hh = shared_lattice(s_step, pitch, height) if s_step > 0.0 else (0, 0, 0)
    for j in range(n_pos):  # not the grid it claims to be: the direct route
        if abs(s[j] - (s[0] + j * s_step)) > _LATTICE_TOLERANCE * (abs(s[0]) + j * s_step):
            dd = 0
    q_min = -(n_pos - 1) * dd
    count = (n - 1) * pp + hh - q_min + 1
    if dd == 0 or count >= 2 * n * n_pos:
        winding_kem_into(s, radius, height, polarization, first_radius, pitch, n_axial, layers, wire_radius,
                         dx, dy, weight, out, d2buf, mbuf)
        return
    g = s_step / dd
    _winding_prepare(n_pos, out)
    z_first = -0.5 * (n - 1) * pitch
    for q in range(weight.shape[0]):
        base = z_first + wire_radius * dy[q] - s[0] - 0.5 * height  # top face distance of (i, j) = (0, 0)
        for k in range(count):
            dist = base + (k + q_min) * g
            d2buf[k] = dist * dist
        wq = weight[q] * polarization
        for layer in range(layers):
            _circle_mutuals(radius, first_radius + pitch * layer + wire_radius * dx[q], d2buf, mbuf, count)
            for j in range(n_pos):
                k = -j * dd - q_min  # top face of turn 0 at offset j; turn i adds i P, the bottom face H
                acc0 = 0.0
                acc1 = 0.0
                i = 0
                while i + 1 < n:
                    acc0 += mbuf[k] - mbuf[k + hh]
                    acc1 += mbuf[k + pp] - mbuf[k + pp + hh]
                    k += 2 * pp
                    i += 2
                if i < n:
                    acc0 += mbuf[k] - mbuf[k + hh]
                out[j] += wq * (acc0 + acc1)


@njit(cache=True)
def winding_kem_grid(s, s_step, radius, height, polarization, first_radius, pitch, n_axial, layers, wire_radius,
                     dx, dy, weight):
    """k_em (N/A) on a uniform offset grid s (spacing s_step, m); see :func:`winding_kem_grid_into`."""
    out = np.empty(s.shape[0])
    d2buf, mbuf = winding_workspace(s.shape[0], n_axial)
    winding_kem_grid_into(s, s_step, radius, height, polarization, first_radius, pitch, n_axial, layers,
                          wire_radius, dx, dy, weight, out, d2buf, mbuf)
    return out
