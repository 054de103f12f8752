"""The diagnosis on real rigs (../shared/data): the cause each rig's own source or data make
unambiguous, with the gain the issue asks for, and no selected fit against a decisive backbone."""

import json

import pytest

from fwnav.cli import main

pytestmark = pytest.mark.slow


def _diagnose(files, tmp_path):
    out = tmp_path / "d.json"
    assert main(["-q", "diagnose", *map(str, files), "--json", str(out)]) == 0
    return json.loads(out.read_text())


def _no_contradiction(doc):
    for c in doc["candidates"]:
        if c["decision"]["code"] in ("selected", "ambiguous_with_selected"):
            bb = doc["backbone"]
            if bb and bb["decisive"] and abs(c["backbone_shift"]) > 1e-9:
                assert (c["backbone_shift"] > 0) == (bb["direction"] == "hardening"), c["labels"]


def test_nems_ldv_hardening_with_gain_above_3(shared_data, tmp_path):
    doc = _diagnose([shared_data / "nems_ldv" / "sweeps.csv"], tmp_path)
    assert doc["selected"] == ["cubic_stiffness:hardening"]
    assert doc["gain"] >= 3.0
    assert doc["backbone"]["direction"] == "hardening" and doc["backbone"]["decisive"]
    _no_contradiction(doc)
    assert doc["timings_s"]["total"] < 120


def test_frid_magmech_hardening_with_gain_above_5_and_the_level_finding(shared_data, tmp_path):
    doc = _diagnose([shared_data / "frid_magmech" / "sweeps.csv"], tmp_path)
    # hardening, with the drive law the levels ask for (the drive is a shaker's generator volts)
    assert doc["selected"][0] == "cubic_stiffness:hardening"
    assert set(doc["selected"]) <= {"cubic_stiffness:hardening", "drive_exponent"}
    assert doc["gain"] >= 5.0
    _no_contradiction(doc)
    gain = next(f for f in doc["level_findings"] if f["parameter"] == "gain_per_mass")
    assert len(gain["per_level"]) == 4 and all(r["uncertainty"] > 0 for r in gain["per_level"])
    if gain["significant"]:
        assert gain["candidate_gain"] is not None and gain["candidate_gain"] > 1.0
    offered = [c for c in doc["candidates"] if "drive_exponent" in c["effects"]]
    assert offered, "the drive law is offered for the level finding"
    assert all(c["decision"]["code"] in ("offered", "selected") for c in offered)
    # every candidate says why it was or was not selected, with the numbers of its rule
    for c in doc["candidates"]:
        d = c["decision"]
        assert d["code"] and {"chi2_drop", "bic_penalty", "heldout_chi2_drop", "heldout_margin"} <= set(d)


@pytest.mark.parametrize("seed, softening, method", [(1, False, "hb"), (2, False, "hb"), (1, True, "hb"),
                                                     (4, True, "hb"), (1, False, "time")])
def test_beam_regime_is_named_with_its_parameters(tmp_path, seed, softening, method):
    """Issue 19's strong regime (synthetic.make_beam_case: Q 190-570, the riding branch 6-10x the
    lower one, 1-2 % noise and dropouts, no device): the family right (a softening cubic may be
    reported ambiguous with a quadratic spring, never confidently wrong), gain >= 5, k_nl/k within
    20 %, the model-free noise within 1.5x of the generator's."""
    from resonator.diagnosis import synthetic as S

    case = S.make_beam_case(seed, tmp_path / "beam", softening=softening, method=method)
    doc = _diagnose([case.path], tmp_path)
    assert doc["selected"] == [case.label]
    assert set(doc["ambiguous_with"]) <= ({"quadratic_stiffness"} if softening else set())
    assert doc["gain"] >= 5.0
    knl = doc["selected_params"]["cubic_over_linear_stiffness_per_m2"]["value"]
    assert knl == pytest.approx(case.truth["cubic_over_linear_stiffness_per_m2"], rel=0.2)
    assert 1 / 1.5 <= doc["noise"]["amp"] / case.truth["noise_rel"] <= 1.5
    _no_contradiction(doc)
