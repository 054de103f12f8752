"""Benchmark: harmonic-balance sweeps (resonator.hb) vs scipy solve_ivp on the paper sweep set.

Run: python benchmarks/bench_hb.py [--repeats N] [--scipy-points N]
Prints a table and writes benchmarks/results/bench_hb.json.

Workload (issue #3): the paper prototype (Table 2, k_nl = 126e6 N/m^3, k_em(z) from the emfield
table), 5 currents 10–80 mA rms × up/down × 200 frequencies 200–350 Hz, H = 5 harmonics.
Goals: whole set < 0.1 s with amplitude accurate to 1e-4 relative (checked against H = 15 at
tight tolerance); per point >= 3000x faster than scipy ``solve_ivp`` (DOP853, Python right-hand
side, rtol 1e-8, period by period until the cycle-to-cycle change is < 1e-5 of the amplitude — error
~5e-5, checked against HB in the run — state carried
between frequencies) measured on a subset in the same run. Also: the continuation time and how
sweep time grows with the number of points. Timings are best-of-N wall clock.
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

from emfield import load_device
from resonator import _kernels as K
from resonator import hb
from resonator.model import Model

CURRENTS_RMS_A = np.linspace(0.010, 0.080, 5)
F_HZ = np.linspace(200.0, 350.0, 200)
HARMONICS = 5
REF_HARMONICS = 15
GOAL_SET_S = 0.1
GOAL_RATIO = 3000.0
GOAL_ACCURACY = 1e-4
SCIPY_RTOL = 1e-8
SCIPY_CYCLE_TOL = 1e-5   # contraction ~0.8/period at Q = 13: distance to the orbit ~5x this
RESULTS = Path(__file__).resolve().parent / "results" / "bench_hb.json"


def _best(fn, repeats):
    times = []
    out = None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), out


def _paper_set(p):
    return [hb.sweep_hb(p, i_rms * math.sqrt(2.0), F_HZ, d, harmonics=HARMONICS)
            for i_rms in CURRENTS_RMS_A for d in ("up", "down")]


def _scipy_sweep(p, i_pk, freqs, y0):
    """Time-domain steady states along a sweep with scipy (Python RHS, DOP853), state carried
    from y0 = (z, v) at drive phase 0 (the steady state of the previous grid frequency)."""
    m = p[K.P_MASS]

    def rhs(t, y, w):
        z, v = y
        return (v, (K.gain(z, p) * i_pk * math.cos(w * t) - K.internal_force(z, v, p)) / m)

    y = np.array(y0, dtype=float)
    amps = []
    for f in freqs:
        w = 2.0 * math.pi * f
        T = 1.0 / f
        t0 = 0.0
        for _ in range(20000):
            sol = solve_ivp(rhs, (t0, t0 + T), y, method="DOP853", rtol=SCIPY_RTOL,
                            atol=1e-14, args=(w,), dense_output=True)
            yn = sol.y[:, -1]
            ts = np.linspace(t0, t0 + T, 2049)[:-1]
            zs = sol.sol(ts)[0]
            amp = 0.5 * (zs.max() - zs.min())
            change = max(abs(yn[0] - y[0]), abs(yn[1] - y[1]) / w)
            y = yn
            t0 += T
            if change < SCIPY_CYCLE_TOL * amp:
                break
        # restart the clock at phase 0 of the drive (t0 is a whole number of periods)
        amps.append(_refined_half_p2p(zs))
    return np.array(amps)


def _refined_half_p2p(zs):
    def ext(y):
        i = int(np.argmax(y))
        a, b, c = y[i - 1], y[i], y[(i + 1) % y.shape[0]]
        den = a - 2.0 * b + c
        d = 0.5 * (a - c) / den if den != 0.0 else 0.0
        return b - 0.25 * (a - c) * d
    return 0.5 * (ext(zs) + ext(-zs))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--scipy-points", type=int, default=8,
                    help="consecutive frequencies of the scipy subset (80 mA up sweep from 280 Hz)")
    args = ap.parse_args(argv)
    dev = load_device(None)
    model = Model.from_device(dev, coupling="table", cubic_stiffness_N_per_m3=126e6)
    p = model.pack()
    n_points = CURRENTS_RMS_A.size * 2 * F_HZ.size

    _paper_set(p)                                      # compile / load the numba cache
    t_set, sweeps = _best(lambda: _paper_set(p), args.repeats)
    refs = [hb.sweep_hb(p, i_rms * math.sqrt(2.0), F_HZ, d, harmonics=REF_HARMONICS, tol=1e-13)
            for i_rms in CURRENTS_RMS_A for d in ("up", "down")]
    err = max(float(np.max(np.abs(s.amplitude_m / r.amplitude_m - 1.0))) for s, r in zip(sweeps, refs))
    same_jumps = all(np.array_equal(s.jumped, r.jumped) for s, r in zip(sweeps, refs))
    jumps = sum(int(np.count_nonzero(s.jumped)) for s in sweeps)

    # scipy subset: consecutive points of the 80 mA up sweep through the resonance, started from
    # the HB steady state of the grid point before (as inside the full sweep)
    i_pk = CURRENTS_RMS_A[-1] * math.sqrt(2.0)
    hb_up = sweeps[-2]
    j0 = int(np.argmin(np.abs(F_HZ - 280.0)))
    sub = F_HZ[j0:j0 + args.scipy_points]
    x = hb_up.coefficients_m[j0 - 1]
    w_prev = 2.0 * math.pi * F_HZ[j0 - 1]
    y0 = (x[0] + x[1::2].sum(), w_prev * sum(k * x[2 * k] for k in range(1, HARMONICS + 1)))
    t_sp, amp_sp = _best(lambda: _scipy_sweep(p, i_pk, sub, y0), 1)
    err_sp = float(np.max(np.abs(hb_up.amplitude_m[j0:j0 + sub.size] / amp_sp - 1.0)))
    pp_sp = t_sp / sub.size
    pp_hb = t_set / n_points
    ratio = pp_sp / pp_hb

    t_cont, cont = _best(lambda: hb.harmonic_balance(model, i_pk, 200.0, 350.0, harmonics=HARMONICS),
                         max(1, args.repeats // 2))
    scaling = []
    for n in (50, 200, 800, 3200):
        f = np.linspace(200.0, 350.0, n)
        t_n, _ = _best(lambda: hb.sweep_hb(p, i_pk, f, "up", harmonics=HARMONICS), args.repeats)
        scaling.append({"points": n, "time_s": t_n, "us_per_point": 1e6 * t_n / n})

    rows = [
        ("paper set (5 I x up/down x 200 f), H=5", f"{t_set * 1e3:.1f} ms", f"goal < {GOAL_SET_S * 1e3:.0f} ms",
         "PASS" if t_set < GOAL_SET_S else "MISS"),
        ("  per point", f"{pp_hb * 1e6:.1f} us", "", ""),
        ("  amplitude error vs H=15", f"{err:.1e}", f"goal <= {GOAL_ACCURACY:g}",
         "PASS" if err <= GOAL_ACCURACY and same_jumps else "MISS"),
        ("  jumps in the set", f"{jumps}", "", ""),
        (f"scipy DOP853 subset ({sub.size} pts, 80 mA up)", f"{pp_sp * 1e3:.1f} ms/pt",
         f"{sub[0]:.1f}-{sub[-1]:.1f} Hz", ""),
        ("  HB vs scipy amplitude", f"{err_sp:.1e}", f"<= {GOAL_ACCURACY:g}",
         "PASS" if err_sp <= GOAL_ACCURACY else "MISS"),
        ("  per-point ratio scipy/HB", f"{ratio:.0f}x", f"goal >= {GOAL_RATIO:.0f}x",
         "PASS" if ratio >= GOAL_RATIO else "MISS"),
        ("continuation 200-350 Hz, 80 mA", f"{t_cont * 1e3:.1f} ms",
         f"{cont.frequency_Hz.size} pts, {len(cont.folds)} folds", cont.status),
    ] + [(f"sweep_hb {s['points']} points", f"{s['time_s'] * 1e3:.2f} ms", f"{s['us_per_point']:.1f} us/pt", "")
         for s in scaling]
    w = max(len(r[0]) for r in rows)
    print(f"{'case':<{w}}  {'value':>14}  {'goal / note':<24} result")
    for r in rows:
        print(f"{r[0]:<{w}}  {r[1]:>14}  {r[2]:<24} {r[3]}")

    out = {
        "benchmark": "bench_hb",
        "date_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "machine": {"python": sys.version.split()[0], "platform": platform.platform(),
                    "processor": platform.processor()},
        "model": "paper prototype, Table 2, k_nl = 126e6 N/m^3, k_em(z) table coupling",
        "harmonics": HARMONICS, "samples": sweeps[0].samples, "repeats": args.repeats,
        "paper_set": {"points": n_points, "time_s": t_set, "us_per_point": pp_hb * 1e6,
                      "goal_s": GOAL_SET_S, "amplitude_rel_error_vs_H15": err,
                      "same_jumps_as_H15": same_jumps, "jumps": jumps},
        "scipy_subset": {"points": int(sub.size), "frequencies_Hz": sub.tolist(), "time_s": t_sp,
                         "ms_per_point": pp_sp * 1e3, "rtol": SCIPY_RTOL,
                         "cycle_tol": SCIPY_CYCLE_TOL, "hb_vs_scipy_rel_error": err_sp,
                         "per_point_ratio": ratio, "goal_ratio": GOAL_RATIO},
        "continuation": {"time_s": t_cont, "points": int(cont.frequency_Hz.size),
                         "folds_Hz": [q.frequency_Hz for q in cont.folds], "status": cont.status},
        "scaling": scaling,
    }
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(out, indent=2))
    print(f"wrote {RESULTS}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
