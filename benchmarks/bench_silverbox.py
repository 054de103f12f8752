#!/usr/bin/env python
"""Benchmark of the time-series diagnosis on the Silverbox record (real data).

Measures, in one run:

* the full :func:`resonator.diagnosis.timeseries.diagnose_timeseries` on ``train_val`` (linear baseline,
  every single effect and pair fitted on the first 70 %, input-reconstruction check, held-out
  selection on the last 30 %, final refits; goal < 60 s on the 2-core machine), per stage and per
  candidate;
* one simulation of the record by the numba kernel against scipy ``solve_ivp`` (RK45, rtol 1e-8) of
  the same model driven by the same interpolated input (the ratio is the speed-up);
* the benchmark scores (RMSE in mV on y[50:], state from the first 50 outputs) of the linear
  baseline, the selected model, and - for the table in docs/silverbox.md - the selected structure
  with each input interpolation and a richer 7-parameter variant, next to the published numbers.

Prints a table and writes benchmarks/results/bench_silverbox.json. Usage::

    python benchmarks/bench_silverbox.py [SILVERBOX_FOLDER]
"""

from __future__ import annotations

import json
import platform
import sys
import time
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

from emfield.errors import InputError
from resonator import layout as K
from resonator.diagnosis.datasets import TEST_SETS, load_silverbox, score_silverbox
from resonator.diagnosis.timeseries import (INTERPOLATIONS, diagnose_timeseries, fit_timeseries,
                                  simulate_timeseries)

ROOT = Path(__file__).resolve().parents[1]
GOAL_S = 60.0
PUBLISHED_MV = {  # LITERATURE.md, section A (current split) and B (classic split, arrow test)
    "LTI state space (Champneys et al. 2024)": (6.96, 14.4, 6.58),
    "polynomial NARX (Champneys et al. 2024)": (0.640, 2.25, 0.571),
    "best known (SOTA*, Champneys et al. 2024)": (0.36, 0.26, 0.32),
    "grey-box physical model, 5 par. (Hjalmarsson & Schoukens 2004; classic split, arrow)":
        (None, 0.96, None),
    "linear + static NL feedback, 10 par. (Paduart et al. 2004; classic split, arrow)": (None, 0.38, None),
}


def _n_model(fit) -> int:
    """Model parameters: the fitted ones minus the initial state (z0, v0), which is per record."""
    return fit.n_parameters - 2


def _scores(fit, data) -> dict:
    return {k: round(v.rms_error_mV, 4) for k, v in score_silverbox(fit, data).items()}


def _solve_ivp_time(fit, tv, n: int) -> float:
    """Wall time of solve_ivp (RK45, rtol 1e-8) on the same model over the first n samples."""
    p = fit.p
    t = tv.time_s[:n]
    u = tv.u_V[:n]
    f0 = fit.force_offset_N

    def rhs(tt, s):
        uu = np.interp(tt, t, u)
        return [s[1], (uu + f0 - (p[K.P_K] * s[0] + p[K.P_KNL] * s[0] ** 3 + p[K.P_DAMP] * s[1]))
                / p[K.P_MASS]]
    t0 = time.perf_counter()
    solve_ivp(rhs, (t[0], t[-1]), list(fit.initial_state), t_eval=t, rtol=1e-8, atol=1e-12)
    return time.perf_counter() - t0


def main(argv: list[str]) -> int:
    try:
        data = load_silverbox(argv[1] if len(argv) > 1 else None)
    except InputError as exc:
        print(f"bench_silverbox: {exc}")
        return 2
    tv = data.sets["train_val"]
    # warm-up: numba cache load on a short piece
    diagnose_timeseries(tv.time_s[:4000], tv.u_V[:4000], tv.y_V[:4000], "force",
                        candidates=[("cubic_stiffness",)], input_interpolation="band_limited")
    t0 = time.perf_counter()
    d = diagnose_timeseries(tv.time_s, tv.u_V, tv.y_V, "force")
    t_diag = time.perf_counter() - t0

    sel = d.selected_fit
    n_cmp = 4000  # samples for the kernel-versus-solve_ivp comparison (solve_ivp is slow)
    t0 = time.perf_counter()
    n_rep = 5
    for _ in range(n_rep):
        simulate_timeseries(sel, tv.time_s, tv.u_V, initial_state=sel.initial_state)
    t_sim = (time.perf_counter() - t0) / n_rep
    t0 = time.perf_counter()
    for _ in range(n_rep):
        simulate_timeseries(sel, tv.time_s[:n_cmp], tv.u_V[:n_cmp], initial_state=sel.initial_state)
    t_sim_short = (time.perf_counter() - t0) / n_rep
    t_ivp = _solve_ivp_time(sel, tv, n_cmp)

    rows = {"linear baseline (diagnosis)": (_scores(d.baseline, data), _n_model(d.baseline))}
    rows["selected: " + " + ".join(d.selected) + f" ({d.input_interpolation})"] = (
        _scores(sel, data), _n_model(sel))
    ablation = {}
    for interp in INTERPOLATIONS:
        f = fit_timeseries(tv.time_s, tv.u_V, tv.y_V, effects=sel.effects, input_interpolation=interp)
        ablation[interp] = _scores(f, data)
        rows[f"{' + '.join(sel.labels)}, {interp} input"] = (ablation[interp], _n_model(f))
    rich_eff = ("cubic_stiffness", "quadratic_stiffness", "quadratic_damping")
    rich = fit_timeseries(tv.time_s, tv.u_V, tv.y_V, effects=rich_eff,
                          input_interpolation=d.input_interpolation)
    rows["cubic + quadratic stiffness + quadratic damping (not selected)"] = (
        _scores(rich, data), _n_model(rich))

    print(f"Silverbox diagnosis on train_val ({tv.u_V.shape[0]} samples): {t_diag:.1f} s "
          f"(goal < {GOAL_S:.0f} s) - selected {list(d.selected)}, gain {d.gain:.1f}x")
    print("  stages:", ", ".join(f"{k} {v:.2f}" for k, v in d.timings_s.items()))
    print(f"  one simulation of the record: {1e3 * t_sim:.1f} ms; of its first {n_cmp} samples: numba "
          f"{1e3 * t_sim_short:.1f} ms, solve_ivp {1e3 * t_ivp:.0f} ms (ratio {t_ivp / t_sim_short:.0f}x)")
    print(f"  cause: {d.cause}")
    print("  input reconstruction (held-out rms of the best-fitting structure on train_val): " + ", ".join(
        f"{k} {1e3 * v:.3f} mV" for k, v in d.interpolation_heldout_m.items()))
    print()
    print(f"{'model':<72} {'#par':>4} {'multisine':>9} {'arrow':>7} {'no-extr':>7}   (RMSE mV; #par "
          "without the 2 initial-state values)")
    for name, (sc, npar) in rows.items():
        print(f"{name:<72} {npar:>4} " + " ".join(f"{sc[k]:>9.3f}" if i == 0 else f"{sc[k]:>7.3f}"
                                                 for i, k in enumerate(TEST_SETS)))
    for name, vals in PUBLISHED_MV.items():
        print(f"{name:<72} {'':>4} " + " ".join(
            (f"{v:>9.3f}" if i == 0 else f"{v:>7.3f}") if v is not None else (" " * 9 if i == 0 else " " * 7)
            for i, v in enumerate(vals)))
    out = {
        "benchmark": "bench_silverbox",
        "machine": platform.platform(),
        "python": platform.python_version(),
        "samples": int(tv.u_V.shape[0]),
        "diagnosis_s": t_diag,
        "goal_s": GOAL_S,
        "timings_s": d.timings_s,
        "simulation_record_s": t_sim,
        "comparison_samples": n_cmp,
        "simulation_numba_s": t_sim_short,
        "simulation_solve_ivp_s": t_ivp,
        "simulation_speedup": t_ivp / t_sim_short,
        "selected": list(d.selected),
        "gain": d.gain,
        "input_interpolation": d.input_interpolation,
        "interpolation_heldout_mV": {k: 1e3 * v for k, v in d.interpolation_heldout_m.items()},
        "substeps": sel.substeps,
        "cause": d.cause,
        "params_selected": sel.params,
        "uncertainty_selected": sel.uncertainty,
        "candidates": [{"effects": list(c.labels), "heldout_rms_error_mV": 1e3 * c.heldout_rms_error_m,
                        "gain": c.gain, "delta_bic": c.delta_bic, "significant": c.significant,
                        "status": c.fit.status} for c in d.candidates],
        "scores_mV": {name: {"n_parameters": npar, **sc} for name, (sc, npar) in rows.items()},
        "published_mV": {k: dict(zip(TEST_SETS, v)) for k, v in PUBLISHED_MV.items()},
    }
    res = ROOT / "benchmarks" / "results"
    res.mkdir(parents=True, exist_ok=True)
    (res / "bench_silverbox.json").write_text(json.dumps(out, indent=1))
    print(f"\nwrote {res / 'bench_silverbox.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
