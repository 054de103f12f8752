"""resonator.diagnosis.sweeps._features: the measured features of the sweep diagnosis against closed forms
(a log-parabola peak, averaged ring-down envelopes, a polynomial static curve)."""

from __future__ import annotations

import numpy as np
import pytest

from resonator.diagnosis.sweeps import _features as F


def test_peak_vertex_is_exact_for_a_log_parabola():
    f = np.array([250.0, 258.0, 263.0, 270.0, 281.0])
    fv, av = 264.3, 1.7e-4
    a = av * np.exp(-0.002 * (f - fv) ** 2)
    got_f, sf, got_a, _ = F.peak_of(f, a, 0.01)
    assert got_f == pytest.approx(fv, rel=1e-12) and got_a == pytest.approx(av, rel=1e-12)
    assert 0 < sf < 5


@pytest.mark.parametrize("kind", ["quadratic", "coulomb"])
def test_ringdown_curvature_sign_from_averaged_decay(kind):
    """Closed-form averaged envelopes: dA/dt = −aA − bA² (c2) is convex in log, −aA − c (Fc) concave."""
    t = np.linspace(0, 0.02, 40)
    a0, rate = 1e-4, 40.0
    if kind == "quadratic":
        b = 2e5
        env = rate * a0 * np.exp(-rate * t) / (rate + b * a0 * (1 - np.exp(-rate * t)))
    else:
        c = 1.5e-3
        env = (a0 + c / rate) * np.exp(-rate * t) - c / rate
    feats = F.ringdown(t, env, 1e-4)
    assert feats[0]["significant"]
    assert (feats[0]["value"] > 0) == (kind == "quadratic")


def test_static_features_recover_polynomial_coefficients():
    z = np.linspace(-1e-4, 1e-4, 21)
    k, k2, k3 = 19.1, 4e4, 3e8
    rng = np.random.default_rng(3)
    f = k * z + k2 * z ** 2 + k3 * z ** 3 + 1e-6 * rng.standard_normal(z.size)
    asym, curv = F.static(z, f)
    assert asym["value"] == pytest.approx(k2, rel=0.05) and asym["significant"]
    assert curv["value"] == pytest.approx(k3, rel=0.05) and curv["significant"]


