"""Harmonic-balance kernels: a short time-domain integration (the one RK4 step of
:mod:`resonator.force_kernels`) to find the attractor after a jump, sampled into a Fourier series."""

from __future__ import annotations

import numpy as np
from numba import njit

from resonator._hb.aft_kernels import _TWO_PI, _fourier
from resonator.force_kernels import accel_kind_of, rk4_step
from resonator.layout import ST_ESCAPED, ST_OK, ST_UNSTABLE


# ----------------------------------------------------------------------------------------------
# short time-domain integration (to find the attractor after a jump)
# ----------------------------------------------------------------------------------------------
@njit(cache=True)
def _td_cycles_kind(z, v, omega, U, p, n_cycles, steps_per_sample, ct, st, H, zlo, zhi, x_out, kind):
    """:func:`td_cycles` for the acceleration ``kind`` of the shared RK4 step."""
    N = ct.shape[1]
    spp = N * steps_per_sample
    h = _TWO_PI / omega / spp
    su = np.empty(2 * spp + 1)             # drive at the half steps: one trig table per call
    for m in range(2 * spp + 1):
        su[m] = U * np.cos(omega * (0.5 * h * m))
    zs = np.empty((1, N))
    change = np.inf
    for cyc in range(n_cycles):
        z_start = z
        v_start = v
        for i in range(spp):
            if i % steps_per_sample == 0:
                zs[0, i // steps_per_sample] = z
            z, v = rk4_step(z, v, h, su[2 * i], su[2 * i + 1], su[2 * i + 2], p, kind)
            if z < zlo or z > zhi:             # an infinite bound is never crossed
                return z, v, ST_ESCAPED, change
            if not (np.isfinite(z) and np.isfinite(v)):
                return z, v, ST_UNSTABLE, change
        change = max(abs(z - z_start), abs(v - v_start) / omega)
    Q = np.empty((2, H + 1))
    _fourier(zs, np.int64(0), H, ct, st, Q, np.int64(0))
    x_out[0] = Q[0, 0]
    for k in range(1, H + 1):
        x_out[2 * k - 1] = 2.0 * Q[0, k]
        x_out[2 * k] = 2.0 * Q[1, k]
    return z, v, ST_OK, change


@njit(cache=True)
def td_cycles(z, v, omega, U, p, n_cycles, steps_per_sample, ct, st, H, zlo, zhi, x_out):
    """Fixed-step RK4 (the shared :func:`resonator.force_kernels.rk4_step`) over ``n_cycles`` drive
    periods of ``U cos ωt`` from (z, v) at drive phase 0. Fills x_out with the Fourier series
    (H harmonics) of the last period.

    Returns (z, v, status, cycle change): status ST_OK, ST_ESCAPED (z beyond the escape bound
    ``zlo/zhi`` given for it; the caller decides which bound it was) or ST_UNSTABLE (a non-finite
    state inside the bounds: the step is unstable); the change is max(|Δz|, |Δv|/ω) between the
    last two period starts.
    """
    return _td_cycles_kind(z, v, omega, U, p, n_cycles, steps_per_sample, ct, st, H, zlo, zhi, x_out,
                           accel_kind_of(p))
