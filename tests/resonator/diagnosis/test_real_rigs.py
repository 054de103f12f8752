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
    assert doc["selected"] == ["cubic_stiffness:hardening"]
    assert doc["gain"] >= 5.0
    _no_contradiction(doc)
    gain = next(f for f in doc["level_findings"] if f["parameter"] == "gain_per_mass")
    assert len(gain["per_level"]) == 4 and all(r["uncertainty"] > 0 for r in gain["per_level"])
    # every candidate says why it was or was not selected, with the numbers of its rule
    for c in doc["candidates"]:
        d = c["decision"]
        assert d["code"] and {"chi2_drop", "bic_penalty", "heldout_chi2_drop", "heldout_margin"} <= set(d)
