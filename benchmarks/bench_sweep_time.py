#!/usr/bin/env python
"""Benchmark: the time-domain steady-state sweep engine (resonator.steady) on the paper sweep set.

Workload: the paper prototype (Table 2, k_nl = 126e6 N/m^3, k_em(rest + z) from the emfield
table), 5 currents 10–80 mA rms × up/down × 200 frequencies 200–350 Hz, amplitude accurate to 1e-4
relative (checked in the same run against a fine reference: 512 RK4 steps/period, tol 1e-10; and for
the linear constant-coupling model against the closed form).

Measured in one run: wall time of the sweep set with numba prange on all cores, on one thread, and with a
2-process pool (which parallel strategy wins); scipy solve_ivp (DOP853, plain-Python right-hand side,
same carried-state / cycle-to-cycle convergence, rtol chosen for 1e-4) on a subset, per-point ratio;
RK4 kernel steps per second; time versus number of frequency points. Goals: < 1 s, ratio >= 300x.

Run:  python benchmarks/bench_sweep_time.py
Writes benchmarks/results/bench_sweep_time.json.
"""

from __future__ import annotations

import json
import math
import multiprocessing
import os
import platform
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results" / "bench_sweep_time.json"

CURRENTS_RMS_A = np.linspace(0.010, 0.080, 5)
FREQ_HZ = np.linspace(200.0, 350.0, 200)
GOAL_S = 1.0
GOAL_RATIO = 300.0
ACCURACY_GOAL = 1e-4
REPEATS = 3
SCIPY_POINTS = 6           # consecutive frequencies of the 80 mA up sweep, state carried
SCIPY_RTOL = 1e-9          # DOP853 rtol that meets the 1e-4 amplitude goal
SCIPY_CYCLE_TOL = 1e-5     # same convergence tolerance as the engine default
SCALING_POINTS = (25, 50, 100, 200, 400)


def _model(coupling="table", cubic=126e6):
    from emfield import get_table, load_device
    from resonator.model import Model

    dev = load_device(None)
    return Model.from_device(dev, table=get_table(dev), coupling=coupling, cubic_stiffness_N_per_m3=cubic)


def _best_time(fn, repeats=REPEATS):
    best = math.inf
    out = None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def _pool_worker(args):
    """One process: the serial kernel on a subset of the levels (numba cache shared on disk)."""
    levels, parallel = args
    from resonator.steady import sweep

    model = _model()
    t0 = time.perf_counter()
    r = sweep(model, FREQ_HZ, levels, "both", parallel=parallel)
    return time.perf_counter() - t0, r.amplitude_m


def _scipy_points(model, n_points):
    """solve_ivp DOP853 with a Python RHS: carried state, cycle-to-cycle convergence as the engine."""
    from emfield.interp_kernels import kem_interp

    p = model.pack()
    n = int(p[13])
    z0t, dzt = p[14], p[15]
    kem, dkem = p[16:16 + n].copy(), p[16 + n:16 + 2 * n].copy()
    m, r, k, knl, s0 = model.mass_kg, model.damping_N_s_per_m, model.stiffness_N_per_m, model.cubic_stiffness_N_per_m3, model.rest_offset_m
    amp = math.sqrt(2) * CURRENTS_RMS_A[-1]
    wn = math.sqrt(k / m)
    y = np.zeros(2)
    amps = []
    evals = 0
    t0 = time.perf_counter()
    for f in FREQ_HZ[:n_points]:
        w = 2 * math.pi * f
        period = 1.0 / f

        def rhs(t, s):
            g = kem_interp(s0 + s[0], z0t, dzt, kem, dkem)
            return [s[1], (g * amp * math.sin(w * t) - k * s[0] - knl * s[0] ** 3 - r * s[1]) / m]

        e_prev, r_prev = math.inf, 1.0
        for cyc in range(5000):
            sol = solve_ivp(rhs, (0.0, period), y, method="DOP853", rtol=SCIPY_RTOL, atol=[1e-14, 1e-11],
                            dense_output=True)
            evals += sol.nfev
            y1 = sol.y[:, -1]
            ts = np.linspace(0, period, 257)
            zz = sol.sol(ts)[0]
            a = 0.5 * (zz.max() - zz.min())
            e = math.hypot(wn * (y1[0] - y[0]), y1[1] - y[1]) / (wn * a)
            rr = max(e / e_prev if e_prev > 0 else 0.0, r_prev)
            est = e * rr / (1 - rr) if rr < 1 else math.inf
            y = y1
            if cyc >= 2 and e <= SCIPY_CYCLE_TOL and est <= SCIPY_CYCLE_TOL:
                break
            e_prev, r_prev = e, e / e_prev if e_prev > 0 else 0.0
        amps.append(a)
    return time.perf_counter() - t0, np.array(amps), evals


def main() -> int:
    import numba

    from resonator.model import Model
    from resonator.steady import sweep

    model = _model()
    t0 = time.perf_counter()
    sweep(model, FREQ_HZ[:3], CURRENTS_RMS_A[:2], "both")            # numba cache load / compile
    sweep(model, FREQ_HZ[:3], CURRENTS_RMS_A[:2], "both", parallel=False)
    warmup = time.perf_counter() - t0

    n_threads = numba.get_num_threads()
    t_par, res = _best_time(lambda: sweep(model, FREQ_HZ, CURRENTS_RMS_A, "both", parallel=True))
    t_ser, res_ser = _best_time(lambda: sweep(model, FREQ_HZ, CURRENTS_RMS_A, "both", parallel=False))
    assert np.array_equal(res.amplitude_m, res_ser.amplitude_m)
    points = res.amplitude_m.size
    steps = int(res.cycles.sum()) * 64
    # plain time marching (no secant extrapolation of the transients), same tolerance
    t_plain, res_plain = _best_time(lambda: sweep(model, FREQ_HZ, CURRENTS_RMS_A, "both", accelerate=False,
                                                  parallel=False), repeats=1)
    steps_plain = int(res_plain.cycles.sum()) * 64

    # process pool: two workers, each the serial kernel on half of the levels (spawn cost included)
    halves = [(CURRENTS_RMS_A[:3].tolist(), False), (CURRENTS_RMS_A[3:].tolist(), False)]
    t0 = time.perf_counter()
    # spawn: forking a process whose numba thread pool is running is not safe
    with ProcessPoolExecutor(max_workers=2, mp_context=multiprocessing.get_context("spawn")) as ex:
        pool_out = list(ex.map(_pool_worker, halves))
    t_pool_total = time.perf_counter() - t0
    t_pool_compute = max(o[0] for o in pool_out)

    # accuracy: against a fine reference (same branch where both agree on it)
    t0 = time.perf_counter()
    fine = sweep(model, FREQ_HZ, CURRENTS_RMS_A, "both", steps_per_period=512, tol=1e-10)
    t_fine = time.perf_counter() - t0
    rel = np.abs(res.amplitude_m / fine.amplitude_m - 1.0)
    same_branch = rel < 0.05  # a point next to a fold may sit on the other branch of the reference
    acc_tab = float(rel[same_branch].max())
    lin = _model(coupling="constant", cubic=0.0)
    r_lin = sweep(lin, FREQ_HZ, CURRENTS_RMS_A, "both")
    w = 2 * np.pi * FREQ_HZ
    closed = (abs(lin.kem_rest_N_per_A) * math.sqrt(2) * CURRENTS_RMS_A[:, None]
              / np.hypot(lin.stiffness_N_per_m - lin.mass_kg * w ** 2, lin.damping_N_s_per_m * w))
    acc_lin = float(np.max(np.abs(r_lin.amplitude_m / closed[:, None, :] - 1.0)))

    # scipy baseline on a subset (carried state along the 80 mA up sweep)
    t_sp, amps_sp, nfev = _scipy_points(model, SCIPY_POINTS)
    ours_sub = res.amplitude_m[-1, 0, :SCIPY_POINTS]
    ref_sub = fine.amplitude_m[-1, 0, :SCIPY_POINTS]
    sp_err = float(np.max(np.abs(amps_sp / ref_sub - 1)))
    t_sub, _ = _best_time(lambda: sweep(model, FREQ_HZ[:SCIPY_POINTS], [CURRENTS_RMS_A[-1]], "up", parallel=False))
    per_point_ours = t_ser / points
    per_point_scipy = t_sp / SCIPY_POINTS
    ratio = per_point_scipy / per_point_ours

    # scaling with the number of frequency points
    scaling = []
    for npts in SCALING_POINTS:
        f = np.linspace(200.0, 350.0, npts)
        tt, rr = _best_time(lambda: sweep(model, f, CURRENTS_RMS_A, "both"), repeats=2)
        scaling.append({"frequencies": npts, "points": int(rr.amplitude_m.size), "seconds": tt,
                        "periods_per_point": float(rr.cycles.mean())})

    out = {
        "workload": "paper prototype, k_em(z) table, k_nl=126e6; 5 currents x up/down x 200 f (200-350 Hz)",
        "machine": {"cpus": os.cpu_count(), "numba_threads": n_threads, "python": platform.python_version(),
                    "numba": numba.__version__},
        "warmup_s": warmup,
        "points": points,
        "wall_parallel_s": t_par,
        "wall_serial_s": t_ser,
        "parallel_speedup": t_ser / t_par,
        "process_pool_total_s": t_pool_total,
        "process_pool_compute_s": t_pool_compute,
        "goal_s": GOAL_S,
        "periods_per_point_mean": float(res.cycles.mean()),
        "periods_per_point_max": int(res.cycles.max()),
        "wall_parallel_no_extrapolation_s": t_plain,
        "periods_per_point_no_extrapolation": float(res_plain.cycles.mean()),
        "rk4_steps_per_s_single_thread_no_extrapolation": steps_plain / t_plain,
        "per_point_ratio_no_extrapolation": (t_sp / SCIPY_POINTS) / (t_plain / points),
        "rk4_steps": steps,
        "rk4_steps_per_s_single_thread": steps / t_ser,
        "accuracy_vs_fine_reference": acc_tab,
        "points_on_other_branch_than_reference": int(np.count_nonzero(~same_branch)),
        "accuracy_linear_vs_closed_form": acc_lin,
        "accuracy_goal": ACCURACY_GOAL,
        "fine_reference_s": t_fine,
        "scipy_points": SCIPY_POINTS,
        "scipy_s": t_sp,
        "scipy_rhs_evaluations": int(nfev),
        "scipy_accuracy_vs_fine_reference": sp_err,
        "ours_subset_s": t_sub,
        "per_point_ours_s": per_point_ours,
        "per_point_scipy_s": per_point_scipy,
        "per_point_ratio": ratio,
        "goal_ratio": GOAL_RATIO,
        "scaling": scaling,
    }
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(out, indent=2))

    rows = [
        ("sweep set, prange (%d threads)" % n_threads, f"{t_par:.3f} s", f"goal < {GOAL_S} s"),
        ("sweep set, one thread", f"{t_ser:.3f} s", f"speed-up {t_ser / t_par:.2f}x"),
        ("sweep set, 2-process pool", f"{t_pool_total:.3f} s", f"compute {t_pool_compute:.3f} s + spawn"),
        ("sweep set, no extrapolation (1 thread)", f"{t_plain:.3f} s",
         f"{res_plain.cycles.mean():.1f} periods/pt, {steps_plain / t_plain:.3g} steps/s"),
        ("periods per point (mean / max)", f"{res.cycles.mean():.1f} / {res.cycles.max()}", "cycle-to-cycle tol 1e-5"),
        ("RK4 steps per second (1 thread)", f"{steps / t_ser:.3g}", "64 steps/period"),
        ("max rel. amplitude error vs fine ref.", f"{acc_tab:.2e}", f"goal {ACCURACY_GOAL:g}"),
        ("max rel. error, linear vs closed form", f"{acc_lin:.2e}", ""),
        ("scipy DOP853 per point", f"{per_point_scipy * 1e3:.1f} ms", f"{SCIPY_POINTS} points, err {sp_err:.1e}"),
        ("ours per point (1 thread)", f"{per_point_ours * 1e6:.1f} us", ""),
        ("per-point ratio scipy / ours", f"{ratio:.0f}x", f"goal >= {GOAL_RATIO:.0f}x"),
        ("same, ours without extrapolation", f"{(t_sp / SCIPY_POINTS) / (t_plain / points):.0f}x",
         "kernel speed alone (same algorithm as scipy run)"),
    ] + [(f"scaling: {s['points']} points", f"{s['seconds']:.3f} s", f"{s['periods_per_point']:.1f} periods/pt")
         for s in scaling]
    width = max(len(r[0]) for r in rows)
    print(f"{'measure':<{width}}  {'value':>14}  note")
    for name, val, note in rows:
        print(f"{name:<{width}}  {val:>14}  {note}")
    print(f"wrote {RESULTS}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
