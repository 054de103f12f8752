"""benchmarks/bench_real_data.py reads the diagnosis JSON as it is and as it is becoming (the
``ambiguous_with`` field in any of its forms), and docs/gen_benchmarks.py renders its table."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]


def _load(path: Path):
    spec = importlib.util.spec_from_file_location(path.stem, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def bench():
    return _load(ROOT / "benchmarks" / "bench_real_data.py")


@pytest.mark.parametrize("field, want", [
    (None, []),
    ([], []),
    (["quadratic_stiffness"], ["quadratic_stiffness"]),
    ([["cubic_stiffness:softening"], ["quadratic_stiffness", "quadratic_damping"]],
     ["cubic_stiffness:softening", "quadratic_stiffness + quadratic_damping"]),
    ([{"labels": ["quadratic_stiffness"], "heldout_difference": 0.1}], ["quadratic_stiffness"]),
])
def test_ambiguous_with_in_every_form(bench, field, want):
    doc = {} if field is None else {"ambiguous_with": field}
    assert bench._ambiguous(doc) == want


def test_residual_over_noise_of_sweeps_and_time_series(bench):
    assert bench._residual_over_noise({"noise": {"selected_model": {"ratio": 1.04}}})[0] == 1.04
    ts = {"noise": {"displacement_rms_m": 2e-4}, "timeseries": [{"selected_heldout_rms_error_m": 3e-4}]}
    assert bench._residual_over_noise(ts)[0] == pytest.approx(1.5)
    assert bench._residual_over_noise({"noise": {}}) == (None, "not reported")


def test_docs_table_of_the_sets():
    gen = _load(ROOT / "docs" / "gen_benchmarks.py")
    rows = gen._real_data_table({"commit": "abc", "sets": [
        {"set": "nems_ldv sweeps", "status": "ok", "selected": [], "gain": 1.0, "residual_over_noise": 7.38,
         "wall_s": 17.6},
        {"set": "synthetic beam, hardening", "status": "ok", "selected": ["cubic_stiffness:hardening"],
         "ambiguous_with": ["quadratic_stiffness"], "gain": 6.68, "residual_over_noise": 1.04,
         "k_nl_over_k_rel_error": -0.05, "noise_generator_rel": 0.0183, "noise_model_free_over_generator": 1.04,
         "noise_jump_aware_over_generator": 1.01, "wall_s": 20.5},
        {"set": "x", "status": "stopped after 300 s (--timeout)", "wall_s": 300.0}]})
    assert "| nems_ldv sweeps | nothing | – | 1 | 7.38 | – | – | 17.6 | ok |" in rows
    assert ("| synthetic beam, hardening | cubic_stiffness:hardening | quadratic_stiffness | 6.68 | 1.04 | -5% | "
            "1.04 (1.01) | 20.5 | ok |") in rows
    assert "| x | – | – | – | – | – | – | 300.0 | stopped after 300 s (--timeout) |" in rows
