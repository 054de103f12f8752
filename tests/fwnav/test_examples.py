"""The three scripts in examples/ run as written (a subprocess each, in a temporary folder).

Each builds its own coil table in a fresh process, so all three are slow tests (``.ci/run`` runs them).

Each gets a fresh output folder and a private k_em cache (``FWNAV_CACHE``) so it cannot depend on
files left by another run; the checks are on what a user would look at: exit code, the files it
says it wrote, and the key lines of its output.
"""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def _run(script: str, tmp_path: Path, *args: str) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    env["FWNAV_CACHE"] = str(tmp_path / "cache")
    env["MPLBACKEND"] = "Agg"
    res = subprocess.run([sys.executable, str(EXAMPLES / script), *args], cwd=tmp_path, env=env,
                         capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, f"{script} failed:\n{res.stdout}\n{res.stderr}"
    return res


@pytest.mark.slow
def test_new_coil_sweep(tmp_path):
    res = _run("new_coil_sweep.py", tmp_path, "out")
    assert "peak |k_em|" in res.stdout and "up   sweep" in res.stdout and "down sweep" in res.stdout
    with open(tmp_path / "out" / "new_coil_sweep.csv", newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    assert {r["sweep"] for r in rows} == {"up", "down"}
    assert all(float(r["amplitude_m"]) > 0 for r in rows)
    assert (tmp_path / "out" / "new_coil_sweep.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.slow
def test_efficiency_vs_wire_radius(tmp_path):
    res = _run("efficiency_vs_wire_radius.py", tmp_path, "out")
    with open(tmp_path / "out" / "efficiency_vs_wire_radius.csv", newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) >= 4
    eta = [float(r["eta_e_pct"]) for r in rows]
    assert all(0.0 < e < 100.0 for e in eta)
    assert "wire radius" in res.stdout
    assert (tmp_path / "out" / "efficiency_vs_wire_radius.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.slow
def test_diagnose_csv(tmp_path):
    res = _run("diagnose_csv.py", tmp_path, "--out", "out")
    assert "selected: ('cubic_stiffness:hardening',)" in res.stdout
    result = json.loads((tmp_path / "out" / "diagnosis.json").read_text(encoding="utf-8"))
    assert result["selected"] == ["cubic_stiffness:hardening"]
    assert result["gain"] > 2.0
