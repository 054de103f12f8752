#!/usr/bin/env python
"""Benchmark of the diagnosis on a strong-regime file: 6 base-acceleration levels × up/down × 256
points (3072 rows), Q = 500, backbone shift 60 %, up sweeps on the upper branch about 5× the
lower-branch peak, no device file. Goal: < 15 s on the 2-core machine.

Measures, in one run: a warm-up (numba cache load), the diagnosis with the default worker
processes, the same in one process (the baseline of the ratio), the stage timings and the cost of
one model evaluation; checks that the cause is named (a timing of a wrong answer is no timing).
Prints a table and writes benchmarks/results/bench_strong_sweeps.json. Usage::

    python benchmarks/bench_strong_sweeps.py
"""

from __future__ import annotations

import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

from resonator.diagnosis.diagnose import diagnose
from resonator.diagnosis.measured import read_measured_set
from resonator.diagnosis.synthetic import make_strong_case

ROOT = Path(__file__).resolve().parents[1]
GOAL_S = 15.0
SEED = 1


def _timed(data, workers: str | None):
    saved = os.environ.pop("FWNAV_WORKERS", None)
    if workers is not None:
        os.environ["FWNAV_WORKERS"] = workers
    try:
        c0 = os.times()
        t0 = time.perf_counter()
        d = diagnose(data)
        wall = time.perf_counter() - t0
        c1 = os.times()
        d.timings_s["cpu_s"] = (c1.user - c0.user) + (c1.system - c0.system) + (c1.children_user - c0.children_user) \
            + (c1.children_system - c0.children_system)
        return d, wall
    finally:
        os.environ.pop("FWNAV_WORKERS", None)
        if saved is not None:
            os.environ["FWNAV_WORKERS"] = saved


def main() -> int:
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    tmp = Path(tempfile.mkdtemp(prefix="bench_strong_"))
    case = make_strong_case(SEED, "cubic_stiffness:hardening", tmp, quality_factor=500.0, shift=0.6, points=256,
                            n_levels=6)
    data = read_measured_set([case.path])
    t0 = time.perf_counter()
    diagnose(data)
    warmup = time.perf_counter() - t0
    d, t_default = _timed(data, None)
    d1, t_one = _timed(data, "1")
    ok = d.selected == (case.label,) and d1.selected == d.selected
    rows = [("case", case.describe()), ("rows", str(sum(s.frequency_Hz.size for s in data.sweeps))),
            ("selected", ", ".join(d.selected) or "nothing"), ("gain", f"{d.gain:.3g}"),
            ("held-out residual / noise", f"{d.noise['selected_model']['ratio']:.3g}"),
            ("warm-up run, s", f"{warmup:.1f}"), ("diagnose (default workers), s", f"{t_default:.1f}"),
            ("diagnose (1 process), s", f"{t_one:.1f}"), ("ratio 1 process / default", f"{t_one / t_default:.2f}"),
            ("goal, s", f"{GOAL_S:.0f}"), ("meets goal", str(t_default < GOAL_S)),
            ("CPU time, default workers (all processes), s", f"{d.timings_s['cpu_s']:.1f}"),
            ("model evaluations", str(d.timings_s["model_evaluations"])),
            ("harmonic-balance sweeps", f"{d.timings_s['hb_sweeps']} {d.timings_s['hb_sweeps_per_stage']}"),
            ("load average at start (2 cpus)", f"{load:.2f}"),
            ("load average at the end", f"{os.getloadavg()[0]:.2f}")]
    rows += [(f"  stage {k}, s", f"{v:.2f}") for k, v in d.timings_s.items() if isinstance(v, float)]
    w = max(len(r[0]) for r in rows)
    for k, v in rows:
        print(f"{k:<{w}}  {v}")
    out = {"benchmark": "bench_strong_sweeps", "machine": platform.platform(), "cpus": os.cpu_count(),
           "case": case.describe(), "selected": list(d.selected), "cause_named": ok, "gain": d.gain,
           "residual_over_noise": d.noise["selected_model"]["ratio"], "warmup_s": warmup,
           "diagnose_default_workers_s": t_default, "diagnose_one_process_s": t_one, "goal_s": GOAL_S,
           "meets_goal": t_default < GOAL_S, "load_average_1min": load,
           "load_average_1min_end": os.getloadavg()[0], "cpu_s": d.timings_s["cpu_s"],
           "model_evaluations": d.timings_s["model_evaluations"], "hb_sweeps": d.timings_s["hb_sweeps"],
           "hb_sweeps_per_stage": d.timings_s["hb_sweeps_per_stage"],
           "stages_s": {k: v for k, v in d.timings_s.items() if isinstance(v, float)}}
    res = ROOT / "benchmarks" / "results"
    res.mkdir(parents=True, exist_ok=True)
    (res / "bench_strong_sweeps.json").write_text(json.dumps(out, indent=2) + "\n")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
