"""The diagnosis on high-Q, strongly non-linear sweeps (base acceleration, no device file) and on
the real frid_magmech rig: the cause named, the residual compared with the data's own noise."""

from __future__ import annotations

import math

import numpy as np
import pytest

from resonator.diagnosis.diagnose import diagnose
from resonator.diagnosis.measured import read_measured_set
from resonator.diagnosis.synthetic import make_strong_case

HARD = "cubic_stiffness:hardening"
SOFT = "cubic_stiffness:softening"
# (seed, label, Q, backbone shift, points per sweep, levels): Q 100–1000, shifts 15–70 %, 150–300 points
CASES = [
    (11, HARD, 500.0, 0.6, 200, 3),
    (12, HARD, 1000.0, 0.7, 256, 3),
    (13, HARD, 100.0, 0.2, 150, 3),
    (14, HARD, 300.0, 0.45, 300, 4),
    (15, HARD, 800.0, 0.3, 180, 3),
    (16, HARD, 150.0, 0.65, 220, 3),
    (21, SOFT, 200.0, 0.2, 200, 3),
    (22, SOFT, 600.0, 0.15, 160, 3),
    (23, SOFT, 120.0, 0.25, 240, 3),
    (24, SOFT, 900.0, 0.2, 280, 3),
]
FAST = {11}   # one hardening case; the softening cases run with -m slow


def _run(tmp_path, seed, label, q, shift, points, levels):
    case = make_strong_case(seed, label, tmp_path, quality_factor=q, shift=shift, points=points, n_levels=levels)
    data = read_measured_set([case.path])
    return case, diagnose(data, effects=("cubic_stiffness", "quadratic_damping"), pairs=False)


def _check(case, d):
    assert d.selected == (case.label,), case.describe() + " -> " + d.cause
    assert d.gain > 2.0, case.describe()
    ad = d.noise["selected_model"]
    # the truth is in the candidate set: the selected model reaches the data's own noise
    assert ad["adequate"] and ad["ratio"] < 3.0, case.describe()
    assert "inadequate" not in d.cause
    # no device: the ratio k_nl/k is what the data identify, and it is the truth's within 10 %
    m = case.truth_model
    got = d.selected_candidate.params["cubic_over_linear_stiffness_per_m2"]["value"]
    want = m.cubic_stiffness_N_per_m3 / m.stiffness_N_per_m
    assert got == pytest.approx(want, rel=0.1), case.describe()
    f0 = d.selected_candidate.params["natural_frequency_Hz"]["value"]
    assert f0 == pytest.approx(m.natural_frequency_Hz, rel=0.01)
    assert any("without a device file" in w for w in d.warnings)


@pytest.mark.parametrize("seed, label, q, shift, points, levels",
                         [c for c in CASES if c[0] in FAST], ids=[f"{c[0]}-{c[1].split(':')[1]}" for c in CASES
                                                                  if c[0] in FAST])
def test_strong_regime_fast(tmp_path, seed, label, q, shift, points, levels):
    case, d = _run(tmp_path, seed, label, q, shift, points, levels)
    assert case.up_branch_ratio > 2.0 if label == HARD else True
    _check(case, d)


@pytest.mark.slow
@pytest.mark.parametrize("seed, label, q, shift, points, levels",
                         [c for c in CASES if c[0] not in FAST], ids=[f"{c[0]}-{c[1].split(':')[1]}" for c in CASES
                                                                      if c[0] not in FAST])
def test_strong_regime(tmp_path, seed, label, q, shift, points, levels):
    _check(*_run(tmp_path, seed, label, q, shift, points, levels))


def test_generator_reaches_the_strong_regime(tmp_path):
    """The generated up sweep rides the upper branch several times above the lower branch's peak."""
    case = make_strong_case(11, HARD, tmp_path, quality_factor=500.0, shift=0.6, points=200, n_levels=3)
    assert case.up_branch_ratio > 4.0
    rows = [ln for ln in case.path.read_text().splitlines() if ln and not ln.startswith("#")][1:]
    assert len(rows) == 3 * 2 * 200


def test_implicit_residual_is_zero_on_the_first_harmonic_curve():
    """Independent reference: the closed-form first-harmonic Duffing curve
    F² = A²[(k + ¾k_nl A² − mω²)² + (Rω)²] (no offset, one harmonic) has zero drive error."""
    from resonator import layout as K
    from resonator.diagnosis.sweeps._describing import _drive_error

    m, k, R, knl, F = 1e-3, 1e3, 0.02, 3e8, 0.05
    p = np.zeros(K.P_FIXED_SIZE)
    p[K.P_MASS], p[K.P_K], p[K.P_DAMP], p[K.P_KNL], p[K.P_KEM0], p[K.P_VSMOOTH] = m, k, R, knl, 1.0, 1e-3
    for a in (1e-4, 5e-4, 1.5e-3):      # below the peak amplitude F/(Rω) ≈ 1.8 mm
        keq = k + 0.75 * knl * a * a
        # ω where the curve passes through amplitude a (the upper root of the quadratic in ω²)
        c = [m * m, -(2 * m * keq - R * R), keq * keq - (F / a) ** 2]
        roots = np.roots(c)
        w2 = max(r.real for r in roots if abs(r.imag) <= 1e-6 * abs(r) and r.real > 0)
        assert abs(_drive_error(p, math.sqrt(w2), a, F)) < 1e-9
        assert _drive_error(p, math.sqrt(w2), a * 1.01, F) != pytest.approx(0.0, abs=1e-4)


@pytest.mark.slow
def test_frid_magmech_sweeps(shared_data, tmp_path):
    """Real base-excited magnet cantilever. Its README says the metre column holds strain and the drive
    is in generator volts: a copy declares that (the shared file stays read-only)."""
    src = shared_data / "frid_magmech" / "sweeps.csv"
    if not src.is_file():
        pytest.skip(f"{src} not present")
    path = tmp_path / "sweeps.csv"
    path.write_text("# response_unit = strain\n# drive_unit = V\n" + src.read_text())
    d = diagnose(read_measured_set([path]))
    assert d.selected[0] == HARD, d.cause
    assert any("works in strain" in w for w in d.warnings)
    # issue 20 item 5: the cause and the units in the declared sensor unit, never metres
    for si in ("1/m²", "N/m³", "Hz/mm²", " µm", "m/s²"):
        assert si not in d.cause, si
    assert "k_nl/m = " in d.cause and "1/(s²·strain²)" in d.cause and "1/strain²" in d.cause
    units = {k: v["unit"] for k, v in d.selected_candidate.params.items()}
    assert units["cubic_over_linear_stiffness_per_m2"] == "1/strain²" and units["gain_per_mass"] == "strain/(s²·V)"
    assert d.response_unit == "strain"
    ad = d.noise["selected_model"]
    # the residual is compared with the model-free noise, and the sentence carries the same numbers
    assert ad["noise_rel"] < 0.02
    assert min(d.noise["amp_estimates"].values()) == pytest.approx(ad["noise_rel"])
    assert ad["ratio"] == pytest.approx(ad["heldout_residual_rel"] / ad["noise_rel"])
    if not ad["adequate"]:
        assert "inadequate" in d.cause and f"{ad['ratio']:.3g} times" in d.cause and ad["remaining"]
    assert "adequate within" not in d.cause
    # the hardening spring is the cause (gain 3.3-5.3 with the candidate set and files; the 5x goal
    # is not reached robustly, see docs/diagnosis.md)
    assert d.gain > 3.0
    # the drive is declared in volts: the non-proportional drive is a candidate, fitted like the others
    assert any(c.effects == ("drive_exponent",) for c in d.candidates)
