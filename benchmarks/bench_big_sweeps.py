#!/usr/bin/env python
"""Benchmark: a 1.2M-row sweep file read and diagnosed (`fwnav diagnose`), time and memory.

Workload: the synthetic generator (resonator.diagnosis.synthetic.make_case, seed 9, hidden
hardening cubic spring, 3 levels x up/down x 200 000 frequencies, 2.7 % noise) written into a
temporary folder (never into the repository). Measured in one run:

* reading: the vectorised reader (read_measured_set) against the exact cell-by-cell path of the
  same module on the same file (the baseline of this run; it was the only path before);
* the whole CLI diagnosis under /usr/bin/time -v: wall time, CPU time, peak resident memory;
* the identified ratios (k_nl/k, k/m, R/m: what sweeps without a device identify) against the
  truth, in their standard uncertainties.

Goals: 1.2M rows diagnosed in < 60 s using < 1 GB. The machine is shared: the load average
before and after is printed with the table.

Run:  python benchmarks/bench_big_sweeps.py [--points N]
Writes benchmarks/results/bench_big_sweeps.json.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import platform
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results" / "bench_big_sweeps.json"
SEED = 9
GOAL_S = 60.0
GOAL_BYTES = 2 ** 30


def _read_exact(path: Path):
    from resonator.diagnosis.measured import reader as M

    lines = M._read_lines(path)
    header, at, _ = M._read_header(path, lines)
    return M._parse_table(str(path), header, M._data_rows(str(path), lines, at))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=200_000, help="frequencies per sweep (default: %(default)s)")
    args = ap.parse_args(argv)
    logging.disable(logging.WARNING)
    from resonator.diagnosis.measured import read_measured_set
    from resonator.diagnosis.synthetic import make_case

    load_before = os.getloadavg()
    with tempfile.TemporaryDirectory(prefix="fwnav-bench-big-") as tmp:
        t0 = time.perf_counter()
        case = make_case(SEED, ("cubic_stiffness:hardening",), tmp, n_levels=3, points=args.points,
                         layout="one_file", with_device=False)
        gen_s = time.perf_counter() - t0
        path = case.files[0]
        rows = sum(1 for _ in open(path)) - 2
        t0 = time.perf_counter()
        data = read_measured_set([path])
        fast_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        _read_exact(path)
        exact_s = time.perf_counter() - t0
        bins = [s.frequency_Hz.size for s in data.sweeps]
        out_json = Path(tmp) / "d.json"
        fwnav = shutil.which("fwnav") or str(Path(sys.executable).parent / "fwnav")
        timer = ["/usr/bin/time", "-v"] if Path("/usr/bin/time").exists() else []
        t0 = time.perf_counter()
        proc = subprocess.run([*timer, fwnav, "diagnose", str(path), "--json", str(out_json)], capture_output=True,
                              text=True)
        wall_s = time.perf_counter() - t0
        if proc.returncode != 0:
            print(proc.stderr[-2000:], file=sys.stderr)
            return 1

        def field(name):
            m = re.search(rf"{name}: ([0-9.:]+)", proc.stderr)
            return m.group(1) if m else None

        rss = field(r"Maximum resident set size \(kbytes\)")
        user, system = field(r"User time \(seconds\)"), field(r"System time \(seconds\)")
        doc = json.loads(out_json.read_text())
        truth = case.truth_model
        sel = next(c for c in doc["candidates"] if c["effects"] == ["cubic_stiffness"])["params"]
        mass = 6.78e-6   # the nominal mass of a diagnosis without a device (k, R scale with it)
        checks = {
            "k_nl/k": (sel["cubic_over_linear_stiffness_per_m2"]["value"],
                       sel["cubic_over_linear_stiffness_per_m2"]["uncertainty"],
                       truth.cubic_stiffness_N_per_m3 / truth.stiffness_N_per_m),
            "k/m": (sel["stiffness_N_per_m"]["value"] / mass, sel["stiffness_N_per_m"]["uncertainty"] / mass,
                    truth.stiffness_N_per_m / truth.mass_kg),
            "R/m": (sel["damping_N_s_per_m"]["value"] / mass, sel["damping_N_s_per_m"]["uncertainty"] / mass,
                    truth.damping_N_s_per_m / truth.mass_kg),
        }
    load_after = os.getloadavg()
    result = {
        "rows": rows, "generate_s": gen_s, "read_fast_s": fast_s, "read_exact_s": exact_s,
        "read_speedup": exact_s / fast_s, "bins_per_sweep": bins, "diagnose_wall_s": wall_s,
        "diagnose_user_s": float(user) if user else None, "diagnose_system_s": float(system) if system else None,
        "diagnose_max_rss_bytes": int(rss) * 1024 if rss else None, "selected": doc["selected"],
        "identified": {k: {"value": v, "uncertainty": u, "truth": t, "sigmas": (v - t) / u}
                       for k, (v, u, t) in checks.items()},
        "goal_s": GOAL_S, "goal_bytes": GOAL_BYTES, "load_average_before": load_before,
        "load_average_after": load_after, "machine": platform.platform(), "cpus": os.cpu_count(),
    }
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(result, indent=2) + "\n")
    print(f"{rows} rows (generated in {gen_s:.0f} s); load average {load_before[0]:.1f} -> {load_after[0]:.1f}")
    print(f"{'step':<34}{'value':>14}")
    print(f"{'read, vectorised':<34}{fast_s:>12.2f} s")
    print(f"{'read, exact cell-by-cell path':<34}{exact_s:>12.2f} s   ({exact_s / fast_s:.1f}x)")
    print(f"{'points fitted per sweep':<34}{str(bins):>14}")
    print(f"{'fwnav diagnose, wall':<34}{wall_s:>12.1f} s   (goal < {GOAL_S:g} s)")
    if user:
        print(f"{'fwnav diagnose, CPU user+sys':<34}{float(user) + float(system):>12.1f} s")
    if rss:
        print(f"{'fwnav diagnose, peak RSS':<34}{int(rss) / 2 ** 20:>12.2f} GiB (goal < 1 GiB)")
    print(f"selected: {doc['selected']}")
    for k, (v, u, t) in checks.items():
        print(f"  {k:<8} {v:.6g} ± {u:.2g} (truth {t:.6g}; {(v - t) / u:+.1f} σ)")
    print(f"wrote {RESULTS.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
