#!/usr/bin/env python
"""Benchmark of the full diagnosis: 5 drive levels × up/down × 30 points.

Measures, in one run: the full `diagnose` (baseline, every single effect and pair, held-out
selection; goal < 10 s on the 2-core machine) in one process and with the candidate fits spread
over the worker processes (the default of the CLI), the time and model evaluations per candidate fit,
the cost of one model evaluation (all ten sweeps by harmonic balance), a cProfile summary of where
the time goes, and the ratio of exact leave-one-level-out refits to the one-step held-out
approximation the diagnosis uses (same candidate, same run). Prints a table and writes
benchmarks/results/bench_diagnose.json. Usage::

    python benchmarks/bench_diagnose.py
"""

from __future__ import annotations

import cProfile
import io
import json
import os
import platform
import pstats
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

from resonator.diagnosis import synthetic as S  # noqa: E402

from emfield import load_device  # noqa: E402
import importlib  # noqa: E402

D = importlib.import_module("resonator.diagnosis.diagnose")
from resonator.diagnosis.measured import read_measured_set  # noqa: E402

GOAL_S = 3.0
SEED = 7


def main() -> int:
    tmp = Path(tempfile.mkdtemp(prefix="bench_diagnose_"))
    case = S.make_case(SEED, ("cubic_stiffness:hardening",), tmp, kinds=("sweeps",), n_levels=5, points=30,
                       noise_rel=0.02, phase=False, offset=False, layout="one_file",
                       comment="benchmark data set")
    dev = load_device(case.device)
    data = read_measured_set(case.files, dev)
    t0 = time.perf_counter()
    D.diagnose(data, dev)                       # warm-up: numba cache load, k_em table
    warmup = time.perf_counter() - t0
    prof = cProfile.Profile()
    os.environ["FWNAV_WORKERS"] = "1"          # profile in one process (workers are invisible to it)
    t0 = time.perf_counter()
    prof.enable()
    res = D.diagnose(data, dev)
    prof.disable()
    del os.environ["FWNAV_WORKERS"]
    total = time.perf_counter() - t0
    # not profiled: sequential (one process) and with the worker processes (FWNAV_WORKERS unset)
    saved = os.environ.pop("FWNAV_WORKERS", None)
    os.environ["FWNAV_WORKERS"] = "1"
    t0 = time.perf_counter()
    D.diagnose(data, dev)
    total_sequential = time.perf_counter() - t0
    if saved is None:
        del os.environ["FWNAV_WORKERS"]
    else:
        os.environ["FWNAV_WORKERS"] = saved
    workers = D._workers(15)
    c0 = os.times()
    t0 = time.perf_counter()
    D.diagnose(data, dev)
    total_noprof = time.perf_counter() - t0
    c1 = os.times()
    cpu = (c1.user - c0.user) + (c1.system - c0.system) + (c1.children_user - c0.children_user) \
        + (c1.children_system - c0.children_system)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    # exact leave-one-level-out vs the one-step approximation, for the selected candidate
    st = res.plot_data["setup"]
    sel = res.plot_data["selected"]
    t0 = time.perf_counter()
    D._heldout(sel.space, st.prob, sel.fit, exact=False)
    t_one = time.perf_counter() - t0
    t0 = time.perf_counter()
    D._heldout(sel.space, st.prob, sel.fit, exact=True)
    t_exact = time.perf_counter() - t0
    tim = res.timings_s
    s = io.StringIO()
    pstats.Stats(prof, stream=s).sort_stats("tottime").print_stats(10)
    top = []
    for st_ in sorted(pstats.Stats(prof).stats.items(), key=lambda kv: -kv[1][2])[:10]:
        (fname, line, func), (cc, nc, tt, ct, callers) = st_
        top.append({"function": f"{Path(fname).name}:{line}({func})", "calls": nc, "self_s": tt, "cumulative_s": ct})
    rows = [(k or "baseline", v, tim["evaluations_per_candidate"].get(k, 0)) for k, v in tim["per_candidate_s"].items()]
    print(f"fwnav diagnose benchmark: {len(data.sweeps)} sweeps x {data.sweeps[0].frequency_Hz.size} points, "
          f"{len(res.candidates)} candidate sets, held-out groups {len(st.prob.groups)}")
    print(f"{'stage':38s} {'time [s]':>9s} {'evals':>6s}")
    for name, v, ev in rows:
        print(f"{name:38s} {v:9.3f} {ev:6d}")
    print(f"{'baseline fit':38s} {tim['baseline_fit']:9.3f}")
    print(f"{'all candidate fits':38s} {tim['candidate_fits']:9.3f}")
    print(f"{'held-out (one-step, all candidates)':38s} {tim['heldout_fits']:9.3f}")
    print(f"{'TOTAL (profiled)':38s} {total:9.3f}")
    print(f"{'TOTAL, one process':38s} {total_sequential:9.3f}")
    print(f"{f'TOTAL, {workers} worker process(es)':38s} {total_noprof:9.3f}   goal < {GOAL_S:g} s: "
          f"{'met' if total_noprof < GOAL_S else 'NOT met'} (speed-up {total_sequential / total_noprof:.2f}x)")
    print(f"{'CPU time of that run (all processes)':38s} {cpu:9.3f}")
    print(f"{'load average after it (2 cpus)':38s} {load:9.2f}")
    print(f"{'warm-up run (cache load)':38s} {warmup:9.3f}")
    print(f"harmonic-balance sweeps {tim['hb_sweeps']} ({tim['hb_sweeps_per_stage']})")
    print(f"model evaluations {tim['model_evaluations']}, {tim['seconds_per_evaluation'] * 1e3:.2f} ms each "
          f"({tim['seconds_per_evaluation'] / len(data.sweeps) * 1e3:.2f} ms per sweep)")
    print(f"held-out of the selected set: exact refits {t_exact:.3f} s vs one-step {t_one:.3f} s "
          f"(ratio {t_exact / t_one:.1f}x)")
    print(f"selected {list(res.selected)}, gain {res.gain:.3g}")
    print("where the time goes (cProfile, self time):")
    print("\n".join(s.getvalue().splitlines()[6:20]))
    out = {
        "benchmark": "bench_diagnose",
        "data": {"sweeps": len(data.sweeps), "points_per_sweep": int(data.sweeps[0].frequency_Hz.size),
                 "levels": len(data.levels()), "hidden": list(case.labels)},
        "total_s": total_noprof, "workers": workers, "total_one_process_s": total_sequential,
        "parallel_speedup": total_sequential / total_noprof,
        "total_profiled_s": total, "warmup_s": warmup, "goal_s": GOAL_S,
        "goal_met": total_noprof < GOAL_S,
        "baseline_fit_s": tim["baseline_fit"], "candidate_fits_s": tim["candidate_fits"],
        "heldout_s": tim["heldout_fits"],
        "per_candidate_s": tim["per_candidate_s"], "evaluations_per_candidate": tim["evaluations_per_candidate"],
        "model_evaluations": tim["model_evaluations"], "seconds_per_evaluation": tim["seconds_per_evaluation"],
        "hb_sweeps": tim["hb_sweeps"], "hb_sweeps_per_stage": tim["hb_sweeps_per_stage"],
        "cpu_s": cpu, "load_average_1min": load,
        "heldout_exact_s": t_exact, "heldout_one_step_s": t_one, "heldout_exact_over_one_step": t_exact / t_one,
        "selected": list(res.selected), "gain": res.gain,
        "profile_top_cumulative": top,
        "machine": {"python": platform.python_version(), "platform": platform.platform()},
    }
    path = ROOT / "benchmarks" / "results" / "bench_diagnose.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(out, indent=2) + "\n")
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
