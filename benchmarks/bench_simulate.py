#!/usr/bin/env python
"""Benchmark: transient simulation (resonator.simulate, RK4 with the step from the fastest time scale)
and the power ledger (resonator.power), against scipy solve_ivp in the same run.

Workload (paper prototype, Table 2, constant coupling k_em = -4.19 mN/A so the scipy right-hand side
is the same model written independently):
* simulate 0.5 s at 268 Hz, 60 mA rms (the paper's operating point);
* simulate 10 ms at 268 Hz, 20 mA rms with k_nl = 1e20 N/m^3 (the spring ~3000x stiffer at the
  amplitude reached: the step must follow the tangent stiffness);
* the power ledger at 1 Hz (drive period 267 natural periods) and at the resonance.
Accuracy: max |z - z_ref| / max |z_ref| against DOP853 at rtol 1e-10; the 1 Hz ledger against the
closed-form linear amplitude. Time: best of 3 against one scipy run (the ratio is the speed).
Goals: every error <= 1e-3 (ledger 1e-4), every ratio >= 10x.

Run:  python benchmarks/bench_simulate.py
Writes benchmarks/results/bench_simulate.json.
"""

from __future__ import annotations

import json
import math
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from resonator.drive import CurrentSine  # noqa: E402
from resonator.model import Model  # noqa: E402
from resonator.power import power_ledger  # noqa: E402
from resonator.simulate import simulate  # noqa: E402

RESULTS = ROOT / "benchmarks" / "results" / "bench_simulate.json"
MECH = dict(mass_kg=6.78e-6, stiffness_N_per_m=19.1, damping_N_s_per_m=0.00085, coupling="constant",
            kem_rest_N_per_A=-0.0042, resistance_ohm=0.075)
REF_RTOL = 1e-10


def _best(fn, repeats: int = 3):
    fn()  # compile / load the numba cache outside the timing
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), out


def _reference(model: Model, i_rms: float, f: float, t_eval: np.ndarray):
    force = model.kem_rest_N_per_A * math.sqrt(2.0) * i_rms
    w = 2.0 * math.pi * f
    m, c, k, knl = model.mass_kg, model.damping_N_s_per_m, model.stiffness_N_per_m, model.cubic_stiffness_N_per_m3

    def rhs(t, y):
        return [y[1], (force * math.sin(w * t) - c * y[1] - k * y[0] - knl * y[0] ** 3) / m]

    t0 = time.perf_counter()
    sol = solve_ivp(rhs, (0.0, float(t_eval[-1])), [0.0, 0.0], method="DOP853", rtol=REF_RTOL, atol=1e-22,
                    t_eval=t_eval)
    return time.perf_counter() - t0, sol.y[0]


def main() -> int:
    rows = []
    for name, extra, i_rms, f, duration in (("simulate 0.5 s at 268 Hz, 60 mA", {}, 0.06, 268.0, 0.5),
                                            ("simulate 10 ms, k_nl = 1e20", {"cubic_stiffness_N_per_m3": 1e20},
                                             0.02, 268.0, 0.01)):
        model = Model(**MECH, **extra)
        ours_s, res = _best(lambda: simulate(model, CurrentSine(i_rms, f), duration))
        ref_s, ref = _reference(model, i_rms, f, res.time_s)
        err = float(np.max(np.abs(res.displacement_m - ref)) / np.max(np.abs(ref)))
        rows.append({"case": name, "ours_s": ours_s, "scipy_s": ref_s, "ratio": ref_s / ours_s,
                     "rel_error": err, "steps": int(res.steps), "goal_error": 1e-3})
    model = Model(**MECH)
    for name, f in (("ledger at 1 Hz", 1.0), ("ledger at resonance", model.natural_frequency_Hz)):
        ours_s, led = _best(lambda: power_ledger(model, 0.02, f))
        w = 2.0 * math.pi * f
        exact = abs(MECH["kem_rest_N_per_A"]) * math.sqrt(2.0) * 0.02 / math.hypot(
            MECH["stiffness_N_per_m"] - MECH["mass_kg"] * w ** 2, MECH["damping_N_s_per_m"] * w)
        rows.append({"case": name, "ours_s": ours_s, "scipy_s": None, "ratio": None,
                     "rel_error": abs(led.amplitude_m / exact - 1.0), "steps": led.time_s.size - 1,
                     "goal_error": 1e-4})
    print(f"{'case':<36}{'ours':>10}{'scipy':>10}{'ratio':>9}{'rel. error':>12}{'steps':>10}")
    for r in rows:
        scipy_txt = "-" if r["scipy_s"] is None else f"{r['scipy_s']:.3f} s"
        ratio_txt = "-" if r["ratio"] is None else f"{r['ratio']:.0f}x"
        print(f"{r['case']:<36}{r['ours_s'] * 1e3:8.2f} ms{scipy_txt:>10}{ratio_txt:>9}{r['rel_error']:12.2e}"
              f"{r['steps']:10d}")
    ok = all(r["rel_error"] <= r["goal_error"] for r in rows) and all(
        r["ratio"] is None or r["ratio"] >= 10.0 for r in rows)
    out = {"rows": rows, "goals_met": ok,
           "machine": {"cpus": os.cpu_count(), "python": platform.python_version(),
                       "load_average": os.getloadavg()[0]}}
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(out, indent=2))
    print(f"goals met: {ok}\nwrote {RESULTS}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
