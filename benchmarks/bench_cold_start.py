#!/usr/bin/env python
"""Benchmark: the first run on a fresh install (numba compiles) against the same run warm.

In a fresh temporary copy of ``src/`` (no ``__pycache__``), each command runs as its own process,
first with an empty ``NUMBA_CACHE_DIR`` of its own (cold: every kernel it uses compiles), then
again with that cache filled (warm, the baseline of the same run):

* ``fwnav reproduce`` (paper prototype, bundled example data);
* ``fwnav sweep --method hb`` (60 mA rms, 200 frequencies 200-350 Hz, up and down);
* ``fwnav diagnose`` on the bundled example data (``src/fwnav/data/example``);
* ``fwnav design`` on a small space (24 designs around the prototype, the default local cluster).

Wall time by clock; CPU time from ``getrusage(RUSAGE_CHILDREN)`` (the process and the children it
waited for: forked fits, Dask workers). In the cold runs numba's event API (``numba.core.event``,
"numba:compile") gives the compile time of each kernel in the command's own process: exclusive
(callees' compiles subtracted), summed over signatures. The k_em tables come from a copy of the
repository's ``cache/``, completed by one run of each command with a numba cache of its own before
its cold run (the tables are not what this measures; a warm run that still compiles is named). The machine is shared: the load
average is recorded with every run.

Done-when (issue #22, 2 cores): cold reproduce <= warm + 20 s; cold sweep --method hb <= warm + 10 s.
``--pytest`` also times the README's test command (pytest part) in a fresh clone, cold and warm
(target <= 60 s cold).

Run:  python benchmarks/bench_cold_start.py [--pytest]
Writes benchmarks/results/bench_cold_start.json and prints a table.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from datetime import datetime, timezone
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results" / "bench_cold_start.json"
TARGET_EXTRA_S = {"reproduce": 20.0, "sweep_hb": 10.0}
TARGET_PYTEST_COLD_S = 60.0

SMALL_SPACE = """\
# 24 designs around the paper prototype (bench_cold_start)
[fixed]
polarization_T = 1.4
rest_offset_m = "peak"

[space]
magnet_height_m = [0.3e-3, 0.5e-3]
wire_radius_m = [30e-6, 60e-6]
turns_per_layer = [4, 8, 12]
layers = [1, 2]

[target]
frequency_Hz = 267.0
amplitude_m = 100e-6
mechanical_damping_N_s_per_m = 0.00085
structure_mass_kg = 0.15e-6

[constraints]
actuator_mass_kg_max = 12.1e-6
current_rms_A_max = 0.2
voltage_rms_V_max = 1.0

[search]
objective = "eta_e"
chunk_size = 8
"""

# The command runs fwnav in-process under a numba compile listener and writes the per-kernel
# exclusive compile times to the JSON file named by $BENCH_COMPILE_JSON.
RUNNER = r"""
import json, os, sys, time
from numba.core import event

stack, excl = [], {}

class Listener(event.Listener):
    def on_start(self, ev):
        f = ev.data["dispatcher"].py_func
        stack.append([f"{f.__module__}.{f.__qualname__}", time.perf_counter(), 0.0])

    def on_end(self, ev):
        name, t0, child = stack.pop()
        dt = time.perf_counter() - t0
        excl[name] = excl.get(name, 0.0) + dt - child
        if stack:
            stack[-1][2] += dt

event.register("numba:compile", Listener())
if os.environ.get("BENCH_ENTRY") == "jit":
    from fwnav._jit import main
else:
    from fwnav.cli import main
code = main(sys.argv[1:])
with open(os.environ["BENCH_COMPILE_JSON"], "w") as fh:
    json.dump(excl, fh)
sys.exit(code)
"""


def _commands(example: Path, space: Path, out: Path) -> dict[str, list[str]]:
    return {
        "reproduce": ["reproduce", "--out", str(out / "reproduce")],
        "sweep_hb": ["sweep", "--method", "hb", "--current-rms", "0.06", "--f-start", "200", "--f-stop", "350",
                     "--points", "200", "--out", str(out / "sweep_hb.csv")],
        "diagnose": ["diagnose", str(example / "sweeps.csv"), str(example / "ringdown.csv")],
        "design": ["design", str(space), "--out", str(out / "design"), "--fresh"],
    }


def _run(argv: list[str], env: dict[str, str], compile_json: Path, entry: str = "cli") -> dict:
    env = dict(env, BENCH_COMPILE_JSON=str(compile_json), BENCH_ENTRY=entry)
    load = os.getloadavg()[0]
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    res = subprocess.run([sys.executable, "-c", RUNNER, *argv], env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    if res.returncode != 0:
        raise SystemExit(f"bench_cold_start: `fwnav {' '.join(argv)}` failed (exit {res.returncode}):\n"
                         f"{res.stderr[-3000:]}")
    kernels = json.loads(compile_json.read_text(encoding="utf-8"))
    return {"wall_s": wall, "cpu_s": (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime),
            "compile_s": sum(kernels.values()), "kernels_compile_s": dict(sorted(kernels.items(), key=lambda kv: -kv[1])),
            "said_compiling": "compiling the solvers for this machine" in res.stderr,
            "load_average_1min_start": load, "load_average_1min_end": os.getloadavg()[0]}


def _groups(tmp: Path, env: dict[str, str]) -> dict:
    """Each kernel group of fwnav._jit compiled alone, one process after the other, in one fresh
    cache (a group's kernels already compiled by an earlier group, e.g. the HB solver that the
    diagnosis calls, load from it): the figures behind fwnav._jit's "about N s"."""
    sys.path.insert(0, str(tmp / "src"))
    from fwnav._jit import GROUPS

    genv = dict(env, NUMBA_CACHE_DIR=str(tmp / "numba_groups"))
    return {g: _run([g], genv, tmp / f"group_{g}.json", entry="jit") for g in GROUPS}


def _pytest(tmp: Path, env: dict[str, str]) -> dict:
    clone = tmp / "clone"
    subprocess.run(["git", "clone", "-q", str(ROOT), str(clone)], check=True)
    shared = ROOT.parent / "shared" / "data"
    env = {k: v for k, v in env.items() if k != "NUMBA_CACHE_DIR"}   # the clone's own __pycache__, as a user's
    env["PYTHONPATH"] = str(clone / "src")
    if shared.is_dir():
        env.setdefault("FWNAV_SHARED_DATA", str(shared))
    out = {}
    for label in ("cold", "warm"):
        load = os.getloadavg()[0]
        t0 = time.perf_counter()
        res = subprocess.run([sys.executable, "-m", "pytest", "-n", "2", "-q", "-p", "no:cacheprovider"], cwd=clone,
                             env=env, capture_output=True, text=True)
        out[label] = {"wall_s": time.perf_counter() - t0, "returncode": res.returncode,
                      "summary": (res.stdout.strip().splitlines() or [""])[-1],
                      "load_average_1min_start": load, "load_average_1min_end": os.getloadavg()[0]}
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pytest", action="store_true", help="also time the README test command in a fresh clone")
    ap.add_argument("--only", nargs="+", help="run only these parts: reproduce sweep_hb diagnose design kernels "
                    "(default: all; the others keep their last saved figures)")
    args = ap.parse_args()
    result = {"benchmark": "bench_cold_start", "date_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
              "machine": {"cpus": os.cpu_count(), "python": platform.python_version(), "platform": platform.platform()},
              "commands": {}}
    with tempfile.TemporaryDirectory(prefix="fwnav_cold_") as tmp:
        tmp = Path(tmp)
        shutil.copytree(ROOT / "src", tmp / "src", ignore=shutil.ignore_patterns("__pycache__", "*.egg-info"))
        shutil.copytree(ROOT / "cache", tmp / "kem_cache", ignore=shutil.ignore_patterns("*.lock"))
        (tmp / "space.toml").write_text(SMALL_SPACE, encoding="utf-8")
        (tmp / "out").mkdir()
        env = dict(os.environ, PYTHONPATH=str(tmp / "src"), FWNAV_CACHE=str(tmp / "kem_cache"), MPLBACKEND="Agg")
        base_load = os.getloadavg()[0]
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", "import fwnav.cli, resonator.steady, resonator.hb"], env=env, check=True)
        result["baseline_import_s"] = time.perf_counter() - t0
        result["baseline_load_average_1min"] = base_load
        commands = _commands(tmp / "src" / "fwnav" / "data" / "example", tmp / "space.toml", tmp / "out")
        for name, argv in commands.items():
            if args.only and name not in args.only:
                continue
            # the command once with a numba cache of its own first, so that every k_em table it needs
            # is in the table cache: building one is not what this measures (a cold run that builds a
            # table also leaves the warm run to compile the table's load check)
            _run(argv, dict(env, NUMBA_CACHE_DIR=str(tmp / "numba_prep")), tmp / f"{name}_prep.json")
            cenv = dict(env, NUMBA_CACHE_DIR=str(tmp / f"numba_{name}"))
            cold = _run(argv, cenv, tmp / f"{name}_cold.json")
            warm = _run(argv, cenv, tmp / f"{name}_warm.json")
            if warm["kernels_compile_s"]:
                print(f"bench_cold_start: the warm `fwnav {name}` still compiled {sorted(warm['kernels_compile_s'])}",
                      file=sys.stderr)
            entry = {"argv": argv, "cold": cold, "warm": warm, "extra_s": cold["wall_s"] - warm["wall_s"],
                     "ratio_cold_vs_warm": cold["wall_s"] / warm["wall_s"]}
            if name in TARGET_EXTRA_S:
                entry["target_extra_s"] = TARGET_EXTRA_S[name]
                entry["target_met"] = entry["extra_s"] <= TARGET_EXTRA_S[name]
            result["commands"][name] = entry
        if not args.only or "kernels" in args.only:
            result["groups"] = _groups(tmp, env)
        if args.pytest:
            result["pytest"] = _pytest(tmp, env)
            result["pytest"]["target_cold_s"] = TARGET_PYTEST_COLD_S
            result["pytest"]["target_met"] = result["pytest"]["cold"]["wall_s"] <= TARGET_PYTEST_COLD_S
    if RESULTS.exists() and args.only:   # a partial rerun keeps the other commands' last figures
        old = json.loads(RESULTS.read_text(encoding="utf-8"))
        result["commands"] = {**old.get("commands", {}), **result["commands"]}
        for key in ("pytest", "groups"):
            if result.get(key) is None and old.get(key) is not None:
                result[key] = old[key]
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")

    print(f"cold start vs warm ({os.cpu_count()} cpus; import baseline {result['baseline_import_s']:.1f} s)")
    print(f"{'command':<11} {'cold wall':>9} {'cold cpu':>9} {'compile':>8} {'warm wall':>9} {'warm cpu':>9} "
          f"{'extra':>7} {'target':>7}  load")
    for name, e in result["commands"].items():
        c, w = e["cold"], e["warm"]
        target = f"{e['target_extra_s']:.0f} s" if "target_extra_s" in e else "-"
        print(f"{name:<11} {c['wall_s']:8.1f}s {c['cpu_s']:8.1f}s {c['compile_s']:7.1f}s {w['wall_s']:8.1f}s "
              f"{w['cpu_s']:8.1f}s {e['extra_s']:6.1f}s {target:>7}  {c['load_average_1min_start']:.1f}/"
              f"{w['load_average_1min_start']:.1f}")
    if result.get("groups"):
        print("\nkernel groups of fwnav._jit, each compiled alone in one fresh cache, in this order:")
        print(f"{'group':<10} {'wall':>7} {'cpu':>7} {'compile':>8}  load")
        for g, r in result["groups"].items():
            print(f"{g:<10} {r['wall_s']:6.1f}s {r['cpu_s']:6.1f}s {r['compile_s']:7.1f}s  {r['load_average_1min_start']:.1f}")
    kernels: dict[str, float] = {}
    for e in [*result["commands"].values(), *({"cold": r} for r in (result.get("groups") or {}).values())]:
        for k, v in e["cold"]["kernels_compile_s"].items():
            kernels[k] = max(kernels.get(k, 0.0), v)
    print("\nslowest kernels to compile (exclusive, s, the most of any run):")
    for k, v in sorted(kernels.items(), key=lambda kv: -kv[1])[:15]:
        print(f"  {v:6.2f}  {k}")
    if result.get("pytest"):
        p = result["pytest"]
        print(f"\nREADME test command (pytest -n 2) in a fresh clone: cold {p['cold']['wall_s']:.1f} s "
              f"({p['cold']['summary']}), warm {p['warm']['wall_s']:.1f} s; target cold <= {TARGET_PYTEST_COLD_S:.0f} s")
    print(f"wrote {RESULTS}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
