"""scripts/fault_matrix.py stays in CI: its output, bounds, interrupt and integrity rows (issue 23,
the "23-out" block) run as real `fwnav` commands, and none may misbehave (`-m slow`, ~5 min)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# Blocks of rows run here, by the word their names share (`fault_matrix.py --only WORD`).
SUBSETS = ("23-out", "in23", "num23")


@pytest.mark.slow
@pytest.mark.parametrize("word", SUBSETS)
def test_fault_matrix_rows_end_as_a_clear_error_or_a_correct_result(tmp_path, word):
    out = tmp_path / "matrix.json"
    # the fwnav of this environment first on PATH: the script runs `fwnav` as a user does
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}"}
    run = subprocess.run([sys.executable, str(ROOT / "scripts" / "fault_matrix.py"), "--only", word, "--json",
                          str(out)], capture_output=True, text=True, env=env, timeout=1800)
    assert run.returncode == 0, run.stderr[-2000:]
    table = json.loads(out.read_text())
    assert table["rows"], f"no row matches {word!r}"
    bad = [r for r in table["rows"] if r["verdict"] == "misbehaved"]
    assert not bad, "\n".join(f"{r['case']}: {r['detail']}" for r in bad)
    assert table["counts"]["clear error"] + table["counts"]["correct"] + table["counts"]["not run"] == len(table["rows"])
    # a Ctrl-C row is "not run" when the command ended before it was due: at least one must interrupt
    ctrl_c = [r for r in table["rows"] if "Ctrl-C" in r["case"]]
    assert not ctrl_c or any(r["verdict"] == "correct" for r in ctrl_c), ctrl_c
