"""Kernels: closed-form k_em of a winding, from coaxial-loop mutual inductances.

The axially magnetized cylinder (radius a, height h, polarization J) is a current sheet K = J/mu0
on its side (:mod:`emfield._sheet_kernels`). The force on it from a coaxial filament of radius r carrying
i is the force between the filament and that sheet; integrating dM/dz over the sheet leaves its two
ends::

    F_z / i = (J/mu0) [M(d_top) - M(d_bottom)],   d_top = z - h/2,  d_bottom = z + h/2,

with z the filament height relative to the magnet centre and M(d) the mutual inductance of two
coaxial circles, evaluated by the AGM kernels of :mod:`emfield._elliptic_kernels` (one home of the
special functions; their docstring explains why the AGM form avoids the cancellation of Maxwell's
bracket).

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

import numpy as np
from numba import njit

from emfield._elliptic_kernels import _circle_mutuals

__all__ = ["winding_kem", "winding_kem_into",
           "winding_kem_grid", "winding_kem_grid_into", "winding_workspace", "shared_lattice"]

# A shared lattice g = step/D is looked for with D up to this; commensurate means within this
# relative tolerance (a few ulp: decimal inputs such as 60e-6 / 10e-6 are not exact in binary).
_LATTICE_MAX_DIVISOR = 8
_LATTICE_TOLERANCE = 64 * 2.220446049250313e-16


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
