#!/usr/bin/env python
"""Benchmark of `fwnav diagnose` on every real data set in ../shared/data and on the clamped-beam
regime of issue 19 (synthetic, hardening and softening), as a user runs it: the CLI with
``--json``, no device file, one process per set.

Sets: frid_magmech (sweeps.csv alone, and with ringdown.csv), nems_ldv (sweeps.csv), silverbox
(the train_val slice of the standard split, resonator.diagnosis.datasets, written to a temporary
time-series CSV: V1 as force_N, V2 as displacement_m, both declared in volts), and
:func:`resonator.diagnosis.synthetic.make_beam_case` hardening and softening (seeded; their truth
is known; the hardening one also with method='time', the stepped sweep integrated in time, whose
up sweeps leave the upper branch before the model's fold, as a bench's do). The real data are read
where they are and never copied into the repository.

For each set it prints and saves (benchmarks/results/bench_real_data.json): what was selected and
what it is ambiguous with (the JSON's ``ambiguous_with``, in whatever form it has), the held-out
gain, the selected model's held-out residual ÷ the model-free noise (sweeps: the JSON's
``noise.selected_model.ratio``; time series: the held-out rms ÷ the record's noise), for the
synthetic sets k_nl/k against the truth and the model-free noise against the generator's (the
diagnosis's, and the jump-aware rule of resonator.diagnosis.common._noise on the same reader output),
and the wall time. A set that runs past ``--timeout`` is stopped and reported as such. Usage::

    python benchmarks/bench_real_data.py [--data DIR] [--timeout S] [--only NAME ...]

The sets run one after the other (each diagnosis already uses the worker processes of the
machine's two cores).
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
GOAL_S = 300.0              # the whole benchmark, 2 cores (issue 19)
SYNTHETIC_SEED = 1          # make_beam_case seed of both synthetic sets


def _fwnav() -> list[str]:
    """The CLI as installed beside this interpreter (a venv's console script), else through Python."""
    script = shutil.which("fwnav", path=str(Path(sys.executable).parent))
    return [script] if script else [sys.executable, "-c", "import sys; from fwnav._console import main; "
                                                          "sys.argv[0] = 'fwnav'; sys.exit(main())"]


def _silverbox_csv(folder: Path, tmp: Path) -> list[Path]:
    from resonator.csvwriter import write_csv
    from resonator.diagnosis.datasets import load_silverbox

    tv = load_silverbox(folder).sets["train_val"]
    path = tmp / "silverbox_train_val.csv"
    write_csv(path, {"time_s": tv.time_s, "force_N": tv.u_V, "displacement_m": tv.y_V}, "%.9g",
              comments=("drive_unit = V", "response_unit = V",
                        "Silverbox SNLS80mV train_val slice (resonator.diagnosis.datasets.SPLITS): V1 as the "
                        "force, V2 as the displacement"))
    return [path]


def _sets(data: Path, tmp: Path) -> list[dict]:
    """Every set: name, how its files are made, and the truth (synthetic only)."""
    from resonator.diagnosis.synthetic import make_beam_case

    def beam(softening: bool, method: str = "hb"):
        def make():
            case = make_beam_case(SYNTHETIC_SEED, tmp / f"beam_{'soft' if softening else 'hard'}_{method}",
                                  softening=softening, method=method)
            return [case.path], {"label": case.label, "description": case.describe(), **case.truth}
        return make

    frid = data / "frid_magmech"
    return [
        {"name": "frid_magmech sweeps", "make": lambda: ([frid / "sweeps.csv"], None)},
        {"name": "frid_magmech sweeps + ringdown", "make": lambda: ([frid / "sweeps.csv", frid / "ringdown.csv"], None)},
        {"name": "nems_ldv sweeps", "make": lambda: ([data / "nems_ldv" / "sweeps.csv"], None)},
        {"name": "silverbox train_val (time series)", "make": lambda: (_silverbox_csv(data / "silverbox", tmp), None)},
        {"name": "synthetic beam, hardening", "make": beam(False)},
        {"name": "synthetic beam, softening", "make": beam(True)},
        {"name": "synthetic beam, hardening, time-domain sweeps", "make": beam(False, "time")},
    ]


def _ambiguous(doc: dict) -> list[str]:
    """``ambiguous_with`` of the diagnosis JSON as labels, whatever its form (labels, label lists,
    or objects with labels/effects)."""
    out = []
    for a in doc.get("ambiguous_with") or []:
        if isinstance(a, str):
            out.append(a)
        elif isinstance(a, dict):
            lab = a.get("labels") or a.get("effects") or a.get("label") or a
            out.append(" + ".join(lab) if isinstance(lab, list) else str(lab))
        else:
            out.append(" + ".join(str(x) for x in a))
    return out


def _residual_over_noise(doc: dict) -> tuple[float | None, str]:
    sel = (doc.get("noise") or {}).get("selected_model")
    if isinstance(sel, dict) and sel.get("ratio") is not None:
        return float(sel["ratio"]), "held-out residual / model-free sweep noise"
    ts = doc.get("timeseries") or []
    rms = (doc.get("noise") or {}).get("displacement_rms_m")
    if ts and rms:
        return float(ts[0]["selected_heldout_rms_error_m"]) / float(rms), \
            "held-out rms / record noise (model-free floor where measurable, else the best in-sample rms)"
    return None, "not reported"


def _synthetic_scores(doc: dict, truth: dict, files: list[Path]) -> dict:
    from resonator.diagnosis.common._noise import branch_rel_noise
    from resonator.diagnosis.measured import read_measured_set

    logging.getLogger("resonator").setLevel(logging.ERROR)   # the CLI already reported the reader's warnings
    want = truth["cubic_over_linear_stiffness_per_m2"]
    p = (doc.get("selected_params") or {}).get("cubic_over_linear_stiffness_per_m2")
    got = None if not doc.get("selected") or p is None else float(p["value"])
    data = read_measured_set(files)
    jump_aware = branch_rel_noise([s.amplitude_m for s in data.sweeps], [s.valid for s in data.sweeps])
    model_free = (doc.get("noise") or {}).get("amp")
    return {"k_nl_over_k_truth_per_m2": want, "k_nl_over_k_selected_per_m2": got,
            "k_nl_over_k_rel_error": None if got is None else got / want - 1.0,
            "noise_generator_rel": truth["noise_rel"], "noise_model_free_rel": model_free,
            "noise_model_free_over_generator": None if model_free is None else model_free / truth["noise_rel"],
            "noise_jump_aware_rel": jump_aware,
            "noise_jump_aware_over_generator": None if jump_aware is None else jump_aware / truth["noise_rel"],
            "truth": truth}


def _run(entry: dict, tmp: Path, timeout: float) -> dict:
    files, truth = entry["make"]()
    out = tmp / (entry["name"].replace(" ", "_").replace("/", "_") + ".json")
    cmd = _fwnav() + ["diagnose", *map(str, files), "--json", str(out), "-q"]
    row = {"set": entry["name"], "files": [str(f) for f in files]}
    t0 = time.perf_counter()
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, cwd=tmp)
    except subprocess.TimeoutExpired:
        row.update(status=f"stopped after {timeout:.0f} s (--timeout)", wall_s=time.perf_counter() - t0)
        return row
    row["wall_s"] = time.perf_counter() - t0
    if proc.returncode != 0 or not out.exists():
        row.update(status=f"exit {proc.returncode}", stderr=proc.stderr.strip().splitlines()[-3:])
        return row
    doc = json.loads(out.read_text(encoding="utf-8"))
    ratio, what = _residual_over_noise(doc)
    row.update(status="ok", selected=list(doc.get("selected") or []), ambiguous_with=_ambiguous(doc),
               separating_measurement=doc.get("separating_measurement") or "", gain=doc.get("gain"),
               residual_over_noise=ratio, residual_over_noise_is=what, cause=doc.get("cause"),
               diagnosis_total_s=(doc.get("timings_s") or {}).get("total"))
    if truth is not None:
        row.update(_synthetic_scores(doc, truth, files))
    return row


def _fmt(v, spec: str) -> str:
    return "-" if v is None else format(v, spec)


def _table(rows: list[dict]) -> list[str]:
    head = ("set", "selected", "ambiguous with", "gain", "resid/noise", "k_nl/k err", "noise/gen (jump-aware)",
            "time s", "status")
    lines = [head]
    for r in rows:
        sel = ", ".join(r.get("selected") or []) or ("nothing" if r["status"] == "ok" else "-")
        amb = ", ".join(r.get("ambiguous_with") or []) or "-"
        nz = "-"
        if "noise_generator_rel" in r:
            nz = f"{_fmt(r['noise_model_free_over_generator'], '.2f')} ({_fmt(r['noise_jump_aware_over_generator'], '.2f')})"
        err = r.get("k_nl_over_k_rel_error")
        lines.append((r["set"], sel, amb, _fmt(r.get("gain"), ".3g"), _fmt(r.get("residual_over_noise"), ".3g"),
                      "-" if err is None else f"{err:+.0%}", nz, _fmt(r.get("wall_s"), ".1f"), r["status"]))
    w = [max(len(str(x[i])) for x in lines) for i in range(len(head))]
    return ["  ".join(str(x[i]).ljust(w[i]) for i in range(len(head))) for x in lines]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", type=Path, default=ROOT.parent / "shared" / "data",
                    help="folder holding frid_magmech/, nems_ldv/, silverbox/ (default ../shared/data)")
    ap.add_argument("--timeout", type=float, default=GOAL_S, help="seconds per set before it is stopped")
    ap.add_argument("--only", nargs="*", default=None, help="run only the sets whose name contains one of these")
    args = ap.parse_args(argv)
    if not args.data.is_dir():
        print(f"bench_real_data: --data {args.data}: not a folder (expected frid_magmech/, nems_ldv/, silverbox/)",
              file=sys.stderr)
        return 2
    load = os.getloadavg()[0]
    tmp = Path(tempfile.mkdtemp(prefix="bench_real_data_"))
    sets = [s for s in _sets(args.data, tmp) if not args.only or any(o in s["name"] for o in args.only)]
    t0 = time.perf_counter()
    rows = [_run(s, tmp, args.timeout) for s in sets]
    total = time.perf_counter() - t0
    for line in _table(rows):
        print(line)
    print(f"\nwhole benchmark: {total:.1f} s (goal < {GOAL_S:.0f} s), load average "
          f"{load:.2f} at start, {os.getloadavg()[0]:.2f} at the end (2 cpus)")
    for r in rows:
        if r.get("stderr"):
            print(f"{r['set']}: " + " | ".join(r["stderr"]))
    out = {"benchmark": "bench_real_data", "date_utc": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
           "machine": platform.platform(), "cpus": os.cpu_count(), "commit": _commit(),
           "timeout_s": args.timeout, "total_s": total, "goal_s": GOAL_S,
           "meets_goal": total < GOAL_S, "load_average_1min": load, "load_average_1min_end": os.getloadavg()[0],
           "sets": rows}
    res = ROOT / "benchmarks" / "results"
    res.mkdir(parents=True, exist_ok=True)
    (res / "bench_real_data.json").write_text(json.dumps(out, indent=1, default=_json_default) + "\n")
    shutil.rmtree(tmp, ignore_errors=True)
    return 0


def _json_default(x):
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    raise TypeError(f"not JSON: {type(x).__name__}")


def _commit() -> str:
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, cwd=ROOT,
                              check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return ""


if __name__ == "__main__":
    sys.exit(main())
