"""HBResult.plot draws what the result holds: for a linear resonator the stable curve is the closed-form
amplitude F/sqrt((k - m w²)² + (R w)²); for the paper's Duffing spring the unstable branch and the folds
are drawn where the result puts them. (Real assertions for the smoke test test_hb.py::test_plots.)"""

from __future__ import annotations

import math

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from resonator import hb  # noqa: E402
from resonator.model import Model  # noqa: E402

M_KG, K_N_PER_M, R_N_S_PER_M, KEM_N_PER_A = 6.78e-6, 19.1, 0.00085, 0.004   # Table 2 used values
I_PEAK_A = 0.080 * math.sqrt(2.0)


def _lines(ax):
    return {line.get_label(): line for line in ax.get_lines()}


def test_linear_curve_is_drawn_at_the_closed_form_amplitude():
    model = Model(mass_kg=M_KG, stiffness_N_per_m=K_N_PER_M, damping_N_s_per_m=R_N_S_PER_M,
                  kem_rest_N_per_A=KEM_N_PER_A)
    res = hb.harmonic_balance(model, I_PEAK_A, 280.0, 330.0, harmonics=3)
    ax = res.plot().axes[0]   # .plot() returns the Figure
    try:
        lines = _lines(ax)
        f, a_um = (np.asarray(v, dtype=float) for v in lines["stable"].get_data())
        assert np.all(np.isfinite(a_um)) and f.size == res.frequency_Hz.size   # linear: stable everywhere
        w = 2.0 * math.pi * f
        closed_um = KEM_N_PER_A * I_PEAK_A / np.hypot(K_N_PER_M - M_KG * w ** 2, R_N_S_PER_M * w) * 1e6
        assert a_um == pytest.approx(closed_um, rel=1e-6)
        assert np.all(np.isnan(lines["unstable"].get_data()[1].astype(float)))
        assert "folds" not in lines
        assert "Hz" in ax.get_xlabel() and "µm" in ax.get_ylabel()
    finally:
        plt.close("all")


def test_duffing_curve_draws_its_unstable_branch_and_folds():
    model = Model(mass_kg=M_KG, stiffness_N_per_m=K_N_PER_M, damping_N_s_per_m=R_N_S_PER_M,
                  kem_rest_N_per_A=KEM_N_PER_A, cubic_stiffness_N_per_m3=126e6)
    res = hb.harmonic_balance(model, I_PEAK_A, 280.0, 330.0, harmonics=3)
    ax = res.plot().axes[0]   # .plot() returns the Figure
    try:
        lines = _lines(ax)
        stable = np.asarray(lines["stable"].get_data()[1], dtype=float)
        unstable = np.asarray(lines["unstable"].get_data()[1], dtype=float)
        assert np.array_equal(np.isfinite(stable), res.stable) and np.array_equal(np.isfinite(unstable), ~res.stable)
        assert np.nanmax(unstable) > 0 and len(res.folds) == 2                   # the hardening S-curve
        fx, fy = (np.asarray(v, dtype=float) for v in lines["folds"].get_data())
        assert fx == pytest.approx([q.frequency_Hz for q in res.folds], rel=1e-15)
        assert fy == pytest.approx([q.amplitude_m * 1e6 for q in res.folds], rel=1e-15)
    finally:
        plt.close("all")
