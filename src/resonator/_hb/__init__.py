"""Kernels: harmonic balance of the resonator by alternating frequency-time (AFT), one module per stage.

No objects, no I/O: numba ``@njit(cache=True)`` functions over float64 arrays and floats. The
physics is not restated here: every force, gain and tangent comes from :mod:`resonator.force_kernels`
(``internal_force``, ``internal_force_dz``, ``internal_force_dv``, ``gain``, ``gain_slope``), so an
effect added there appears in the time-domain and the harmonic-balance solvers at once.

Equation (drive ``u(t) = U cos(ωt)``, τ = ωt)::

    m ω² z_ττ + internal_force(z, ω z_τ) − g(z)·U·cos τ = 0

Unknowns: the truncated Fourier series with H harmonics and the DC term, ``x`` of length
``n = 2H+1``: ``z(τ) = x[0] + Σ_k x[2k−1] cos kτ + x[2k] sin kτ`` (metres).

Residual: Galerkin projection of the equation on the same basis (weights 1 for DC, 2 for the
harmonics, i.e. Fourier coefficients, in N), evaluated on N equidistant samples of one period.
The inertia term is exact in the frequency domain; the forces are sampled in time (AFT).

Jacobian (analytic): with ``s(τ) = ∂f/∂z − g'(z)·U cos τ`` and ``c(τ) = ∂f/∂v`` on the samples,
``J = −m ω² K² + G[s] + ω G[c]·D`` where ``G[w]_ij = weight_i · mean(w φ_i φ_j)`` is built from the
Fourier coefficients of ``w`` up to 2H by the product-to-sum identities (exact on the discrete
grid, O(N·H + H²) instead of O(N·H²)), ``D`` the derivative matrix and ``K`` the harmonic orders.

Coulomb friction (a near-step in time when v_s ≪ |v|) is integrated exactly from the zero
crossings of v instead of being sampled (see ``FRICTION_SIGN_RATIO``), so its coefficients carry
no aliasing error; every other force is sampled.

Stability (1 degree of freedom): Liouville gives the product of the two Floquet multipliers
``exp(−∮ c/m dt) < 1`` for positive damping, so a branch can only lose stability through a real
multiplier crossing +1 (saddle-node: ``det J`` changes sign) or −1 (period doubling: ``det`` of
the Hill matrix on half-integer harmonics changes sign). Both determinants are positive on a
stable branch (they are for the linear oscillator and only change sign at those crossings), so
``stable = det J > 0 and det J_half > 0`` — two small LU factorisations per point, which keeps the
branch-following sweep cheap. The validated API cross-checks this with Hill's eigenvalues.
"""

from __future__ import annotations

from resonator._hb.aft_kernels import trig_tables, HBWork
from resonator._hb.continuation_kernels import hb_continuation
from resonator._hb.friction_kernels import FRICTION_SIGN_RATIO
from resonator._hb.newton_kernels import (hb_residual, hb_residual_sampled, hb_eval, hb_newton, hb_stability_signs, hill_matrices)
from resonator._hb.sweep_kernels import (hb_sweep, td_attractor, new_state, NEED_TD, SweepState, SweepOpts, SweepOut, N_STATS, STAT_ARC_POINTS, STAT_BACKTRACKS, STAT_CHORD_ITERS, STAT_CHORD_POINTS, STAT_FRESH_POINTS, STAT_JUMPS, STAT_NEWTON_POINTS, STAT_REFRESHES, STAT_TD_FALLBACKS)
from resonator._hb.timedomain_kernels import td_cycles
from resonator._hb.waveform_kernels import waveform_extrema, linear_guess
from resonator._hb.aft_kernels import _new_work as new_work

__all__ = [
    "FRICTION_SIGN_RATIO",
    "trig_tables",
    "hb_residual",
    "hb_residual_sampled",
    "hb_eval",
    "hb_newton",
    "hb_stability_signs",
    "waveform_extrema",
    "td_cycles",
    "hb_sweep",
    "td_attractor",
    "new_state",
    "NEED_TD",
    "SweepState",
    "new_work",
    "hb_continuation",
    "linear_guess",
    "hill_matrices",
    "HBWork",
    "SweepOpts",
    "SweepOut",
    "N_STATS",
    "STAT_ARC_POINTS",
    "STAT_BACKTRACKS",
    "STAT_CHORD_ITERS",
    "STAT_CHORD_POINTS",
    "STAT_FRESH_POINTS",
    "STAT_JUMPS",
    "STAT_NEWTON_POINTS",
    "STAT_REFRESHES",
    "STAT_TD_FALLBACKS",
]
