"""Regenerate docs/benchmarks.md from benchmarks/results/*.json (run: python docs/gen_benchmarks.py).

Each benchmark script in benchmarks/ prints a table and saves its JSON; this page shows, per
script, the command that reruns it, its goals and the headline numbers of the last saved run
(a missing result says so). Numbers depend on the machine and its load: rerun on a quiet machine.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"

# script -> (what it measures, goals, [(json path, label, unit, scale)])
BENCHMARKS = {
    "bench_table": (
        "k_em table build for the paper coil (8 turns, 2001 points, quadrature 3) against raw Magpylib "
        "getB on the same points; cache-hit load",
        "field points/s ≥ 0.8× raw getB; cache hit < 10 ms",
        [("build_s", "table build", "s", 1.0), ("ratio_build_vs_getB", "points/s vs raw getB", "×", 1.0),
         ("cache_hit_s", "cache-hit load", "ms", 1e3)],
    ),
    "bench_design": (
        "`fwnav design`: closed-form k_em per design (one winding at the 21 stroke offsets) against Magpylib on "
        "the same turns and offsets: `magpylib.getB(Cylinder, observers)` and the functional core "
        "`magpylib.func.cylinder_field`, both giving B_r at every wire node and then sum w_q 2 pi r_q B_r; "
        "times per filament-position pair (one B_r point, two mutual inductances); the evaluator on 2 Dask "
        "workers (8-200 turns, given rest offset, 21 stroke positions); the default example end to end",
        "closed form ≥ 100× getB throughput; evaluator ≥ 2000 designs/s on 2 cores; default example < 60 s",
        [("load_average_1min", "machine load average at start (2 cpus)", "", 1.0),
         ("mutual.ns_per_mutual_inductance", "one mutual inductance (contiguous array)", "ns", 1.0)]
        + [(f"kernels.{i}.{key}", f"{n} turns, {nodes} node(s)/turn: {label}", unit, 1.0)
           for i, (nodes, n) in enumerate((q, n) for q in (1, 18) for n in (8, 50, 200))
           for key, label, unit in (("getB_ns_per_filament_position", "getB", "ns/pair"),
                                    ("functional_ns_per_filament_position", "functional core", "ns/pair"),
                                    ("closed_form_ns_per_filament_position", "closed form, 1 thread", "ns/pair"),
                                    ("speedup_vs_getB", "closed form vs getB", "×"),
                                    ("speedup_vs_functional", "closed form vs functional core", "×"),
                                    ("speedup_shared_distances_vs_getB", "shared distances vs getB", "×"),
                                    ("speedup_shared_distances_vs_functional", "shared distances vs functional core",
                                     "×"),
                                    ("speedup_2threads_vs_getB", "2 threads vs getB (not single-thread)", "×"))]
        + [("evaluator.designs_per_s", "evaluator, 2 workers", "designs/s", 1.0),
           ("default_example.wall_s", "default example `fwnav design`", "s", 1.0)],
    ),
    "bench_design_workers": (
        "`fwnav -q design --no-recheck` on the bundled 18 144-design space: the default (no --workers) "
        "against --workers 0 and a local cluster of 2 workers, interleaved in one run, median of 3",
        "on 2 cores the default no slower than --workers 0 (ratio <= 1 within the machine's noise); "
        "-q at most 5 lines",
        [("load_average_1min", "machine load average at start", "", 1.0),
         ("usable_cores", "usable cores", "", 1.0), ("default_workers", "default --workers here", "", 1.0),
         ("median_wall_s.default", "default", "s", 1.0), ("median_wall_s.--workers 0", "--workers 0", "s", 1.0),
         ("median_wall_s.--workers 2", "--workers 2", "s", 1.0),
         ("ratio_default_over_inprocess", "default / --workers 0", "×", 1.0),
         ("ratio_2workers_over_inprocess", "--workers 2 / --workers 0", "×", 1.0),
         ("stdout_lines.default", "stdout lines with -q", "", 1.0)],
    ),
    "bench_sweep_time": (
        "time-domain steady-state sweeps: 5 currents × up/down × 200 frequencies, amplitude to 1e-4; "
        "scipy solve_ivp (DOP853) on a subset",
        "paper set < 1 s; ≥ 300× scipy per point",
        [("wall_parallel_s", "paper sweep set", "s", 1.0), ("accuracy_vs_fine_reference", "amplitude error", "", 1.0),
         ("rk4_steps_per_s_single_thread", "RK4 steps/s (one thread)", "", 1.0),
         ("per_point_ratio", "ratio vs scipy per point", "×", 1.0)],
    ),
    "bench_simulate": (
        "`simulate` and the power ledger: fixed-step RK4 with the step from the model's fastest time scale, "
        "against scipy solve_ivp (DOP853, rtol 1e-10) on the same run; the ledger far below resonance "
        "against the closed-form linear steady state",
        "error ≤ 1e-3 against DOP853 (ledger ≤ 1e-4 against the closed form); ≥ 10× scipy",
        [(f"rows.{i}.{key}", f"{case}: {label}", unit, 1.0)
         for i, case in enumerate(("simulate 0.5 s at 268 Hz, 60 mA", "simulate 10 ms, k_nl = 1e20"))
         for key, label, unit in (("ours_s", "RK4", "s"), ("ratio", "vs scipy", "×"), ("rel_error", "error", ""))]
        + [(f"rows.{i}.{key}", f"{case}: {label}", unit, 1.0)
           for i, case in ((2, "ledger at 1 Hz"), (3, "ledger at resonance"))
           for key, label, unit in (("ours_s", "time", "s"), ("rel_error", "error vs closed form", ""))]
        + [("machine.load_average", "machine load average (2 cpus)", "", 1.0)],
    ),
    "bench_hb": (
        "harmonic-balance sweeps on the paper set (5 currents × up/down × 200, 2000, 6000 frequencies): the "
        "kernel (`sweep_hb`) and the `fwnav sweep --method hb --out` path in-process; scipy solve_ivp on a "
        "subset; `harmonicbalance` 0.2 side by side (constant coupling); continuation",
        "kernel ≤ 5 µs/point; CLI path ≤ 1.5× kernel; ≥ 3000× scipy per point on every set; cold compile ≤ 20 s",
        [(f"sets.{i}.{key}", f"{n} f: {label}", unit, 1.0)
         for i, n in enumerate((200, 2000, 6000))
         for key, label, unit in (("kernel_us_per_point", "kernel", "µs/point"),
                                  ("cli_us_per_point", "CLI path", "µs/point"),
                                  ("cli_over_kernel", "CLI path / kernel", "×"),
                                  ("ratio_scipy_kernel", "kernel vs scipy per point", "×"),
                                  ("ratio_scipy_cli", "CLI path vs scipy per point", "×"),
                                  ("amplitude_rel_error_vs_H15", "amplitude error vs H = 15", ""))]
        + [("harmonicbalance.ours_us_per_point", "constant coupling, sweep_hb", "µs/point", 1.0),
           ("harmonicbalance.peer_ms_per_point", "constant coupling, harmonicbalance 0.2", "ms/point", 1.0),
           ("harmonicbalance.ratio_peer_ours", "harmonicbalance / sweep_hb per point", "×", 1.0),
           ("continuation.time_s", "continuation through the folds", "s", 1.0),
           ("cold_compile_s", "cold compile: first sweep_hb with an empty numba cache (CPU)", "s", 1.0),
           ("load_average_1min.start", "machine load average at start (2 cpus)", "", 1.0)],
    ),
    "bench_diagnose": (
        "full diagnosis (baseline, all candidates and pairs, cross-validation) of 5 levels × up/down × 30 points",
        "< 3 s",
        [("diagnosis_s", "full diagnosis", "s", 1.0), ("total_s", "full diagnosis", "s", 1.0),
         ("timings_s.total", "full diagnosis", "s", 1.0), ("total_one_process_s", "full diagnosis, 1 process", "s", 1.0),
         ("cpu_s", "CPU time of the run (all processes)", "s", 1.0), ("model_evaluations", "model evaluations", "", 1.0),
         ("hb_sweeps", "harmonic-balance sweeps", "", 1.0),
         ("load_average_1min", "machine load average after the run (2 cpus)", "", 1.0)],
    ),
    "bench_strong_sweeps": (
        "diagnosis of a strong-regime file: 6 base-acceleration levels × up/down × 256 points, Q 500, "
        "backbone shift 60 %, no device file (default workers; 1 process is the baseline of the ratio)",
        "< 15 s",
        [("diagnose_default_workers_s", "full diagnosis", "s", 1.0),
         ("diagnose_one_process_s", "full diagnosis, 1 process", "s", 1.0), ("gain", "held-out gain", "×", 1.0),
         ("residual_over_noise", "held-out residual / data noise", "", 1.0),
         ("cpu_s", "CPU time, default workers (all processes)", "s", 1.0),
         ("model_evaluations", "model evaluations", "", 1.0), ("hb_sweeps", "harmonic-balance sweeps", "", 1.0),
         ("load_average_1min", "machine load average at start (2 cpus)", "", 1.0),
         ("load_average_1min_end", "machine load average at the end", "", 1.0)],
    ),
    "bench_big_sweeps": (
        "a 1.2M-row sweep file (synthetic, 3 levels × up/down × 200 000 frequencies, hidden hardening cubic "
        "spring): the vectorised reader against the exact cell-by-cell path (baseline), and `fwnav diagnose` "
        "under /usr/bin/time -v; identified ratios against the truth",
        "< 60 s and < 1 GiB for the whole diagnosis",
        [("read_fast_s", "read, vectorised", "s", 1.0), ("read_exact_s", "read, exact path (baseline)", "s", 1.0),
         ("read_speedup", "reader speed-up", "×", 1.0), ("diagnose_wall_s", "fwnav diagnose, wall", "s", 1.0),
         ("diagnose_user_s", "fwnav diagnose, CPU user", "s", 1.0),
         ("diagnose_max_rss_bytes", "fwnav diagnose, peak memory", "GiB", 2.0 ** -30),
         ("identified.k_nl/k.sigmas", "k_nl/k − truth", "σ", 1.0), ("identified.R/m.sigmas", "R/m − truth", "σ", 1.0),
         ("load_average_before.0", "machine load average at start (2 cpus)", "", 1.0)],
    ),
    "bench_silverbox": (
        "time-series diagnosis of the Silverbox record (real data)",
        "< 60 s",
        [("diagnosis_s", "full diagnosis", "s", 1.0), ("gain", "held-out gain", "×", 1.0)],
    ),
    "bench_real_data": (
        "`fwnav diagnose --json` (the CLI, no device file) on every real set in ../shared/data (frid_magmech "
        "sweeps with and without the ring-down, nems_ldv, the Silverbox train_val record) and on the "
        "clamped-beam regime of issue 19 (`make_beam_case`, seed 1: hardening and softening by harmonic balance, "
        "hardening by time-domain sweeps that leave the upper branch before the fold): selection, "
        "ambiguity, held-out gain, residual ÷ model-free noise, k_nl/k and noise against the truth, time",
        "whole benchmark < 300 s on 2 cores (issue 19)",
        [("total_s", "whole benchmark", "s", 1.0), ("load_average_1min", "machine load average at start (2 cpus)", "", 1.0),
         ("load_average_1min_end", "machine load average at the end", "", 1.0)],
    ),
    "bench_reproduce": (
        "`fwnav reproduce` on the paper prototype: cold (fresh k_em cache, fresh NUMBA_CACHE_DIR, so numba "
        "compiles) and warm (same caches), each a separate process",
        "cold < 120 s; warm < 30 s",
        [("cold_s", "cold run", "s", 1.0), ("warm_s", "warm run", "s", 1.0),
         ("baseline_import_s.warm", "interpreter + import (baseline)", "s", 1.0),
         ("load_average_1min.start", "machine load average at start (2 cpus)", "", 1.0)],
    ),
    "bench_cold_start": (
        "the first run on a fresh install against the same run warm: a fresh copy of `src/`, each command in its "
        "own process with an empty `NUMBA_CACHE_DIR` of its own (cold), then again with it filled (warm); wall "
        "time, CPU time (with the children waited for) and, cold, the numba compile time in the command's own "
        "process (`numba.core.event`); the README test command (pytest part) in a fresh clone, cold and warm",
        "cold `fwnav reproduce` ≤ warm + 20 s; cold `fwnav sweep --method hb` ≤ warm + 10 s; README test command "
        "cold ≤ 60 s (2 cores)",
        [("baseline_load_average_1min", "machine load average at start (2 cpus)", "", 1.0),
         ("baseline_import_s", "interpreter + import (baseline)", "s", 1.0)]
        + [(f"commands.{cmd}.{path}", f"`fwnav {label}`: {what}", unit, 1.0)
           for cmd, label in (("reproduce", "reproduce"), ("sweep_hb", "sweep --method hb"), ("diagnose", "diagnose"),
                              ("design", "design (24 designs)"))
           for path, what, unit in (("cold.wall_s", "cold wall", "s"), ("cold.cpu_s", "cold CPU", "s"),
                                    ("cold.compile_s", "cold, numba compile (own process)", "s"),
                                    ("warm.wall_s", "warm wall", "s"), ("warm.cpu_s", "warm CPU", "s"),
                                    ("extra_s", "cold − warm", "s"),
                                    ("cold.load_average_1min_start", "load average at the cold run", ""))]
        + [(f"groups.{g}.cpu_s", f"kernel group `{g}` compiled alone (fresh process, CPU)", "s", 1.0)
           for g in ("hb", "time", "rk4", "dopri5", "diagnose", "design", "csv")]
        + [("pytest.cold.wall_s", "README test command, fresh clone, cold", "s", 1.0),
           ("pytest.warm.wall_s", "README test command, same clone, warm", "s", 1.0),
           ("pytest.cold.load_average_1min_start", "load average at the cold test run", "", 1.0)],
    ),
}

HEADER = """# Benchmarks

Speed is measured only here, never in unit tests. Every script prints a table, compares against a
baseline measured in the same run, and saves `benchmarks/results/<name>.json`. The numbers below are
the last saved run on the 2-core development machine (shared, so noisy); regenerate this page with
`python docs/gen_benchmarks.py` after rerunning a script.

"""


def _get(d, path: str):
    for part in path.split("."):
        if isinstance(d, list) and part.isdigit() and int(part) < len(d):
            d = d[int(part)]
        elif isinstance(d, dict) and part in d:
            d = d[part]
        else:
            return None
    return d


def _num(v, spec: str) -> str:
    return "–" if v is None else format(v, spec)


def _real_data_table(data: dict) -> list[str]:
    """One row per set of bench_real_data: what was selected, against the truth where there is one."""
    out = [f"Per set (commit {data.get('commit') or '?'}; gain = held-out error ratio baseline ÷ selected; "
           "resid/noise = the selected model's held-out residual ÷ the model-free noise; noise/gen = the "
           "diagnosis's model-free noise ÷ the generator's, in brackets the jump-aware rule "
           "`_noise.branch_rel_noise` on the same reader output):\n",
           "| set | selected | ambiguous with | gain | resid/noise | k_nl/k error | noise/gen | time s | status |",
           "|---|---|---|---:|---:|---:|---:|---:|---|"]
    for r in data.get("sets", []):
        sel = ", ".join(r.get("selected") or []) or ("nothing" if r.get("status") == "ok" else "–")
        amb = ", ".join(r.get("ambiguous_with") or []) or "–"
        err = r.get("k_nl_over_k_rel_error")
        nz = "–"
        if "noise_generator_rel" in r:
            nz = f"{_num(r.get('noise_model_free_over_generator'), '.2f')} ({_num(r.get('noise_jump_aware_over_generator'), '.2f')})"
        out.append(f"| {r['set']} | {sel} | {amb} | {_num(r.get('gain'), '.3g')} | "
                   f"{_num(r.get('residual_over_noise'), '.3g')} | {'–' if err is None else format(err, '+.0%')} | "
                   f"{nz} | {_num(r.get('wall_s'), '.1f')} | {r.get('status', '')} |")
    return out + [""]


SET_TABLES = {"bench_real_data": _real_data_table}


def render() -> str:
    out = [HEADER]
    for name, (what, goals, keys) in BENCHMARKS.items():
        script = ROOT / "benchmarks" / f"{name}.py"
        out.append(f"## `{name}`\n")
        out.append(f"{what}.\n")
        out.append(f"* rerun: `python benchmarks/{name}.py`" + ("" if script.exists() else " (script not in this build)"))
        out.append(f"* goals: {goals}")
        result = RESULTS / f"{name}.json"
        if not result.exists():
            out.append("* last result: not run yet\n")
            continue
        data = json.loads(result.read_text(encoding="utf-8"))
        stamp = data.get("date_utc") or data.get("created_utc") or ""
        out.append(f"* last result{' (' + stamp + ')' if stamp else ''}:\n")
        out.append("| quantity | value |\n|---|---|")
        seen = set()
        for path, label, unit, scale in keys:
            value = _get(data, path)
            if value is None or label in seen or isinstance(value, bool):
                continue
            seen.add(label)
            out.append(f"| {label} | {float(value) * scale:.4g} {unit} |")
        out.append("")
        if name in SET_TABLES:
            out.extend(SET_TABLES[name](data))
        notes = ROOT / "docs" / f"{name}_profile.md"
        if notes.exists():
            out.append(notes.read_text(encoding="utf-8"))
    return "\n".join(out) + "\n"


def main() -> int:
    target = Path(__file__).with_name("benchmarks.md")
    target.write_text(render(), encoding="utf-8")
    print(f"wrote {target}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
