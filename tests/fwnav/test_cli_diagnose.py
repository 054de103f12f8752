"""`fwnav diagnose` as a user meets it: durations, the page for people, one sign of the fitted gain."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from fwnav.cli import main

EXAMPLE = Path(__file__).resolve().parents[2] / "src" / "fwnav" / "data" / "example"


@pytest.mark.slow
def test_diagnose_report_page_for_people(tmp_path, capsys):
    out = tmp_path / "report"
    assert main(["diagnose", str(EXAMPLE / "sweeps.csv"), str(EXAMPLE / "ringdown.csv"), "--report", str(out),
                 "--json", str(tmp_path / "d.json")]) == 0
    captured = capsys.readouterr()
    assert "diagnosis: " in captured.err and " s" in captured.err  # durations of the long steps
    assert "held-out error ratio" in captured.out
    # no device file: the drive gain is identified only per unit of the hidden mass, and says so
    assert "gain per unit mass" in captured.out and "mN/A" not in captured.out
    page = (out / "index.html").read_text(encoding="utf-8")
    assert "Held-out error ratio" in page and "stiffness k" in page and "force gain k_em" in page
    for identifier in ("stiffness_N_per_m", "baseline_misfit_vs_noise", "^1.", "e+08", "uW", "omega"):
        assert identifier not in page, identifier
    assert json.loads((tmp_path / "d.json").read_text())["selected"]
    assert sorted(p.name for p in (out / "figures").iterdir())


def test_read_only_folder_refused_even_as_root(tmp_path, capsys, monkeypatch):
    real = os.access
    target = tmp_path / "ro"
    target.mkdir()
    monkeypatch.setattr(os, "access", lambda p, mode: False if Path(p) == target else real(p, mode))
    assert main(["diagnose", str(EXAMPLE / "ringdown.csv"), "--json", str(target / "d.json")]) == 2
    assert "not writable" in capsys.readouterr().err
