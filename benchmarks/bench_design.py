"""Benchmark of `fwnav design`: closed-form k_em vs Magpylib on the same turns and positions,
designs/s of the evaluator on 2 workers, and the default example's wall time.

Both Magpylib routes give k_em the way :mod:`emfield.coupling` does: B_r at every wire node
(filament, or the Gauss nodes of the cross-section) at every offset, then sum w_q 2 pi r_q B_r.
``getB`` is ``magpylib.getB(Cylinder, observers)`` (the source built once, outside the timing);
"functional" is ``magpylib.func.cylinder_field``, its fastest route. The closed form gets the same
winding and offsets and does two mutual inductances per pair. Single-thread figures are the
comparison (Magpylib is single-threaded); the 2-thread variant splits the offsets over two numba
threads and is reported on its own.

Run: python benchmarks/bench_design.py   (prints a table, writes benchmarks/results/bench_design.json)
"""

from __future__ import annotations

import json
import math
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import magpylib as magpy
import numpy as np
from magpylib.func import cylinder_field
from numba import njit, prange

import emfield
from emfield._elliptic_kernels import _mutual_map, agm_steps
from emfield.loop_kernels import shared_lattice, winding_kem, winding_kem_grid, winding_kem_into, winding_workspace
from emfield.coupling import coupling_nodes
from emfield.geometry import cross_section_rule

POSITIONS = 21  # the evaluator's stroke check: rest + A u, u = linspace(-1, 1, 21) (u = 0 is the rest)
TURNS = (8, 50, 200)
QUADRATURES = (1, 3)  # filament, and 3 x 6 Gauss nodes over the wire cross-section
REST_M, AMPLITUDE_M = 0.55e-3, 100e-6
REPEAT = 9  # best of: the machine is shared


def _device(turns: int) -> emfield.Device:
    return emfield.Device(magnet=emfield.Magnet(diameter_m=1.5e-3, height_m=0.5e-3, polarization_T=1.4),
                          coil=emfield.Coil(inner_radius_m=1e-3, wire_radius_m=30e-6, turns=turns,
                                            layers=2 if turns % 2 == 0 else 1))


def _best_time(fn, repeat: int) -> float:
    best = math.inf
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


@njit(parallel=True, cache=True)
def _winding_kem_threads(s, radius, height, pol, r1, pitch, n_axial, layers, a, dx, dy, w, n_threads):
    """winding_kem with the positions split over n_threads (each its own workspace)."""
    out = np.empty(s.shape[0])
    bounds = np.linspace(0, s.shape[0], n_threads + 1).astype(np.int64)
    for t in prange(n_threads):
        lo, hi = bounds[t], bounds[t + 1]
        d2buf, mbuf = winding_workspace(hi - lo, n_axial)
        part = np.empty(hi - lo)
        winding_kem_into(s[lo:hi], radius, height, pol, r1, pitch, n_axial, layers, a, dx, dy, w, part, d2buf, mbuf)
        out[lo:hi] = part
    return out


def _magpylib_routes(device, s, quadrature):
    """The two Magpylib routes to k_em at offsets s: B_r at every wire node, then sum w_q 2 pi r_q B_r."""
    m = device.magnet
    nodes = coupling_nodes(device, "per_turn", quadrature)
    source = magpy.magnet.Cylinder(dimension=(m.diameter_m, m.height_m), polarization=(0.0, 0.0, m.polarization_T))
    n_nodes = nodes.r_m.size

    def observers():
        pts = np.zeros((s.size * n_nodes, 3))
        pts[:, 0] = np.tile(nodes.r_m, s.size)  # the x-z half plane: B_r = B_x
        pts[:, 2] = (nodes.z_m[None, :] - s[:, None]).ravel()
        return pts

    def get_b():
        return magpy.getB(source, observers())[:, 0].reshape(s.size, n_nodes) @ nodes.kem_weight_m

    def functional():
        b = cylinder_field("B", observers=observers(), dimensions=(m.diameter_m, m.height_m),
                           polarizations=(0.0, 0.0, m.polarization_T), squeeze=False)
        return b.reshape(-1, 3)[:, 0].reshape(s.size, n_nodes) @ nodes.kem_weight_m

    return get_b, functional


def bench_kernels() -> list[dict]:
    """Per design (one winding, 21 stroke offsets): closed form vs both Magpylib routes."""
    rows = []
    s = REST_M + AMPLITUDE_M * np.linspace(-1.0, 1.0, POSITIONS)
    step = 2.0 * AMPLITUDE_M / (POSITIONS - 1)
    for quadrature in QUADRATURES:
        rule = cross_section_rule(quadrature)
        for n in TURNS:
            d = _device(n)
            m, c = d.magnet, d.coil
            args = (m.radius_m, m.height_m, m.polarization_T, c.first_turn_radius_m, c.pitch_m, c.turns_per_layer,
                    c.layers, c.wire_radius_m, rule.dx, rule.dy, rule.weight)
            get_b, functional = _magpylib_routes(d, s, quadrature)
            ref = get_b()
            cf = winding_kem(s, *args)
            th = _winding_kem_threads(s, *args, 2)
            grid = winding_kem_grid(s, step, *args)
            away = np.abs(ref) > 1e-3 * np.abs(ref).max()
            rel = float(np.max(np.abs(cf[away] / ref[away] - 1.0)))
            rel_grid = float(np.max(np.abs(grid[away] / ref[away] - 1.0)))
            assert rel <= 1e-9 and rel_grid <= 1e-9 and np.array_equal(cf, th)
            assert np.allclose(functional(), ref, rtol=1e-12, atol=0)
            pairs = n * POSITIONS * rule.weight.size  # filament-position pairs: one B_r point each
            reps = max(3, int(20000 / pairs) + 1)
            t_cf = _best_time(lambda: [winding_kem(s, *args) for _ in range(reps)], REPEAT) / reps
            t_th = _best_time(lambda: [_winding_kem_threads(s, *args, 2) for _ in range(reps)], REPEAT) / reps
            t_grid = _best_time(lambda: [winding_kem_grid(s, step, *args) for _ in range(reps)], REPEAT) / reps
            mp_reps = max(1, int(2000 / pairs))
            t_getb = _best_time(lambda: [get_b() for _ in range(mp_reps)], REPEAT) / mp_reps
            t_func = _best_time(lambda: [functional() for _ in range(mp_reps)], REPEAT) / mp_reps
            rows.append({
                "turns": n, "positions": POSITIONS, "quadrature": quadrature, "nodes_per_turn": int(rule.weight.size),
                "filament_positions": pairs, "max_rel_diff_vs_getB": rel, "max_rel_diff_grid_vs_getB": rel_grid,
                "shared_lattice_D_P_H": list(shared_lattice(step, c.pitch_m, m.height_m)),
                "closed_form_shared_distances_s": t_grid,
                "closed_form_shared_distances_ns_per_filament_position": t_grid / pairs * 1e9,
                "speedup_shared_distances_vs_getB": t_getb / t_grid,
                "speedup_shared_distances_vs_functional": t_func / t_grid,
                "closed_form_s": t_cf, "closed_form_2threads_s": t_th, "getB_s": t_getb, "functional_s": t_func,
                "closed_form_ns_per_filament_position": t_cf / pairs * 1e9,
                "closed_form_2threads_ns_per_filament_position": t_th / pairs * 1e9,
                "getB_ns_per_filament_position": t_getb / pairs * 1e9,
                "functional_ns_per_filament_position": t_func / pairs * 1e9,
                "speedup_vs_getB": t_getb / t_cf, "speedup_vs_functional": t_func / t_cf,
                "speedup_2threads_vs_getB": t_getb / t_th, "speedup_2threads_vs_functional": t_func / t_th,
                "closed_form_designs_per_s_1core": 1 / t_cf})
    return rows


def bench_mutual() -> dict:
    """One mutual inductance over a long contiguous array: the kernel's floor, vs Magpylib's per point."""
    a, r = 0.75e-3, 1.03e-3
    d2 = np.linspace(-4e-3, 4e-3, 8192) ** 2
    out = np.empty(d2.size)
    steps = agm_steps(abs(a - r) / (a + r))
    _mutual_map(a * r, (a + r) ** 2, (a - r) ** 2, steps, d2, out, d2.size)
    t = _best_time(lambda: [_mutual_map(a * r, (a + r) ** 2, (a - r) ** 2, steps, d2, out, d2.size)
                            for _ in range(20)], 5) / 20
    return {"circle_radii_m": [a, r], "agm_steps": int(steps), "ns_per_mutual_inductance": t / d2.size * 1e9}


def bench_evaluator(workers: int = 2) -> dict:
    """designs/s of the full evaluator (given rest offset, 21 stroke positions), turns 8..200, on Dask."""
    from fwnav.design.search import search
    from fwnav.design.space import parse_space

    data = {"fixed": {"rest_offset_m": 0.55e-3},
            "space": {"turns_per_layer": list(range(4, 101, 4)) + [2], "layers": [2],
                      "wire_radius_m": [20e-6, 30e-6, 40e-6, 50e-6], "coil_gap_m": [0.25e-3, 0.3e-3, 0.35e-3, 0.4e-3],
                      "magnet_height_m": [0.3e-3, 0.5e-3, 0.7e-3, 1e-3], "material": ["copper", "aluminium", "silver"]},
            "search": {"chunk_size": 2000}}
    space = parse_space(data)
    out = Path(tempfile.mkdtemp(prefix="bench_design_"))
    try:
        t = time.perf_counter()
        res = search(space, out, "grid", workers=workers)
        wall = time.perf_counter() - t
    finally:
        shutil.rmtree(out, ignore_errors=True)
    turns = res.designs.columns["turns"]
    return {"designs": len(res.designs), "turns_min": int(turns.min()), "turns_max": int(turns.max()),
            "turns_mean": float(turns.mean()), "workers": workers, "evaluation_s": res.elapsed_s,
            "designs_per_s": len(res.designs) / res.elapsed_s, "wall_incl_cluster_start_s": wall}


def bench_default_example() -> dict:
    out = Path(tempfile.mkdtemp(prefix="bench_design_default_"))
    code = ("import argparse, sys\nfrom fwnav.design.cli import add_parser\n"
            "if __name__ == '__main__':\n"
            "    ap = argparse.ArgumentParser(); sub = ap.add_subparsers(); add_parser(sub)\n"
            "    a = ap.parse_args(sys.argv[1:]); a.quiet = True; sys.exit(a.func(a))\n")
    script = out / "run.py"
    script.write_text(code)
    try:
        t = time.perf_counter()
        proc = subprocess.run([sys.executable, str(script), "design", "--out", str(out / "d"), "--workers", "2"],
                              capture_output=True, text=True)
        wall = time.perf_counter() - t
    finally:
        shutil.rmtree(out, ignore_errors=True)
    if proc.returncode != 0:
        raise RuntimeError(proc.stderr)
    return {"wall_s": wall, "workers": 2, "stdout": proc.stdout.strip().splitlines()}


def main() -> None:
    load = os.getloadavg()[0]
    mutual = bench_mutual()
    kern = bench_kernels()
    ev = bench_evaluator()
    dflt = bench_default_example()
    print(f"k_em per design at {POSITIONS} stroke offsets; ns per filament-position pair (one B_r point for "
          f"Magpylib, two mutual inductances for the closed form); load average {load:.1f} on {os.cpu_count()} cpus")
    print(f"{'turns':>5} {'nodes':>5} | {'getB':>6} {'func':>6} | {'closed':>6} {'vs getB':>8} {'vs func':>8} | "
          f"{'shared':>6} {'vs getB':>8} {'vs func':>8} | {'2 thr':>6} {'vs getB':>8} {'vs func':>8}")
    for r in kern:
        cols = [(r[f"closed_form{k}_ns_per_filament_position"], r[f"speedup{v}_vs_getB"], r[f"speedup{v}_vs_functional"])
                for k, v in (("", ""), ("_shared_distances", "_shared_distances"), ("_2threads", "_2threads"))]
        print(f"{r['turns']:5d} {r['nodes_per_turn']:5d} | {r['getB_ns_per_filament_position']:6.0f} "
              f"{r['functional_ns_per_filament_position']:6.0f} | "
              + " | ".join(f"{t:6.1f} {a:7.0f}x {b:7.0f}x" for t, a, b in cols))
    print("closed = single thread, general kernel; shared = single thread, repeated distances evaluated once "
          "(applies here: stroke step 10 um, pitch 60 um, magnet height 500 um share a 10 um lattice); "
          "2 thr = general kernel, offsets split over 2 threads (not a single-thread figure)")
    print(f"one mutual inductance (contiguous array, {mutual['agm_steps']} AGM steps): "
          f"{mutual['ns_per_mutual_inductance']:.2f} ns (two per pair)")
    print(f"evaluator: {ev['designs']} designs, turns {ev['turns_min']}-{ev['turns_max']} (mean {ev['turns_mean']:.0f}), "
          f"{ev['workers']} workers: {ev['designs_per_s']:.0f} designs/s "
          f"({ev['evaluation_s']:.2f} s; {ev['wall_incl_cluster_start_s']:.2f} s with cluster start)")
    print(f"default example (`fwnav design`, 2 workers, with re-check and figures): {dflt['wall_s']:.1f} s")
    results = Path(__file__).resolve().parent / "results"
    results.mkdir(exist_ok=True)
    (results / "bench_design.json").write_text(json.dumps(
        {"machine": platform.platform(), "python": platform.python_version(),
         "date_utc": time.strftime("%Y-%m-%d %H:%M", time.gmtime()), "load_average_1min": load,
         "mutual": mutual, "kernels": kern, "evaluator": ev, "default_example": dflt}, indent=2))
    print(f"wrote {results / 'bench_design.json'}")


if __name__ == "__main__":
    main()
