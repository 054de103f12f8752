"""The three scripts in examples/ run as written (a subprocess each, in a temporary folder).

Each builds its own coil table in a fresh process, so all three runs are slow tests (``.ci/run`` runs them);
the check of their docstring numbers against their code is fast.

Each gets a fresh output folder and a private k_em cache (``FWNAV_CACHE``) so it cannot depend on
files left by another run; the checks are on what a user would look at: exit code, the files it
says it wrote, and the key lines of its output.
"""

from __future__ import annotations

import ast
import csv
import json
import math
import os
import re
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


# Docstring numbers against the code (fast: the scripts are parsed, not run). A number with a unit
# in a docstring must be a literal of the code in SI; "60 mA" where the code has 0.03 is a stale text.
_DOC_UNITS = {"mA": 1e-3, "µm": 1e-6, "mm": 1e-3, "%": 1e-2, "N/m³": 1.0, "Hz": 1.0, "-turn": 1.0, "-layer": 1.0}
_DOC_WORDS = {"one": 1, "two": 2, "three": 3, "four": 4, "five": 5, "six": 6, "seven": 7, "eight": 8}
_DOC_NUMBER = re.compile(r"(?<![\w.])(\d+(?:\.\d+)?(?:e[+-]?\d+)?|" + "|".join(_DOC_WORDS) + r")\s?("
                         + "|".join(re.escape(u) for u in sorted(_DOC_UNITS, key=len, reverse=True)) + r")(?!\w)")


def _docstring_mismatches(source: str) -> tuple[int, list[str]]:
    """(numbers checked, the docstring numbers with a unit that no literal of the code equals)."""
    tree = ast.parse(source)
    docs = [ast.get_docstring(n) for n in ast.walk(tree)
            if isinstance(n, (ast.Module, ast.FunctionDef, ast.ClassDef))]
    doc_nodes = {id(n.body[0].value) for n in ast.walk(tree)
                 if isinstance(n, (ast.Module, ast.FunctionDef, ast.ClassDef)) and ast.get_docstring(n)}
    literals = [float(n.value) for n in ast.walk(tree) if isinstance(n, ast.Constant) and id(n) not in doc_nodes
                and isinstance(n.value, (int, float)) and not isinstance(n.value, bool)]
    checked, bad = 0, []
    for doc in filter(None, docs):
        for number, unit in _DOC_NUMBER.findall(doc):
            value = float(_DOC_WORDS.get(number, number)) * _DOC_UNITS[unit]
            checked += 1
            if not any(math.isclose(value, x, rel_tol=1e-9) for x in literals):
                bad.append(f"{number} {unit}")
    return checked, bad


@pytest.mark.parametrize("script", ["new_coil_sweep.py", "efficiency_vs_wire_radius.py", "diagnose_csv.py"])
def test_example_docstring_numbers_are_the_code_numbers(script):
    checked, bad = _docstring_mismatches((EXAMPLES / script).read_text(encoding="utf-8"))
    assert checked >= 1, f"{script}: no number with a unit found in its docstrings"
    assert bad == [], f"{script}: docstring numbers not in the code: {bad}"


def test_docstring_check_catches_a_stale_current():
    stale = '"""Sweep at 60 mA rms with a 16-turn coil."""\nCURRENT_RMS_A = 0.03\nTURNS = 16\n'
    assert _docstring_mismatches(stale) == (2, ["60 mA"])
    assert _docstring_mismatches(stale.replace("0.03", "0.06")) == (2, [])
