"""Benchmark of `fwnav design` on this machine: the default (no --workers) against --workers 0 and a
local Dask cluster of 2 workers, in one run, on the bundled ~18 000-design space (issue 20 item 10:
on 2 cores the default must be no slower than --workers 0).

Each variant runs the real command (`fwnav -q design --no-recheck --fresh --out DIR`) REPEAT times,
interleaved (default, 0, 2, default, 0, 2, ...) so that a change of the shared machine's load hits
every variant alike; the figure is the median wall time, and the ratio default / --workers 0 is taken
within the same run. The kernels are compiled (and cached) by a first untimed run.

Run: python benchmarks/bench_design_workers.py   (prints a table, writes benchmarks/results/bench_design_workers.json)
"""

from __future__ import annotations

import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPEAT = 3
VARIANTS = {"default": [], "--workers 0": ["--workers", "0"], "--workers 2": ["--workers", "2"]}
FWNAV = str(Path(sys.executable).parent / "fwnav")


def _run(out: Path, extra: list[str]) -> tuple[float, list[str]]:
    t = time.perf_counter()
    proc = subprocess.run([FWNAV, "-q", "design", "--no-recheck", "--fresh", "--out", str(out), *extra],
                          capture_output=True, text=True)
    wall = time.perf_counter() - t
    if proc.returncode != 0:
        raise RuntimeError(f"fwnav design {' '.join(extra)}: exit {proc.returncode}\n{proc.stderr[-2000:]}")
    return wall, proc.stdout.strip().splitlines()


def main() -> None:
    from fwnav.design.run import default_workers, usable_cores
    from fwnav.design.space import default_space

    cores = usable_cores()
    designs = default_space().size
    tmp = Path(tempfile.mkdtemp(prefix="bench_design_workers_"))
    times: dict[str, list[float]] = {k: [] for k in VARIANTS}
    lines: dict[str, int] = {}
    try:
        _run(tmp / "warm", ["--workers", "0"])      # compile / load the kernels once, untimed
        for _ in range(REPEAT):
            for name, extra in VARIANTS.items():
                wall, out = _run(tmp / name.replace(" ", "_").replace("-", ""), extra)
                times[name].append(wall)
                lines[name] = len(out)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    med = {k: statistics.median(v) for k, v in times.items()}
    ratio = med["default"] / med["--workers 0"]
    load = os.getloadavg()[0]
    print(f"fwnav -q design --no-recheck on the bundled space ({designs} designs); {cores} usable cores, "
          f"default = --workers {default_workers(designs, cores)}; load average {load:.1f}; median of {REPEAT}")
    print(f"{'variant':<12} {'median s':>9} {'runs s':>24} {'stdout lines':>13}")
    for k in VARIANTS:
        print(f"{k:<12} {med[k]:9.2f} {', '.join(f'{t:.2f}' for t in times[k]):>24} {lines[k]:13d}")
    print(f"default / --workers 0 = {ratio:.2f}; --workers 2 / --workers 0 = {med['--workers 2'] / med['--workers 0']:.2f}")
    results = Path(__file__).resolve().parent / "results"
    results.mkdir(exist_ok=True)
    path = results / "bench_design_workers.json"
    path.write_text(json.dumps({
        "machine": platform.platform(), "python": platform.python_version(),
        "date_utc": time.strftime("%Y-%m-%d %H:%M", time.gmtime()), "load_average_1min": load,
        "usable_cores": cores, "designs": designs, "default_workers": default_workers(designs, cores),
        "repeat": REPEAT, "wall_s": times, "median_wall_s": med, "ratio_default_over_inprocess": ratio,
        "ratio_2workers_over_inprocess": med["--workers 2"] / med["--workers 0"], "stdout_lines": lines}, indent=2))
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
