"""Benchmark: `fwnav reproduce` from a cold start and warm, on the paper prototype.

* cold — a fresh k_em cache directory and ``NUMBA_CACHE_DIR`` set to a fresh temporary directory,
  so every numba kernel compiles and every table is built (goal < 120 s on the 2-core machine);
* warm — the same command again with the same cache directories (goal < 30 s).

Each run is a separate process (``python -m fwnav.cli -q reproduce``), timed by wall clock.
The baseline measured in the same run is the bare interpreter start + ``import fwnav.reproduce``
(what no run can go below). The per-step durations come from the run's own summary.json.

Run:  python benchmarks/bench_reproduce.py [--repeat-warm N]
Writes benchmarks/results/bench_reproduce.json and prints a table.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from datetime import datetime, timezone
from pathlib import Path

GOAL_COLD_S = 120.0
GOAL_WARM_S = 30.0
RESULTS = Path(__file__).resolve().parent / "results" / "bench_reproduce.json"


def _run(cmd: list[str], env: dict[str, str]) -> tuple[float, subprocess.CompletedProcess]:
    t0 = time.perf_counter()
    res = subprocess.run(cmd, env=env, capture_output=True, text=True)
    return time.perf_counter() - t0, res


def _steps(out_dir: Path) -> dict[str, float]:
    summary = json.loads((out_dir / "summary.json").read_text(encoding="utf-8"))
    q, t = summary["quantities"], summary["texts"]
    steps = {}
    for key, entry in t.items():
        if key.startswith("provenance.step") and key.endswith(".name"):
            idx = key[len("provenance.step"):-len(".name")]
            steps[entry["text"]] = q[f"provenance.step{idx}.duration_s"]["si_value"]
    return steps


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat-warm", type=int, default=2, help="number of warm reruns (best is reported)")
    args = ap.parse_args()
    load_start = os.getloadavg()[0]
    with tempfile.TemporaryDirectory(prefix="fwnav_bench_") as tmp:
        tmp = Path(tmp)
        env = dict(os.environ)
        env["NUMBA_CACHE_DIR"] = str(tmp / "numba_cache")
        env.pop("FWNAV_CACHE", None)
        base_cmd = [sys.executable, "-c", "import fwnav.reproduce"]
        t_import, res = _run(base_cmd, env)  # also cold for the import-time numba work, if any
        t_import_warm, _ = _run(base_cmd, env)
        cmd = [sys.executable, "-m", "fwnav.cli", "-q", "reproduce", "--out", str(tmp / "out"),
               "--cache-dir", str(tmp / "kem_cache")]
        t_cold, res = _run(cmd, env)
        if res.returncode != 0:
            print(res.stdout, res.stderr, file=sys.stderr)
            return 1
        cold_steps = _steps(tmp / "out")
        warm_times = []
        for _ in range(max(1, args.repeat_warm)):
            t_warm, res = _run(cmd, env)
            if res.returncode != 0:
                print(res.stdout, res.stderr, file=sys.stderr)
                return 1
            warm_times.append(t_warm)
        warm_steps = _steps(tmp / "out")
        status = json.loads((tmp / "out" / "summary.json").read_text(encoding="utf-8"))["status"]
    t_warm = min(warm_times)
    rows = [
        ("interpreter + import (baseline, warm)", t_import_warm, None),
        ("reproduce, cold (fresh caches, numba compiles)", t_cold, GOAL_COLD_S),
        ("reproduce, warm (best of %d)" % len(warm_times), t_warm, GOAL_WARM_S),
    ]
    print(f"load average (1 min) at start {load_start:.1f} on {os.cpu_count()} cpus")
    print(f"{'run':52s} {'wall [s]':>9s} {'goal [s]':>9s} {'x baseline':>11s}  ok")
    for name, t, goal in rows:
        ok = "" if goal is None else ("yes" if t < goal else "NO")
        print(f"{name:52s} {t:9.2f} {'' if goal is None else f'{goal:9.0f}':>9s} {t / t_import_warm:11.1f}  {ok}")
    print("\nslowest steps (cold | warm), s:")
    for name in sorted(cold_steps, key=cold_steps.get, reverse=True)[:10]:
        print(f"  {name:60s} {cold_steps[name]:7.2f} | {warm_steps.get(name, float('nan')):7.2f}")
    record = {
        "benchmark": "bench_reproduce",
        "date_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "command": "python benchmarks/bench_reproduce.py",
        # The machine is shared: the load average says how much the times are inflated.
        "load_average_1min": {"start": load_start, "end": os.getloadavg()[0]},
        "machine": {"platform": platform.platform(), "cpus": os.cpu_count(), "python": platform.python_version()},
        "report_status": status,
        "baseline_import_s": {"first": t_import, "warm": t_import_warm},
        "cold_s": t_cold,
        "warm_s": t_warm,
        "warm_runs_s": warm_times,
        "goal_cold_s": GOAL_COLD_S,
        "goal_warm_s": GOAL_WARM_S,
        "cold_ok": t_cold < GOAL_COLD_S,
        "warm_ok": t_warm < GOAL_WARM_S,
        "cold_steps_s": cold_steps,
        "warm_steps_s": warm_steps,
    }
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(record, indent=2) + "\n", encoding="utf-8")
    print(f"\nwrote {RESULTS}")
    return 0 if record["cold_ok"] and record["warm_ok"] else 1


if __name__ == "__main__":
    sys.exit(main())
