"""Benchmark: harmonic-balance sweeps (resonator.hb) — kernel and `fwnav sweep --method hb` path —
vs scipy solve_ivp and the PyPI package `harmonicbalance`, on the paper sweep set.

Run: python benchmarks/bench_hb.py [--repeats N] [--scipy-points N] [--peer-points N]
Prints a table and writes benchmarks/results/bench_hb.json.

Workload: the paper prototype (Table 2, k_nl = 126e6 N/m^3, k_em(z) from the emfield table),
5 currents 10–80 mA rms × up/down × 200, 2000 and 6000 frequencies 200–350 Hz, H = 5.
Per set: µs per point of the kernel (``sweep_packed`` in-process) and of the CLI path
(``fwnav sweep --method hb ... --out`` run in-process: model, sweeps, powers, report lines, CSV);
amplitude error against H = 15 at tol 1e-13; per-point ratio to scipy ``solve_ivp`` (DOP853,
Python right-hand side, rtol 1e-8, period by period until the cycle-to-cycle change is < 1e-5 of
the amplitude, state carried between frequencies) measured on a subset in the same run.
Side by side: `harmonicbalance` (optional ``bench`` extra) on the constant-coupling model, warm
start from the previous point with a cold retry, against ``sweep_packed`` on the same points.
Timings are best-of-N process CPU time (the machine is shared; wall clock is also recorded); the
kernel and CLI runs of a set alternate.
Cold compile: process CPU time of the first ``sweep_packed`` call in a fresh process with an empty
numba cache (``--no-cold-compile`` skips it).
Goals: kernel <= 5 us/point, CLI path <= 1.5x kernel, >= 3000x solve_ivp on every set,
cold compile <= 20 s.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import math
import os
import platform
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

from emfield import load_device
from resonator import layout as K
from resonator import force_kernels
from resonator import hb
from resonator.model import Model

CURRENTS_RMS_A = np.linspace(0.010, 0.080, 5)
F_HZ = np.linspace(200.0, 350.0, 200)
SET_POINTS = (200, 2000, 6000)
HARMONICS = 5
REF_HARMONICS = 15
GOAL_KERNEL_US = 5.0
GOAL_CLI_FACTOR = 1.5
GOAL_RATIO = 3000.0
GOAL_ACCURACY = 1e-4
GOAL_COLD_COMPILE_S = 20.0   # per test worker on a clean clone (the README's test run compiles it twice)
SCIPY_RTOL = 1e-8
SCIPY_CYCLE_TOL = 1e-5   # contraction ~0.8/period at Q = 13: distance to the orbit ~5x this
RESULTS = Path(__file__).resolve().parent / "results" / "bench_hb.json"


def _best(fn, repeats):
    """(best process CPU time, best wall time, last result) over ``repeats`` runs, s."""
    cpu, wall = [], []
    out = None
    for _ in range(repeats):
        t0, w0 = time.process_time(), time.perf_counter()
        out = fn()
        cpu.append(time.process_time() - t0)
        wall.append(time.perf_counter() - w0)
    return min(cpu), min(wall), out


def _paper_set(p, f=F_HZ, harmonics=HARMONICS, tol=hb.DEFAULT_TOL):
    return [hb.sweep_packed(p, i_rms * math.sqrt(2.0), f, d, harmonics=harmonics, tol=tol)
            for i_rms in CURRENTS_RMS_A for d in ("up", "down")]


def _cli(nf, out_csv):
    """`fwnav sweep --method hb` on the paper set, in-process (stdout captured)."""
    from fwnav.cli import main as cli_main

    args = ["sweep", "--method", "hb", "--cubic-stiffness", "126e6", "--current-rms",
            *[f"{i:g}" for i in CURRENTS_RMS_A], "--f-start", f"{F_HZ[0]:g}", "--f-stop", f"{F_HZ[-1]:g}",
            "--points", str(nf), "--out", str(out_csv)]
    with contextlib.redirect_stdout(io.StringIO()):
        rc = cli_main(args)
    if rc != 0:
        raise RuntimeError(f"fwnav sweep exited {rc}")


def _peer(p_const, i_pk, freqs, h):
    """`harmonicbalance` warm-start loop (cold retry on failure) on the constant-coupling model:
    (amplitudes, seconds) or (None, reason) when the package is not installed or fails."""
    try:
        from harmonicbalance.fourier import Fourier
        from harmonicbalance.solvers import fouriersolve
    except ImportError as exc:
        return None, f"harmonicbalance not installed ({exc}); pip install '.[bench]'"
    m, r, k, knl, g = (p_const[K.P_MASS], p_const[K.P_DAMP], p_const[K.P_K], p_const[K.P_KNL],
                       p_const[K.P_KEM0])
    amps = []
    x0 = None
    t0 = time.process_time()
    with contextlib.redirect_stdout(io.StringIO()):       # its solver wrapper prints timings
        for f in freqs:
            w = 2.0 * math.pi * f
            drive = Fourier(0.0, np.eye(h)[0] * g * i_pk, np.zeros(h), w, h)

            def residual(X):
                return m * X.dt().dt() + r * X.dt() + k * X + knl * X ** 3 - drive

            guess = x0 if x0 is not None else Fourier(0.0, np.zeros(h), np.zeros(h), w, h)
            guess = Fourier.from_coeffs(guess.coeffs(), w)
            sol, info = fouriersolve(residual, guess)
            if not info.success:
                sol, info = fouriersolve(residual, Fourier(0.0, np.zeros(h), np.zeros(h), w, h))
            if not info.success:
                return None, f"harmonicbalance: no solution at {f:.2f} Hz ({info.message})"
            x0 = sol
            tt = np.linspace(0.0, 2.0 * math.pi / w, 4097)[:-1]
            zt = np.asarray(sol(tt), dtype=float)
            amps.append(0.5 * (zt.max() - zt.min()))
    return np.array(amps), time.process_time() - t0


def _scipy_sweep(p, i_pk, freqs, y0):
    """Time-domain steady states along a sweep with scipy (Python RHS, DOP853), state carried
    from y0 = (z, v) at drive phase 0 (the steady state of the previous grid frequency)."""
    m = p[K.P_MASS]

    def rhs(t, y, w):
        z, v = y
        return (v, (force_kernels.gain(z, p) * i_pk * math.cos(w * t) - force_kernels.internal_force(z, v, p)) / m)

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


def _scipy_subset(p, sweeps, n_sub):
    """scipy on consecutive points of the 80 mA up sweep from 280 Hz (through the resonance),
    started from the HB steady state of the grid point before: (seconds per point, rel. error)."""
    i_pk = CURRENTS_RMS_A[-1] * math.sqrt(2.0)
    hb_up = sweeps[-2]
    j0 = int(np.argmin(np.abs(F_HZ - 280.0)))
    sub = F_HZ[j0:j0 + n_sub]
    x = hb_up.coefficients_m[j0 - 1]
    w_prev = 2.0 * math.pi * F_HZ[j0 - 1]
    y0 = (x[0] + x[1::2].sum(), w_prev * sum(k * x[2 * k] for k in range(1, HARMONICS + 1)))
    t_sp, _, amp_sp = _best(lambda: _scipy_sweep(p, i_pk, sub, y0), 1)
    err_sp = float(np.max(np.abs(hb_up.amplitude_m[j0:j0 + sub.size] / amp_sp - 1.0)))
    return sub, t_sp / sub.size, err_sp


_COLD_SNIPPET = """
import math, sys, time
import numpy as np
from resonator.model import Model
from emfield import load_device
p = Model.from_device(load_device(None), coupling=sys.argv[1], cubic_stiffness_N_per_m3=126e6).pack()
f = np.linspace(200.0, 350.0, 20)
t0 = time.process_time()
hb.sweep_packed(p, 0.08 * math.sqrt(2.0), f, "both")
print(time.process_time() - t0)
"""


def _cold_compile_s(coupling):
    """Process CPU time of the first ``sweep_packed`` call in a fresh process with an empty numba
    cache (what a clean clone or CI pays in each test worker), s."""
    import subprocess
    import tempfile

    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        out = subprocess.run([sys.executable, "-c", _COLD_SNIPPET, coupling], env=env, check=True,
                             capture_output=True, text=True)
    return float(out.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--scipy-points", type=int, default=8,
                    help="consecutive frequencies of the scipy subset (80 mA up sweep from 280 Hz)")
    ap.add_argument("--peer-points", type=int, default=20,
                    help="frequencies of the harmonicbalance side-by-side (80 mA up, 280-300 Hz)")
    ap.add_argument("--no-cold-compile", action="store_true",
                    help="skip the cold numba compile measurement (a fresh process, ~40 s)")
    args = ap.parse_args(argv)
    load_start = os.getloadavg()[0]
    cold = None if args.no_cold_compile else _cold_compile_s("table")
    dev = load_device(None)
    model = Model.from_device(dev, coupling="table", cubic_stiffness_N_per_m3=126e6)
    p = model.pack()
    p_const = Model.from_device(dev, coupling="constant", cubic_stiffness_N_per_m3=126e6).pack()
    tmp_csv = RESULTS.parent / "_bench_hb_cli.csv"

    _paper_set(p)                                      # compile / load the numba cache
    _cli(F_HZ.size, tmp_csv)
    sets = []
    sweeps200 = None
    for nf in SET_POINTS:
        f = np.linspace(F_HZ[0], F_HZ[-1], nf)
        n_points = CURRENTS_RMS_A.size * 2 * nf
        # best of more runs for the short sets (the 200-frequency set runs ~10 ms: one interruption
        # of the shared machine is a large part of it); --repeats for the long one (~0.3 s a pair)
        reps = min(8 * args.repeats, args.repeats * max(1, 2000 // nf)) if nf <= 2000 else args.repeats
        # kernel and CLI runs alternate, so a change of the machine's load reaches both
        t_k = w_k = t_c = w_c = math.inf
        for _ in range(reps):
            tk, wk, sweeps = _best(lambda: _paper_set(p, f), 1)
            tc, wc, _ = _best(lambda: _cli(nf, tmp_csv), 1)
            t_k, w_k, t_c, w_c = min(t_k, tk), min(w_k, wk), min(t_c, tc), min(w_c, wc)
        refs = _paper_set(p, f, REF_HARMONICS, 1e-13)
        err = max(float(np.max(np.abs(s.amplitude_m / r.amplitude_m - 1.0))) for s, r in zip(sweeps, refs))
        same_jumps = all(np.array_equal(s.jumped, r.jumped) for s, r in zip(sweeps, refs))
        stats = {}
        for sw in sweeps:
            for key, v in sw.kernel_stats.items():
                stats[key] = stats.get(key, 0) + v
        trunc = max(float(np.max(sw.truncation_rel)) for sw in sweeps)
        sets.append({"frequencies": nf, "points": n_points,
                     "kernel_s": t_k, "kernel_us_per_point": 1e6 * t_k / n_points, "kernel_wall_s": w_k,
                     "cli_s": t_c, "cli_us_per_point": 1e6 * t_c / n_points, "cli_wall_s": w_c,
                     "cli_over_kernel": t_c / t_k, "amplitude_rel_error_vs_H15": err,
                     "same_jumps_as_H15": same_jumps,
                     "jumps": sum(int(np.count_nonzero(sw.jumped)) for sw in sweeps),
                     "truncation_rel_estimate_max": trunc, "kernel_stats": stats})
        if nf == F_HZ.size:
            sweeps200 = sweeps
    tmp_csv.unlink(missing_ok=True)

    sub, sp_s_per_pt, err_sp = _scipy_subset(p, sweeps200, args.scipy_points)
    for st in sets:
        st["ratio_scipy_kernel"] = sp_s_per_pt / (st["kernel_s"] / st["points"])
        st["ratio_scipy_cli"] = sp_s_per_pt / (st["cli_s"] / st["points"])

    # side by side with harmonicbalance (constant coupling: its residual is written in numpy)
    i_pk = CURRENTS_RMS_A[-1] * math.sqrt(2.0)
    fp = np.linspace(280.0, 300.0, args.peer_points)
    ours_t, _, ours = _best(lambda: hb.sweep_packed(p_const, i_pk, fp, "up", harmonics=HARMONICS), args.repeats)
    ref = hb.sweep_packed(p_const, i_pk, fp, "up", harmonics=REF_HARMONICS, tol=1e-13)
    peer_amp, peer_t = _peer(p_const, i_pk, fp, HARMONICS)
    peer = {"points": int(fp.size), "frequencies_Hz": [float(fp[0]), float(fp[-1])],
            "ours_us_per_point": 1e6 * ours_t / fp.size,
            "ours_rel_error_vs_H15": float(np.max(np.abs(ours.amplitude_m / ref.amplitude_m - 1.0)))}
    if peer_amp is None:
        peer.update({"available": False, "reason": peer_t})
    else:
        peer.update({"available": True, "peer_ms_per_point": 1e3 * peer_t / fp.size,
                     "peer_rel_error_vs_H15": float(np.max(np.abs(peer_amp / ref.amplitude_m - 1.0))),
                     "ratio_peer_ours": (peer_t / fp.size) / (ours_t / fp.size)})

    t_cont, _, cont = _best(lambda: hb.harmonic_balance(model, i_pk, 200.0, 350.0, harmonics=HARMONICS),
                            max(1, args.repeats // 2))

    def verdict(ok):
        return "PASS" if ok else "MISS"

    rows = []
    for st in sets:
        nf = st["frequencies"]
        rows += [
            (f"paper set 5 I x up/down x {nf} f: kernel", f"{st['kernel_us_per_point']:.2f} us/pt",
             f"goal <= {GOAL_KERNEL_US:g} us", verdict(st["kernel_us_per_point"] <= GOAL_KERNEL_US)),
            ("  CLI path (fwnav sweep --method hb --out)", f"{st['cli_us_per_point']:.2f} us/pt",
             f"{st['cli_over_kernel']:.2f}x kernel, goal <= {GOAL_CLI_FACTOR:g}x",
             verdict(st["cli_over_kernel"] <= GOAL_CLI_FACTOR)),
            ("  ratio scipy/kernel, scipy/CLI", f"{st['ratio_scipy_kernel']:.0f}x / {st['ratio_scipy_cli']:.0f}x",
             f"goal >= {GOAL_RATIO:.0f}x", verdict(min(st["ratio_scipy_kernel"], st["ratio_scipy_cli"]) >= GOAL_RATIO)),
            ("  amplitude error vs H=15, same jumps", f"{st['amplitude_rel_error_vs_H15']:.1e}",
             f"{st['jumps']} jumps, goal <= {GOAL_ACCURACY:g}",
             verdict(st["amplitude_rel_error_vs_H15"] <= GOAL_ACCURACY and st["same_jumps_as_H15"])),
        ]
    rows += [
        (f"scipy DOP853 subset ({sub.size} pts, 80 mA up)", f"{sp_s_per_pt * 1e3:.1f} ms/pt",
         f"{sub[0]:.1f}-{sub[-1]:.1f} Hz", ""),
        ("  HB vs scipy amplitude", f"{err_sp:.1e}", f"<= {GOAL_ACCURACY:g}", verdict(err_sp <= GOAL_ACCURACY)),
        (f"sweep_hb, constant coupling, {fp.size} pts 280-300 Hz", f"{peer['ours_us_per_point']:.1f} us/pt",
         f"err vs H=15 {peer['ours_rel_error_vs_H15']:.1e}", ""),
    ]
    if peer["available"]:
        rows.append(("  harmonicbalance 0.2 (warm start, cold retry)", f"{peer['peer_ms_per_point']:.2f} ms/pt",
                     f"err {peer['peer_rel_error_vs_H15']:.1e}, {peer['ratio_peer_ours']:.0f}x slower", ""))
    else:
        rows.append(("  harmonicbalance", "not run", peer["reason"], ""))
    rows.append(("continuation 200-350 Hz, 80 mA", f"{t_cont * 1e3:.1f} ms",
                 f"{cont.frequency_Hz.size} pts, {len(cont.folds)} folds", cont.status))
    if cold is not None:
        rows.append(("cold compile: first sweep_hb, empty numba cache", f"{cold:.1f} s CPU",
                     f"goal <= {GOAL_COLD_COMPILE_S:g} s", verdict(cold <= GOAL_COLD_COMPILE_S)))
    w = max(len(r[0]) for r in rows)
    print(f"{'case':<{w}}  {'value':>18}  {'goal / note':<34} result")
    for r in rows:
        print(f"{r[0]:<{w}}  {r[1]:>18}  {r[2]:<34} {r[3]}")

    out = {
        "benchmark": "bench_hb",
        "date_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "machine": {"python": sys.version.split()[0], "platform": platform.platform(),
                    "processor": platform.processor()},
        "timing": "best-of-N process CPU time (wall clock in *_wall_s)",
        "model": "paper prototype, Table 2, k_nl = 126e6 N/m^3, k_em(z) table coupling",
        "harmonics": HARMONICS, "samples": sweeps200[0].samples, "repeats": args.repeats,
        "goals": {"kernel_us_per_point": GOAL_KERNEL_US, "cli_over_kernel": GOAL_CLI_FACTOR,
                  "ratio_scipy": GOAL_RATIO, "accuracy": GOAL_ACCURACY,
                  "cold_compile_s": GOAL_COLD_COMPILE_S},
        "sets": sets,
        "scipy_subset": {"points": int(sub.size), "frequencies_Hz": sub.tolist(), "s_per_point": sp_s_per_pt,
                         "rtol": SCIPY_RTOL, "cycle_tol": SCIPY_CYCLE_TOL, "hb_vs_scipy_rel_error": err_sp},
        "harmonicbalance": peer,
        "cold_compile_s": cold,
        "load_average_1min": {"start": load_start, "end": os.getloadavg()[0], "cpus": os.cpu_count()},
        "continuation": {"time_s": t_cont, "points": int(cont.frequency_Hz.size),
                         "folds_Hz": [q.frequency_Hz for q in cont.folds], "status": cont.status},
    }
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(out, indent=2))
    print(f"wrote {RESULTS}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
