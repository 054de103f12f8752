"""Shared test helpers for the resonator tests: an analytic stand-in k_em table (duck-typed KemTable).

The analytic profile k(s) = A·(s/w)·exp(-(s/w)^2) has the shape of a real magnet/coil coupling (odd
about the coil centre, one extremum each side), so the table code paths are exercised without
depending on the Magpylib field computation of emfield.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

KEM_PEAK_N_PER_A = 0.03
KEM_WIDTH_M = 0.8e-3


def analytic_kem(s):
    x = np.asarray(s, dtype=float) / KEM_WIDTH_M
    return KEM_PEAK_N_PER_A * x * np.exp(-x * x)


def analytic_dkem(s):
    x = np.asarray(s, dtype=float) / KEM_WIDTH_M
    return KEM_PEAK_N_PER_A * (1.0 - 2.0 * x * x) * np.exp(-x * x) / KEM_WIDTH_M


@dataclass(frozen=True, eq=False)
class AnalyticTable:
    """Duck-typed emfield.KemTable on a uniform grid."""

    z_m: np.ndarray
    kem_N_per_A: np.ndarray
    dkem_dz_N_per_A_m: np.ndarray

    @property
    def z0_m(self):
        return float(self.z_m[0])

    @property
    def dz_m(self):
        return float(self.z_m[1] - self.z_m[0])

    def kem_at(self, s_m):
        from emfield.interp_kernels import kem_interp_array

        s = np.atleast_1d(np.asarray(s_m, dtype=float))
        return kem_interp_array(s, self.z0_m, self.dz_m, self.kem_N_per_A, self.dkem_dz_N_per_A_m)


def analytic_table(z_min_m=-3e-3, z_max_m=3e-3, points=2001) -> AnalyticTable:
    z = np.linspace(z_min_m, z_max_m, points)
    return AnalyticTable(z, analytic_kem(z), analytic_dkem(z))


def paper_mechanics(**kw):
    """Table 2 used values as Model keyword arguments (constant coupling)."""
    base = dict(mass_kg=6.78e-6, stiffness_N_per_m=19.1, damping_N_s_per_m=0.00085,
                coupling="constant", kem_rest_N_per_A=0.01, resistance_ohm=0.075)
    base.update(kw)
    return base


def hb_trig_tables(n_samples: int, k_max: int):
    """The harmonic-balance trig tables, read-only as resonator.hb passes them to the kernels: a
    writable pair would make numba compile every kernel a test calls a second time."""
    from resonator import _hb as hb_kernels

    ct, st = hb_kernels.trig_tables(n_samples, k_max)
    ct.setflags(write=False)
    st.setflags(write=False)
    return ct, st
