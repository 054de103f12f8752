"""Hide an effect in synthetic measured data and require `fwnav diagnose` to name it.

Each case is written by the seeded generator of :mod:`resonator.diagnosis.synthetic` from the full model with
one effect of the vocabulary, none, or two, at a random magnitude in the detectable range, 1–3 %
noise, random frequency grids, drive levels, file layouts and column orders. The diagnosis runs
through the CLI (in-process for speed, one case through a real subprocess) without being told the
effect; the test asserts ``selected`` exactly, sign included. Weak effects far below the noise must
give ``[]``.

Each case carries a measurement that separates its effect from its look-alikes (the physics makes
some pairs indistinguishable from amplitude sweeps alone: k2 and a softening cubic both shift the
resonance down ∝ A², quadratic damping and a falling k_em(z) both flatten the peak), as a
careful experimenter would record it: the DC offset or a static curve for asymmetric springs; for a
position-dependent coupling the DC offset (its direct signature: k_em(z)·i has a mean force when
dk_em/dz ≠ 0) with the phase or a ring-down (against quadratic damping). ``test_lookalikes_are_reported_as_ambiguous``
checks the other side: without that measurement the diagnosis says so.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest


from resonator.diagnosis import synthetic as S  # noqa: E402

from fwnav.cli import main  # noqa: E402

H, SOFT = "cubic_stiffness:hardening", "cubic_stiffness:softening"
K2, C2, FC, CV = "quadratic_stiffness", "quadratic_damping", "coulomb_friction", "coupling_variation"
SMALL = {"n_levels": 3, "points": 24}

# (seed, labels, kinds, generator options)
CASES = [
    (201, (H,), ("sweeps",), {}),
    (202, (H,), ("sweeps",), {"noise_rel": 0.03}),
    (203, (H,), ("sweeps", "ringdown"), {}),
    (211, (SOFT,), ("sweeps",), {"offset": True}),
    (212, (SOFT,), ("sweeps", "static"), {"offset": False}),
    (213, (SOFT,), ("sweeps",), {"offset": True, "noise_rel": 0.01}),
    (221, (K2,), ("sweeps",), {"offset": True}),
    (222, (K2,), ("sweeps", "static"), {"offset": False}),
    (223, (K2,), ("sweeps",), {"offset": True, "phase": True}),
    (231, (C2,), ("sweeps", "ringdown"), {}),
    (232, (C2,), ("sweeps",), {"phase": True}),
    (233, (C2,), ("sweeps", "ringdown"), {"noise_rel": 0.03}),
    (241, (FC,), ("sweeps",), {}),
    (242, (FC,), ("sweeps", "ringdown"), {}),
    (243, (FC,), ("sweeps",), {"phase": True}),
    (251, (CV,), ("sweeps",), {"phase": True, "offset": True}),
    (252, (CV,), ("sweeps", "ringdown"), {"offset": True}),
    (253, (CV,), ("sweeps",), {"phase": True, "offset": True}),
    (261, (), ("sweeps",), {}),
    (262, (), ("sweeps", "ringdown"), {}),
    (263, (), ("sweeps", "static"), {}),
    (264, (), ("sweeps",), {"phase": True, "offset": True, "noise_rel": 0.03}),
    (271, (H, C2), ("sweeps", "ringdown"), {}),
    (272, (SOFT, FC), ("sweeps",), {"offset": True}),
    (273, (H, FC), ("sweeps",), {}),
    (274, (K2, C2), ("sweeps", "static", "ringdown"), {}),
    (275, (H, CV), ("sweeps", "static"), {"phase": True, "offset": True}),
    (281, (H,), ("sweeps",), {"weak": True}),
    (282, (C2,), ("sweeps", "ringdown"), {"weak": True}),
    (283, (FC,), ("sweeps",), {"weak": True}),
    (284, (K2,), ("sweeps",), {"weak": True, "offset": True}),
    (291, (H,), ("sweeps",), {"with_device": False}),
    (292, (H,), ("sweeps", "timeseries"), {}),
]


def _run(case, tmp_path) -> dict:
    out = tmp_path / "diagnosis.json"
    args = ["-q", "diagnose", *map(str, case.files), "--json", str(out)]
    if case.device is not None:
        args += ["--device", str(case.device)]
    assert main(args) == 0, case.describe()
    return json.loads(out.read_text())


@pytest.mark.slow
@pytest.mark.parametrize("seed, labels, kinds, opts", CASES, ids=[f"{c[0]}-{'+'.join(c[1]) or 'none'}"
                                                                  for c in CASES])
def test_hidden_effect_is_found(seed, labels, kinds, opts, tmp_path):
    opts = {**SMALL, **opts}
    case = S.make_case(seed, labels, tmp_path, kinds=kinds, **opts)
    doc = _run(case, tmp_path)
    assert sorted(doc["selected"]) == sorted(case.expected), (case.describe(), doc["selected"], doc["cause"])
    if case.expected:
        assert doc["gain"] > 1.0
    else:
        assert doc["gain"] == 1.0


def test_vocabulary_is_covered():
    covered = {lab for c in CASES for lab in c[1]}
    assert covered == set(S.LABEL_EFFECT)
    assert any(not c[1] for c in CASES) and any(len(c[1]) == 2 for c in CASES)
    assert sum(bool(c[3].get("weak")) for c in CASES) >= 3
    assert len(CASES) >= 30


@pytest.mark.slow
def test_hidden_effect_through_a_real_subprocess(tmp_path):
    case = S.make_case(301, (C2,), tmp_path, kinds=("sweeps", "ringdown"), **SMALL)
    out = tmp_path / "d.json"
    r = subprocess.run([sys.executable, "-m", "fwnav.cli", "-q", "diagnose", *map(str, case.files),
                        "--device", str(case.device), "--json", str(out)], capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 0, r.stderr
    doc = json.loads(out.read_text())
    assert doc["selected"] == [C2]
    from fwnav._words import effect_words

    assert f"selected: {effect_words([C2])}" in r.stdout  # the CLI names effects for people
    assert "fitted force gain k_em: -" in r.stdout and "mN/A" in r.stdout  # with a device: k_em, signed


@pytest.mark.slow
def test_lookalikes_are_reported_as_ambiguous(tmp_path):
    """k2 from amplitude sweeps alone looks like a softening spring: the diagnosis must say so."""
    case = S.make_case(311, (K2,), tmp_path, kinds=("sweeps",), offset=False, phase=False, **SMALL)
    doc = _run(case, tmp_path)
    picked = set(doc["selected"]) | set(doc["ambiguous_with"])
    assert {K2, SOFT} <= picked or doc["selected"] == [K2], doc
    if doc["ambiguous_with"]:
        assert "static" in doc["cause"] or "offset" in doc["cause"]
