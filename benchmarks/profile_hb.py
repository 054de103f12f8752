"""Profile of the harmonic-balance sweep (resonator.hb): where the time of one point goes.

Run: python benchmarks/profile_hb.py [--perf-map SECONDS]
Prints three tables and writes benchmarks/results/profile_hb.json:

1. stage costs: each stage kernel of ``resonator._hb`` timed in an ``@njit`` loop at a
   point of the 80 mA sweep near its resonance (µs per call, best of 5);
2. per-point composition: for the paper set (5 levels × up/down, H = 5, k_nl = 126e6) at 200 and
   2000 frequencies per sweep, how the points were solved (``HBSweep.kernel_stats`` summed over the
   10 sweeps) and the process CPU time per point of the numba kernel alone (``hb_sweep``) and of the
   whole ``sweep_packed`` call (the difference is the Python wrapper);
3. the Python wrapper per call;
4. the ``fwnav sweep --method hb ... --out`` path stage by stage (``--cli-runs N`` runs in-process
   at 200 frequencies per sweep, median and best wall time of each stage; ``0`` skips it).

``--perf-map S`` instead loops the 200-frequency set for S seconds after writing
/tmp/perf-<pid>.map with the address of every compiled numba function, so that
``perf record -F 2000 -o perf.data python benchmarks/profile_hb.py --perf-map 8`` then
``perf report -i perf.data --no-children --sort symbol`` names the JIT functions (this is how the
reference-counting cost, NRT_incref/NRT_decref, was found).
"""

from __future__ import annotations

import argparse
import importlib
import json
import math
import os
import platform
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
from numba import njit

from bench_hb import _best    # best process CPU time of N runs (same directory)

from emfield import load_device
from resonator._hb.aft_kernels import _CR, _new_work, trig_tables
from resonator._hb.newton_kernels import _eval_full, _eval_residual, _half_det_sign, _lu_apply, _lu_factor
from resonator._hb.sweep_kernels import _fresh_point, hb_sweep, new_state
from resonator._hb.waveform_kernels import _extrema
from resonator import layout
from resonator import hb
from resonator.model import Model

CURRENTS_RMS_A = np.linspace(0.010, 0.080, 5)
HARMONICS = 5
SAMPLES = 32
CALLS = 20000
RESULTS = Path(__file__).resolve().parent / "results" / "profile_hb.json"


def _paper_p():
    return Model.from_device(load_device(None), cubic_stiffness_N_per_m3=126e6).pack()


@njit(cache=True)
def _loop_residual(x, om, U, p, H, ct, st, n):
    w = _new_work(H, ct.shape[1])
    acc = 0.0
    for _ in range(n):
        _eval_residual(x, om, U, p, H, ct, st, w, w.vec[0], np.bool_(True))
        acc += w.vec[0, 1]
    return acc


@njit(cache=True)
def _loop_full(x, om, U, p, H, ct, st, n):
    w = _new_work(H, ct.shape[1])
    acc = 0.0
    for _ in range(n):
        _eval_full(x, om, U, p, H, ct, st, w, w.vec[0], np.int64(2), np.bool_(False))
        acc += w.vec[0, 1]
    return acc


@njit(cache=True)
def _copy_jacobian(w, m):
    """The Jacobian (workspace matrix 2) into matrix 4, which the LU overwrites."""
    for i in range(m):
        for j in range(m):
            w.mat[4, i, j] = w.mat[2, i, j]


@njit(cache=True)
def _loop_lu(x, om, U, p, H, ct, st, n):
    w = _new_work(H, ct.shape[1])
    _eval_full(x, om, U, p, H, ct, st, w, w.vec[0], np.int64(2), np.bool_(False))
    m = 2 * H + 1
    acc = 0.0
    for _ in range(n):
        _copy_jacobian(w, m)
        acc += _lu_factor(w.mat[4], w.piv)
    return acc


@njit(cache=True)
def _loop_solve(x, om, U, p, H, ct, st, n):
    w = _new_work(H, ct.shape[1])
    _eval_full(x, om, U, p, H, ct, st, w, w.vec[0], np.int64(2), np.bool_(False))
    m = 2 * H + 1
    _copy_jacobian(w, m)
    _lu_factor(w.mat[4], w.piv)
    acc = 0.0
    for _ in range(n):
        for i in range(m):
            w.vec[4, i] = w.vec[0, i]
        _lu_apply(w.mat[4], w.piv, w.vec[4])
        acc += w.vec[4, 1]
    return acc


@njit(cache=True)
def _loop_half(x, om, U, p, H, ct, st, n):
    w = _new_work(H, ct.shape[1])
    _eval_full(x, om, U, p, H, ct, st, w, w.vec[0], np.int64(2), np.bool_(False))
    acc = 0.0
    for _ in range(n):
        acc += _half_det_sign(H, om, p[layout.P_MASS], w)
    return acc


@njit(cache=True)
def _loop_extrema(x, om, U, p, H, ct, st, n):
    w = _new_work(H, ct.shape[1])
    acc = 0.0
    for _ in range(n):
        a, b = _extrema(x, H, ct, st, w.smp, np.int64(_CR))
        acc += a - b
    return acc


@njit(cache=True)
def _loop_fresh(x, om, U, p, H, ct, st, n):
    """A point due for a check, from a predictor 1e-4 off the solution."""
    w = _new_work(H, ct.shape[1])
    xt = x.copy()
    acc = 0.0
    for _ in range(n):
        for i in range(x.shape[0]):
            xt[i] = x[i] * 1.0001
        outcome, its = _fresh_point(xt, om, U, p, H, ct, st, hb.DEFAULT_TOL, 1e-12, w)
        acc += its + outcome
    return acc


STAGES = {
    "residual only (AFT: signals, gain, forces, projection)": _loop_residual,
    "residual + Jacobian (tangent means, Galerkin matrices)": _loop_full,
    "LU factorisation 11×11": _loop_lu,
    "solve with the kept factors": _loop_solve,
    "Hill period-doubling determinant (10×10 Galerkin + LU)": _loop_half,
    "waveform extrema (grid + Newton on z_τ = 0)": _loop_extrema,
    "fresh point (Jacobian at the predictor, Newton step, chord, Hill signs)": _loop_fresh,
}


def _stage_costs(p):
    ct, st = trig_tables(SAMPLES, 2 * HARMONICS)
    f = np.linspace(200.0, 350.0, 200)
    U = CURRENTS_RMS_A[-1] * math.sqrt(2.0)
    s = hb.sweep_packed(p, U, f, "up")
    i = int(np.argmax(s.amplitude_m))
    x = s.coefficients_m[max(i - 10, 0)].copy()
    om = 2.0 * math.pi * s.frequency_Hz[max(i - 10, 0)]
    out = {}
    for name, fn in STAGES.items():
        fn(x, om, U, p, HARMONICS, ct, st, 10)
        best = math.inf
        for _ in range(5):
            t0 = time.perf_counter()
            fn(x, om, U, p, HARMONICS, ct, st, CALLS)
            best = min(best, time.perf_counter() - t0)
        out[name] = best / CALLS * 1e6
    return out


def _composition(p, nf, repeats):
    f = np.linspace(200.0, 350.0, nf)
    dirs = ("up", "down")
    levels = [i * math.sqrt(2.0) for i in CURRENTS_RMS_A]
    sweeps = [hb.sweep_packed(p, U, f, d) for U in levels for d in dirs]
    stats = {}
    for s in sweeps:
        for k, v in s.kernel_stats.items():
            stats[k] = stats.get(k, 0) + v
    N = hb.default_samples(HARMONICS)
    ct, st = trig_tables(N, 2 * HARMONICS)
    f_up = np.sort(f)
    args = []
    for U in levels:
        opts = hb._sweep_opts(p, U, N, hb.DEFAULT_TOL)     # built once, outside the timing
        for d in dirs:
            fs = f_up if d == "up" else f_up[::-1].copy()
            args.append((U, 2.0 * np.pi * fs, opts, hb._sweep_out(fs.shape[0], HARMONICS), new_state(HARMONICS)))

    def kernel_only():
        for U, om, opts, out, state in args:
            hb_sweep(p, U, om, HARMONICS, ct, st, opts, out, state)   # the paper set needs no fallback

    def whole():
        for U in levels:
            for d in dirs:
                hb.sweep_packed(p, U, f, d)

    kernel_only()
    t_kernel = _best(kernel_only, repeats)[0]
    t_whole = _best(whole, repeats)[0]
    pts = nf * len(args)
    return {"frequencies_per_sweep": nf, "points": pts, "kernel_stats": stats,
            "kernel_us_per_point": t_kernel / pts * 1e6, "sweep_hb_us_per_point": t_whole / pts * 1e6,
            "wrapper_ms_per_call": (t_whole - t_kernel) / len(args) * 1e3}


def _cli_stages(runs, nf=200):
    """Wall time of each stage of `fwnav sweep --method hb --out` (in-process, the paper set at ``nf``
    frequencies), ms per run: {stage: (median, best)}, timed by wrapping the functions each stage calls."""
    import argparse as _argparse
    import contextlib
    import io
    import statistics
    import tempfile

    import fwnav.cli as cli
    import fwnav.commands.sweep as sweep_cmd
    import resonator.csvwriter as csv_mod
    import resonator.steady as steady

    from bench_hb import _cli

    cur = {}
    saved = []

    def wrap(owner, name, label):
        fn = getattr(owner, name)
        saved.append((owner, name, fn))

        def timed(*a, **k):
            t0 = time.perf_counter()
            try:
                return fn(*a, **k)
            finally:
                cur[label] = cur.get(label, 0.0) + time.perf_counter() - t0
        setattr(owner, name, timed)

    wrap(cli, "build_parser", "argument parser: build")
    wrap(_argparse.ArgumentParser, "parse_args", "argument parser: parse")
    wrap(sweep_cmd, "build_model", "device, model and k_em table")
    wrap(steady, "sweep", "steady.sweep")
    wrap(hb, "_sweep_levels", "hb._sweep_levels")
    wrap(importlib.import_module("resonator._hb"), "hb_sweep", "kernel (hb_sweep)")  # the package hb.py calls
    wrap(steady.SweepResult, "jumps", "jump list")
    wrap(steady.SweepResult, "to_csv", "CSV")
    wrap(csv_mod, "_table", "CSV: cells and rows")
    wrap(csv_mod, "_atomic_write_bytes", "CSV: write and rename")
    rows = []
    try:
        with tempfile.TemporaryDirectory() as td:
            out = Path(td) / "s.csv"
            for _ in range(3):
                _cli(nf, out)
            for _ in range(runs):
                cur.clear()
                t0 = time.perf_counter()
                _cli(nf, out)
                cur["whole run"] = time.perf_counter() - t0
                rows.append(dict(cur))
    finally:
        for owner, name, fn in reversed(saved):
            setattr(owner, name, fn)
    for r in rows:    # the parts between the wrapped stages
        r["steady.sweep beyond hb._sweep_levels"] = r["steady.sweep"] - r["hb._sweep_levels"]
        r["hb._sweep_levels beyond the kernel"] = r["hb._sweep_levels"] - r["kernel (hb_sweep)"]
        r["CSV: column assembly"] = r["CSV"] - r["CSV: cells and rows"] - r["CSV: write and rename"]
        r["report lines, checks, logging, rest"] = r["whole run"] - sum(
            r[k] for k in ("argument parser: build", "argument parser: parse", "device, model and k_em table",
                           "steady.sweep", "jump list", "CSV"))
    return {k: (statistics.median(r[k] for r in rows) * 1e3, min(r[k] for r in rows) * 1e3) for k in rows[0]}


def _perf_map(p, seconds):
    f = np.linspace(200.0, 350.0, 200)
    levels = [i * math.sqrt(2.0) for i in CURRENTS_RMS_A]
    for U in levels:
        hb.sweep_packed(p, U, f, "up")
    entries = []
    for sig, cres in hb_sweep.overloads.items():
        lib = cres.library
        for fn in lib._final_module.functions:
            if fn.is_declaration:
                continue
            addr = lib.get_pointer_to_function(fn.name)
            if addr:
                entries.append((addr, fn.name))
    entries.sort()
    path = Path(f"/tmp/perf-{os.getpid()}.map")
    with path.open("w") as fh:
        for k, (a, name) in enumerate(entries):
            size = entries[k + 1][0] - a if k + 1 < len(entries) else 0x1000
            fh.write(f"{a:x} {size:x} {name}\n")
    print(f"wrote {path} ({len(entries)} functions); looping {seconds:g} s")
    t0 = time.time()
    while time.time() - t0 < seconds:
        for U in levels:
            for d in ("up", "down"):
                hb.sweep_packed(p, U, f, d)
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--perf-map", type=float, default=None, metavar="SECONDS")
    ap.add_argument("--cli-runs", type=int, default=60, metavar="N",
                    help="in-process `fwnav sweep` runs timed stage by stage (0: skip)")
    args = ap.parse_args(argv)
    p = _paper_p()
    if args.perf_map is not None:
        return _perf_map(p, args.perf_map)
    stages = _stage_costs(p)
    comps = [_composition(p, nf, args.repeats) for nf in (200, 2000)]
    print(f"{'stage':74s} {'µs/call':>8s}")
    for k, v in stages.items():
        print(f"{k:74s} {v:8.3f}")
    print()
    keys = ["chord_points", "fresh_points", "newton_points", "arc_points", "jumps", "refreshes",
            "backtracks", "chord_iters"]
    print(f"{'frequencies/sweep':>18s} " + " ".join(f"{k:>13s}" for k in keys)
          + f" {'kernel µs/pt':>12s} {'sweep_hb µs/pt':>14s} {'wrapper ms/call':>15s}")
    for c in comps:
        print(f"{c['frequencies_per_sweep']:18d} " + " ".join(f"{c['kernel_stats'].get(k, 0):13d}" for k in keys)
              + f" {c['kernel_us_per_point']:12.2f} {c['sweep_hb_us_per_point']:14.2f} {c['wrapper_ms_per_call']:15.3f}")
    cli_stages = _cli_stages(args.cli_runs) if args.cli_runs > 0 else {}
    if cli_stages:
        print()
        print(f"{'fwnav sweep --method hb --out, 200 frequencies: stage':60s} {'median ms':>10s} {'best ms':>8s}")
        for k, (med, best) in cli_stages.items():
            print(f"{k:60s} {med:10.3f} {best:8.3f}")
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps({
        "date_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "machine": {"python": sys.version.split()[0], "platform": platform.platform(),
                    "cpus": os.cpu_count(), "load_average": list(os.getloadavg())},
        "stage_us_per_call": stages, "composition": comps,
        "cli_stages_ms_median_best": cli_stages}, indent=2) + "\n", encoding="utf-8")
    print(f"wrote {RESULTS}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
