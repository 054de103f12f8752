"""Benchmark of `fwnav design`: closed-form k_em vs Magpylib getB on the same turns and positions,
designs/s of the evaluator on 2 workers, and the default example's wall time.

Run: python benchmarks/bench_design.py   (prints a table, writes benchmarks/results/bench_design.json)
"""

from __future__ import annotations

import json
import math
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import emfield
from emfield._loop import winding_kem
from emfield.coupling import coupling_nodes
from emfield.field import magnet_field_rz
from emfield.geometry import cross_section_rule

POSITIONS = 22  # rest + 21 stroke positions
TURNS = (8, 50, 200)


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


def bench_kernels() -> list[dict]:
    rows = []
    s = 0.55e-3 + 100e-6 * np.linspace(-1, 1, POSITIONS)
    rule = cross_section_rule(1)
    for n in TURNS:
        d = _device(n)
        m, c = d.magnet, d.coil
        args = (m.radius_m, m.height_m, m.polarization_T, c.first_turn_radius_m, c.pitch_m, c.turns_per_layer,
                c.layers, c.wire_radius_m, rule.dx, rule.dy, rule.weight)
        winding_kem(s, *args)
        nodes = coupling_nodes(d, "per_turn", 1)
        r = np.broadcast_to(nodes.r_m[None, :], (s.size, nodes.r_m.size))
        z = nodes.z_m[None, :] - s[:, None]

        def magpy():
            return magnet_field_rz(m, r, z).br_T @ nodes.kem_weight_m

        assert np.allclose(magpy(), winding_kem(s, *args), rtol=1e-9, atol=0)
        reps = max(3, int(2000 / n))
        t_cf = _best_time(lambda: [winding_kem(s, *args) for _ in range(reps)], 3) / reps
        t_mp = _best_time(magpy, 5)
        rows.append({"turns": n, "positions": POSITIONS, "closed_form_s": t_cf, "magpylib_s": t_mp,
                     "speedup": t_mp / t_cf, "closed_form_designs_per_s_1core": 1 / t_cf,
                     "magpylib_designs_per_s_1core": 1 / t_mp})
    return rows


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
    kern = bench_kernels()
    ev = bench_evaluator()
    dflt = bench_default_example()
    print(f"{'turns':>6} {'closed form [us]':>17} {'Magpylib [us]':>14} {'speed-up':>9}   ({POSITIONS} positions, filament rule)")
    for r in kern:
        print(f"{r['turns']:6d} {r['closed_form_s'] * 1e6:17.1f} {r['magpylib_s'] * 1e6:14.1f} {r['speedup']:9.0f}x")
    print(f"evaluator: {ev['designs']} designs, turns {ev['turns_min']}-{ev['turns_max']} (mean {ev['turns_mean']:.0f}), "
          f"{ev['workers']} workers: {ev['designs_per_s']:.0f} designs/s "
          f"({ev['evaluation_s']:.2f} s; {ev['wall_incl_cluster_start_s']:.2f} s with cluster start)")
    print(f"default example (`fwnav design`, 2 workers, with re-check and figures): {dflt['wall_s']:.1f} s")
    results = Path(__file__).resolve().parent / "results"
    results.mkdir(exist_ok=True)
    (results / "bench_design.json").write_text(json.dumps(
        {"machine": platform.platform(), "python": platform.python_version(), "kernels": kern, "evaluator": ev,
         "default_example": dflt}, indent=2))
    print(f"wrote {results / 'bench_design.json'}")


if __name__ == "__main__":
    main()
