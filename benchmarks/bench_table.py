"""Benchmark: k_em table build for the paper coil vs raw Magpylib getB, and cache-hit load time.

Run: python benchmarks/bench_table.py [--repeats N]
Prints a table and writes benchmarks/results/bench_table.json. Goals: field points per
second of the whole table build >= 0.8x raw ``magpylib.getB`` on the same number of points in the
same run; cache-hit load < 10 ms. Timings are best-of-N wall clock (median for the cache hit).
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import sys
import tempfile
import time
from datetime import datetime, timezone
from pathlib import Path

import magpylib as magpy
import numpy as np
from magpylib.func import cylinder_field

from emfield import build_table, get_table, paper_prototype
from emfield._sheet_kernels import sheet_flux_and_dbr_dz
from emfield.coupling import coupling_nodes

POINTS = 2001
QUADRATURE = 3
Z_RANGE_M = (-3e-3, 3e-3)
GOAL_RATIO = 0.8
GOAL_HIT_S = 10e-3
RESULTS = Path(__file__).resolve().parent / "results" / "bench_table.json"


def _best(fn, repeats):
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args(argv)
    dev = paper_prototype()
    mag = dev.magnet

    # The table's own field points, for the raw baselines (same count, same geometry).
    nodes = coupling_nodes(dev, "per_turn", QUADRATURE)
    s = np.linspace(*Z_RANGE_M, POINTS)
    pts = np.zeros((s.size * nodes.r_m.size, 3))
    pts[:, 0] = np.broadcast_to(nodes.r_m[None, :], (s.size, nodes.r_m.size)).ravel()
    pts[:, 2] = (nodes.z_m[None, :] - s[:, None]).ravel()
    n_pts = pts.shape[0]
    cyl = magpy.magnet.Cylinder(polarization=(0, 0, mag.polarization_T), dimension=(mag.diameter_m, mag.height_m))

    build_table(dev, "per_turn", QUADRATURE, Z_RANGE_M, 11)  # warm-up: numba cache load, imports
    magpy.getB(cyl, pts[:100])

    t_build = _best(lambda: build_table(dev, "per_turn", QUADRATURE, Z_RANGE_M, POINTS), args.repeats)
    t_getb = _best(lambda: magpy.getB(cyl, pts), args.repeats)
    t_func = _best(lambda: cylinder_field("B", pts, (mag.diameter_m, mag.height_m), (0, 0, mag.polarization_T)),
                   args.repeats)
    r, z = np.ascontiguousarray(pts[:, 0]), np.ascontiguousarray(pts[:, 2])
    t_sheet = _best(lambda: sheet_flux_and_dbr_dz(r, z, mag.radius_m, mag.height_m, mag.polarization_T),
                    args.repeats)

    with tempfile.TemporaryDirectory() as tmp:
        get_table(dev, quadrature=QUADRATURE, z_range_m=Z_RANGE_M, points=POINTS, cache_dir=tmp)
        hits = []
        for _ in range(max(20, 4 * args.repeats)):
            t0 = time.perf_counter()
            get_table(dev, quadrature=QUADRATURE, z_range_m=Z_RANGE_M, points=POINTS, cache_dir=tmp)
            hits.append(time.perf_counter() - t0)
    t_hit = statistics.median(hits)

    rate_build = n_pts / t_build
    rate_getb = n_pts / t_getb
    ratio = rate_build / rate_getb
    rows = [
        ("table build (per_turn, q=3, 2001 z)", t_build, rate_build),
        ("raw magpylib.getB (same points)", t_getb, rate_getb),
        ("raw magpylib.func.cylinder_field", t_func, n_pts / t_func),
        ("  part: Phi + dB_r/dz (closed form, numba)", t_sheet, n_pts / t_sheet),
        ("cache hit (median)", t_hit, float("nan")),
    ]
    print(f"field points per table: {n_pts} ({POINTS} z x {nodes.r_m.size} nodes), best of {args.repeats}")
    print(f"{'case':42s} {'seconds':>10s} {'points/s':>12s}")
    for name, t, rate in rows:
        print(f"{name:42s} {t:10.4f} {rate:12.3g}")
    ok_ratio = ratio >= GOAL_RATIO
    ok_hit = t_hit < GOAL_HIT_S
    print(f"build points/s vs raw getB: {ratio:.2f}x (goal >= {GOAL_RATIO}x) {'PASS' if ok_ratio else 'FAIL'}")
    print(f"cache-hit load: {t_hit * 1e3:.2f} ms (goal < {GOAL_HIT_S * 1e3:.0f} ms) {'PASS' if ok_hit else 'FAIL'}")

    result = {
        "benchmark": "bench_table",
        "created_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "magpylib_version": magpy.__version__,
        "field_points": n_pts,
        "points": POINTS,
        "quadrature": QUADRATURE,
        "repeats": args.repeats,
        "build_s": t_build,
        "raw_getB_s": t_getb,
        "raw_cylinder_field_s": t_func,
        "flux_and_dbr_part_s": t_sheet,
        "build_points_per_s": rate_build,
        "raw_getB_points_per_s": rate_getb,
        "ratio_build_vs_getB": ratio,
        "goal_ratio": GOAL_RATIO,
        "cache_hit_s": t_hit,
        "goal_cache_hit_s": GOAL_HIT_S,
        "pass": bool(ok_ratio and ok_hit),
    }
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {RESULTS}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
