"""Kernels: the resonator driven by a *sampled* input, for output-error identification.

Pure ``@njit(cache=True)`` functions over float64 arrays; the physics and the RK4 step are the
shared :func:`resonator.force_kernels.rk4_step` (its acceleration from ``internal_force`` and ``gain``)::

    m z'' = g(z)·(u(t) + F0/g(0)) − internal_force(z, z', p)   (F0: time-series extension)

The force offset rides on the drive samples as a bias F0/g(0), so the one shared step serves: with
constant coupling (force, base-acceleration and most current records) that is exactly a constant
force F0; with the k_em table it is a bias of the drive chain whose force at rest is F0.

Parameter vector ``q`` = ``p`` (the packed array of docs/architecture.md, length ``n_p``) followed by
the time-series extension block (indices relative to ``n_p``):

====  ==========  ===========================================================================
0     X_F0        constant force offset F0, N (static bias of the drive/sensor chain)
1     X_Z0        displacement at the first sample, m
2     X_V0        velocity at the first sample, m/s
====  ==========  ===========================================================================

The input is given on the RK4 evaluation points: ``u3[j] = (u(t_j), u(t_j + hs/2), u(t_j + hs))``
for every sub-step ``j`` of length ``hs = dt/n_sub`` (sample ``k`` owns sub-steps
``k*n_sub .. k*n_sub + n_sub - 1``). Keeping the three values per sub-step (rather than a shared
grid) lets a zero-order hold be exact: the end point of a sub-step takes the left limit.
:func:`input_on_substeps` builds ``u3`` for zero-order hold, linear and cubic (Catmull-Rom)
interpolation with a fractional delay; the band-limited (Fourier) interpolation is done with numpy
FFTs in :mod:`resonator.diagnosis.timeseries._fit` (``_band_limited_u3``).

A simulation that leaves ``|z| <= z_limit`` (or turns non-finite) stops; the remaining outputs are
set to ``z_limit`` so that a least-squares step into an unstable region is rejected, never NaN.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from resonator.force_kernels import accel_kind_of, gain, rk4_step

__all__ = [
    "X_F0", "X_Z0", "X_V0", "X_SIZE",
    "INTERP_ZOH", "INTERP_LINEAR", "INTERP_CUBIC",
    "STATUS_OK", "STATUS_DIVERGED",
    "input_on_substeps", "simulate_sampled", "jacobian_fd",
]

X_F0 = 0
X_Z0 = 1
X_V0 = 2
X_SIZE = 3

INTERP_ZOH = 0
INTERP_LINEAR = 1
INTERP_CUBIC = 2

STATUS_OK = 0
STATUS_DIVERGED = 1

# A zero-order hold evaluated exactly on a sample boundary must take the value of the interval that
# ends there; this offset (in samples) moves such points just inside their own interval.
_ZOH_EDGE = 1e-9


@njit(cache=True)
def _sample_value(u, s, mode):
    """Input at fractional sample position s (samples since the first one); ends are held."""
    n = u.shape[0]
    if mode == INTERP_ZOH:
        k = int(np.floor(s))
        if k < 0:
            return u[0]
        if k > n - 1:
            return u[n - 1]
        return u[k]
    k = int(np.floor(s))
    if k < 0:
        return u[0]
    if k >= n - 1:
        return u[n - 1]
    t = s - k
    u0 = u[k]
    u1 = u[k + 1]
    if mode == INTERP_LINEAR:
        return u0 + t * (u1 - u0)
    um = u[k - 1] if k >= 1 else 2.0 * u0 - u1
    u2 = u[k + 2] if k + 2 < n else 2.0 * u1 - u0
    # Catmull-Rom: C1 cubic through the samples, exact for quadratics.
    return u0 + 0.5 * t * ((u1 - um) + t * ((2.0 * um - 5.0 * u0 + 4.0 * u1 - u2)
                                            + t * (3.0 * (u0 - u1) + u2 - um)))


@njit(cache=True)
def input_on_substeps(u, n_sub, mode, delay_samples):
    """RK4 input points ``u3`` (shape ((n-1)·n_sub, 3)) of samples u, delayed by delay_samples."""
    n = u.shape[0]
    m = (n - 1) * n_sub
    u3 = np.empty((m, 3))
    for j in range(m):
        s0 = j / n_sub - delay_samples
        s1 = (j + 0.5) / n_sub - delay_samples
        s2 = (j + 1.0) / n_sub - delay_samples
        if mode == INTERP_ZOH:
            # all three points of a sub-step lie in the same hold interval as its start
            s2 = s2 - _ZOH_EDGE
            s1 = s1 - _ZOH_EDGE
            s0 = s0 + _ZOH_EDGE
        u3[j, 0] = _sample_value(u, s0, mode)
        u3[j, 1] = _sample_value(u, s1, mode)
        u3[j, 2] = _sample_value(u, s2, mode)
    return u3


@njit(cache=True)
def _simulate_kind(u3, q, n_p, n_sub, dt, z_limit, out, kind):
    """:func:`simulate_sampled` for the acceleration ``kind`` of the shared RK4 step."""
    p = q[:n_p]
    # F0 enters as a drive bias F0/g(0): exact for constant coupling (g(z) = P_KEM0); for the k_em
    # table the offset is a bias of the drive chain, force g(z)·F0/g(0) (F0 is the force at rest)
    bias = q[n_p + X_F0] / gain(0.0, p)
    z = q[n_p + X_Z0]
    v = q[n_p + X_V0]
    hs = dt / n_sub
    n = out.shape[0]
    out[0] = z
    for k in range(n - 1):
        for i in range(n_sub):
            j = k * n_sub + i
            z, v = rk4_step(z, v, hs, u3[j, 0] + bias, u3[j, 1] + bias, u3[j, 2] + bias, p, kind)
        if not (abs(z) <= z_limit and abs(v) < np.inf):
            for r in range(k + 1, n):
                out[r] = z_limit
            return STATUS_DIVERGED
        out[k + 1] = z
    return STATUS_OK


@njit(cache=True)
def simulate_sampled(u3, q, n_p, n_sub, dt, z_limit, out):
    """Fixed-step RK4 (the shared :func:`resonator.force_kernels.rk4_step`) over all sub-steps; writes z
    at the n sample times into out; returns status.

    The acceleration kind is chosen here, from the parameters."""
    return _simulate_kind(u3, q, n_p, n_sub, dt, z_limit, out, accel_kind_of(q[:n_p]))


@njit(cache=True)
def jacobian_fd(u3, q, n_p, directions, n_sub, dt, z_limit, base, jac):
    """Forward-difference Jacobian of the simulated output along each row of ``directions``.

    ``jac[:, j] = sim(q + directions[j]) − base``: each direction already carries its step, the
    caller divides by it. ``base`` is ``sim(q)`` on the same samples. Returns the number of
    perturbed simulations that diverged (their columns hold the ``z_limit`` fill).
    """
    n = base.shape[0]
    nf = directions.shape[0]
    qq = q.copy()
    tmp = np.empty(n)
    bad = 0
    for j in range(nf):
        for i in range(q.shape[0]):
            qq[i] = q[i] + directions[j, i]
        if simulate_sampled(u3, qq, n_p, n_sub, dt, z_limit, tmp) != STATUS_OK:
            bad += 1
        for r in range(n):
            jac[r, j] = tmp[r] - base[r]
    return bad
