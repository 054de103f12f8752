#!/usr/bin/env python
"""Benchmark of the time-series diagnosis on a positioning stage without a spring (synthetic).

Measures, in one run, on records of :func:`resonator.diagnosis.synthetic.make_stage_record`
(PD-controlled rigid carriage, exact Coulomb sticking, 0.5 µm sensor noise):

* the full :func:`resonator.diagnosis.timeseries.diagnose_timeseries` (all default candidates) on
  the 20 000-sample stage with Coulomb + viscous friction: selection, Fc, m, k, gain, held-out
  error against the model-free noise floor, wall time per stage;
* the drift floor of the smoothed friction itself: the selected structure simulated at the *true*
  parameters with the fit's own v_ε and sub-steps (what no fit can go below);
* the same loop around a spring-mass without friction (5 000 samples, all default candidates):
  what is selected (nothing, if there is no false positive).

Prints a table and writes benchmarks/results/bench_stage.json. Usage::

    python benchmarks/bench_stage.py
"""

from __future__ import annotations

import json
import platform
import sys
import time
from pathlib import Path

import numpy as np

from resonator import layout as K
from resonator.diagnosis.timeseries import _kernels as TK
from resonator.diagnosis.timeseries._fit import _make_problem, _q_from_fit, _simulate_q
from resonator.diagnosis.synthetic import make_stage_record
from resonator.diagnosis.timeseries import diagnose_timeseries

ROOT = Path(__file__).resolve().parents[1]


def _truth_drift(d, r) -> float:
    """Held-out rms error of the selected structure at the true m, c, Fc (k = 0, F0 = 0), m."""
    f = d.selected_fit
    dt = f.sample_interval_s
    prob = _make_problem(dt, r.force_N, r.displacement_m, "force", f.input_interpolation, 0.0, f.substeps,
                         None, None, 0.0)
    q, n_p = _q_from_fit(f)
    q[K.P_MASS], q[K.P_DAMP], q[K.P_FC] = r.truth["mass_kg"], r.truth["damping_N_s_per_m"], r.truth["coulomb_force_N"]
    q[K.P_K] = q[K.P_KNL] = q[K.P_K2] = q[K.P_C2] = 0.0
    q[n_p + TK.X_F0] = 0.0
    q[n_p + TK.X_Z0] = r.displacement_m[0]
    q[n_p + TK.X_V0] = (r.displacement_m[1] - r.displacement_m[0]) / dt
    out, _ = _simulate_q(prob, q, n_p, r.displacement_m.shape[0])
    h = d.holdout_start_index
    return float(np.sqrt(np.mean((out - r.displacement_m)[h:] ** 2)))


def main(argv: list[str]) -> int:
    rows = {}
    stage = make_stage_record(0, n_samples=20000)
    t0 = time.perf_counter()
    d = diagnose_timeseries(stage.time_s, stage.force_N, stage.displacement_m, drive_kind="force")
    t_stage = time.perf_counter() - t0
    sel = d.selected_fit
    floor = _make_problem(1e-3, stage.force_N, stage.displacement_m, "force", "zoh", 0.0, None, None, None,
                          0.0).noise_floor_m
    rows["stage"] = {
        "samples": int(stage.time_s.shape[0]), "seconds": t_stage, "selected": list(d.selected),
        "gain": d.gain, "truth": stage.truth,
        "params_selected": dict(sel.params) if sel is not None else None,
        "uncertainty_selected": dict(sel.uncertainty) if sel is not None else None,
        "heldout_rms_error_m": sel.heldout_rms_error_m if sel is not None else None,
        "noise_floor_m": floor, "substeps": sel.substeps if sel is not None else None,
        "truth_drift_heldout_m": _truth_drift(d, stage) if sel is not None and "coulomb_friction" in sel.effects
        else None,
        "timings_s": d.timings_s, "cause": d.cause,
        "discrepancies": [dict(x) for x in d.discrepancies],
    }
    spring = make_stage_record(1, n_samples=5000, coulomb_N=0.0, stiffness_N_per_m=400.0)
    t0 = time.perf_counter()
    ds = diagnose_timeseries(spring.time_s, spring.force_N, spring.displacement_m, drive_kind="force")
    rows["spring_no_friction"] = {
        "samples": int(spring.time_s.shape[0]), "seconds": time.perf_counter() - t0,
        "selected": list(ds.selected), "gain": ds.gain, "truth": spring.truth,
        "baseline_params": dict(ds.baseline.params), "baseline_heldout_rms_error_m": ds.baseline.heldout_rms_error_m,
        "cause": ds.cause,
    }
    print(f"{'record':<22}{'samples':>8}{'time s':>8}  {'selected':<40}{'gain':>7}")
    for name, r in rows.items():
        print(f"{name:<22}{r['samples']:>8}{r['seconds']:>8.1f}  {', '.join(r['selected']) or '-':<40}{r['gain']:>7.3g}")
    s = rows["stage"]
    if s["params_selected"] is not None:
        p = s["params_selected"]
        print(f"stage: Fc {p.get('coulomb_force_N', 0.0):.4g} N (true {stage.truth['coulomb_force_N']}), m "
              f"{p['mass_kg']:.4g} kg (true {stage.truth['mass_kg']}), k {p['stiffness_N_per_m']:.3g} N/m (true 0), "
              f"held-out {s['heldout_rms_error_m']:.3g} m vs noise floor {s['noise_floor_m']:.3g} m; smoothed "
              f"friction at the true parameters: {s['truth_drift_heldout_m']}")
    print(f"stage cause: {s['cause']}")
    out = {"benchmark": "bench_stage", "machine": platform.platform(), "python": platform.python_version(),
           "records": rows}
    res = ROOT / "benchmarks" / "results"
    res.mkdir(parents=True, exist_ok=True)
    (res / "bench_stage.json").write_text(json.dumps(out, indent=1, default=float))
    print(f"\nwrote {res / 'bench_stage.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
