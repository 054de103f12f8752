#!/usr/bin/env python
"""Run every bad input and fault named in the reliability list (outputs and the disk; numbers
that are not results; cross-checks; big inputs) as a real `fwnav` command, and say how each ends:

* ``clear error``: exit 2, one ``error:`` line, no traceback (and the case's own check, e.g. the
  input file unchanged);
* ``correct``: the command ran and its result passed the case's check (a closed form, the other
  integrator, the known cause);
* ``misbehaved``: anything else (traceback, another exit code, a wrong or misleading result, a
  refusal where a result was due, a time-out);
* ``not run``: the fault cannot be made on this machine (say, a tmpfs mount without privileges).

Each case runs in its own temporary folder (under the system temp dir, never in the repository)
with the cache in ``<tmp>/cache`` unless the case sets it. Usage::

    python scripts/fault_matrix.py [--big] [--only WORD] [--json OUT.json]

``--big`` adds the 1.2M-row sweep (slow to generate); the table goes to stdout.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import resource
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from emfield.units import parse_number

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "src" / "fwnav" / "data" / "example"
DEVICE = ROOT / "src" / "emfield" / "data" / "paper_prototype.toml"
FWNAV = shutil.which("fwnav") or str(Path(sys.executable).parent / "fwnav")
UNWRITABLE = "/proc/fwnav-no-such-dir"      # not creatable, even by root
KEM_REST_N_PER_A = -4.18911e-3              # the paper prototype at rest (fwnav table build)
DEFAULT_IDENTITY = "686b02c650f131d2dc2c"   # identity of its default table
MOUNTS: list[Path] = []                     # mounts made by the current case's setup


@dataclass
class Case:
    item: int
    name: str
    expect: str                          # "error", "result" or "either"
    argv: list[str]
    setup: Callable[[Path], str | None] | None = None   # returns a reason when the fault cannot be made
    check: Callable[["Run"], str | None] | None = None  # returns what is wrong, None when right
    timeout_s: float = 300.0
    env: dict = field(default_factory=dict)
    interrupt_after_s: float | None = None
    stdout: str | None = None            # None: a pipe; "closed": no descriptor 1; else a path (/dev/full)
    program: str | None = None           # default: fwnav (API cases run the Python interpreter)


@dataclass
class Run:
    rc: int | None
    out: str
    err: str
    seconds: float
    tmp: Path
    cpu_s: float         # CPU time (user + system) of the command and the children it waited for


def _children_cpu_s() -> float:
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def device_text(**over) -> str:
    text = DEVICE.read_text(encoding="utf-8")
    for key, value in over.items():
        text, n = re.subn(rf"^{key} = [^#\n]*", f"{key} = {value}", text, flags=re.M)
        assert n == 1, key
    return text


def write_device(name: str, bom: bool = False, **over):
    def setup(tmp: Path) -> None:
        (tmp / name).write_text(("\ufeff" if bom else "") + device_text(**over), encoding="utf-8")
    return setup


def linear_peak_m(f_Hz: float, i_rms: float) -> float:
    """Closed-form steady amplitude of the linear paper prototype (constant k_em at rest)."""
    m, k, r = 6.78e-6, 19.1, 0.00085
    w = 2 * math.pi * f_Hz
    return abs(KEM_REST_N_PER_A) * i_rms * math.sqrt(2) / math.hypot(k - m * w * w, r * w)


# a length as fwnav prints it: the number (digits, or a×10ⁿ) and its engineering prefix
LENGTH = r"(−?[0-9.]+(?:×10[⁻⁰¹²³⁴⁵⁶⁷⁸⁹]+)?) ([fpnµm]?)m\b"
PREFIX = {"f": 1e-15, "p": 1e-12, "n": 1e-9, "µ": 1e-6, "m": 1e-3, "": 1.0}


def metres(number: str, prefix: str) -> float:
    return parse_number(number) * PREFIX[prefix]


def peaks(out: str) -> list[tuple[float, float]]:
    return [(metres(a, u), float(f)) for a, u, f in re.findall(rf"peak {LENGTH} at ([0-9.]+) Hz", out)]


# ---------------------------------------------------------------------------------------------
# data files


def sweep_rows(f, i_rms, a, way="up"):
    return [f"{x:.9g},{i_rms},{y:.9g},{way}" for x, y in zip(f, a)]


def write_sweep(name, f_scale=1.0, flat=False, levels=(0.02, 0.04),
                header="frequency_Hz,current_rms_A,amplitude_m,sweep", sep=",", decimal="."):
    """Two levels, up and down, of the linear prototype (closed form) with 1 % independent noise."""
    def setup(tmp: Path) -> None:
        f = np.linspace(200.0, 350.0, 31)
        rng = np.random.default_rng(1)
        rows = []
        for lv in levels:
            a = np.full(f.size, 3e-5) if flat else np.array([linear_peak_m(x, max(lv, 0.02)) for x in f])
            for way, ff, aa in (("up", f, a), ("down", f[::-1], a[::-1])):
                aa = aa * (1 + 0.01 * rng.standard_normal(f.size))
                rows += [f"{x * f_scale:.9g},{lv:g},{y:.9g},{way}" for x, y in zip(ff, aa)]
        text = header + "\n" + "\n".join(rows) + "\n"
        if decimal != ".":
            text = text.replace(".", decimal)
        if sep != ",":
            text = text.replace(",", sep) if decimal == "." else text
        (tmp / name).write_text(text)
    return setup


def write_ringdown_1mhz(tmp: Path) -> None:
    rng = np.random.default_rng(0)
    t = np.arange(120_000) / 1e6
    wn, zeta = 2 * math.pi * 268.0, 0.03
    x = 50e-6 * np.exp(-zeta * wn * t) * np.cos(wn * math.sqrt(1 - zeta ** 2) * t)
    x += 50e-6 / 600 * rng.standard_normal(t.size)
    (tmp / "rd.csv").write_text("time_s,displacement_m\n" + "\n".join(f"{a:.7f},{b:.6e}" for a, b in zip(t, x)) + "\n")


def write_ringdown_spikes(tmp: Path) -> None:
    rng = np.random.default_rng(2)
    t = np.arange(1_000_000) / 2e5
    wn = 2 * math.pi * 268.0
    x = 50e-6 * np.exp(-0.01 * wn * t) * np.cos(wn * t) + 5e-8 * rng.standard_normal(t.size)
    spikes = rng.choice(t.size, 2000, replace=False)
    x[spikes] += 40e-6
    (tmp / "rd.csv").write_text("time_s,displacement_m\n" + "\n".join(f"{a:.7f},{b:.6e}" for a, b in zip(t, x)) + "\n")


def write_big_sweep(points: int):
    def setup(tmp: Path) -> None:
        from resonator.diagnosis.synthetic import make_case

        make_case(9, ("cubic_stiffness:hardening",), tmp, n_levels=3, points=points, layout="one_file",
                  with_device=False)
    return setup


def write_timeseries(tmp: Path) -> None:
    from resonator.diagnosis.synthetic import make_case

    make_case(5, ("cubic_stiffness:hardening",), tmp, kinds=("sweeps", "timeseries"), with_device=False)


def mount_tmpfs(tmp: Path) -> str | None:
    d = tmp / "full"
    d.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=1m", "tmpfs", str(d)], capture_output=True, text=True)
    if r.returncode != 0:
        return f"cannot mount a 1 MiB tmpfs here ({r.stderr.strip() or r.returncode})"
    MOUNTS.append(d)
    subprocess.run(["dd", "if=/dev/zero", f"of={d}/fill", "bs=4k"], capture_output=True)
    return None


def read_only_cache(tmp: Path) -> str | None:
    d = tmp / "ro"
    d.mkdir()
    (d / f"kem_{DEFAULT_IDENTITY}.h5").write_bytes(b"not a table")
    r = subprocess.run(["mount", "--bind", "-o", "ro", str(d), str(d)], capture_output=True, text=True)
    if r.returncode == 0:
        MOUNTS.append(d)
    else:
        if os.geteuid() == 0:
            return f"root writes into read-only folders and a read-only bind mount failed ({r.stderr.strip()})"
        d.chmod(0o555)
    return None


def tampered_cache(tmp: Path) -> None:
    import glob

    import h5py

    cache = tmp / "cache"
    subprocess.run([FWNAV, "-q", "table", "build", "--cache-dir", str(cache)], check=True, capture_output=True)
    path = sorted(glob.glob(str(cache / "kem_*.h5")))[0]
    with h5py.File(path, "r+") as f:
        f["kem_N_per_A"][...] = 10 * f["kem_N_per_A"][...]


def orphan_tmp(tmp: Path) -> None:
    cache = tmp / "cache"
    cache.mkdir()
    # what a build killed while writing the default device's table leaves (cache._atomic_write's name)
    (cache / f"kem_{DEFAULT_IDENTITY}.h5.0123456789ab.tmp").write_bytes(b"partial")


def old_results(tmp: Path) -> None:
    """An earlier run's report: its files named in the folder's manifest, so they are fwnav's to replace."""
    d = tmp / "results"
    d.mkdir()
    (d / "report.html").write_text("OLD REPORT")
    (d / "ringdown.png").write_bytes(b"old figure")
    (d / ".fwnav-manifest.json").write_text(json.dumps({"format": "fwnav output manifest", "version": 1,
                                                       "writers": {"reproduce": ["report.html", "ringdown.png"]}}))


# ---------------------------------------------------------------------------------------------
# checks


def unchanged(name: str, text: str | None = None):
    def check(run: Run) -> str | None:
        p = run.tmp / name
        if not p.exists():
            return f"{name} was removed"
        return None if text is None or p.read_text().startswith(text) else f"{name} was overwritten"
    return check


def says(*words: str, absent: tuple[str, ...] = ()):
    def check(run: Run) -> str | None:
        text = run.out + run.err
        miss = [w for w in words if w.lower() not in text.lower()]
        bad = [w for w in absent if w.lower() in text.lower()]
        if miss:
            return f"does not say {miss}"
        if bad:
            return f"says {bad}"
        return None
    return check


def closed_form_peak(f_Hz: float, i_rms: float, rel: float = 0.03):
    def check(run: Run) -> str | None:
        p = peaks(run.out)
        if not p:
            return "no peak printed"
        want = linear_peak_m(f_Hz, i_rms)
        got = max(a for a, _ in p)
        return None if abs(got / want - 1) < rel else f"peak {got:.4g} m, closed form {want:.4g} m"
    return check


def hb_unconverged(run: Run) -> str | None:
    """Unconverged points are NaN with converged = 0 and exit 3; none is written as 0 or jumps to 0."""
    if run.rc == 2:
        return None                     # refused with a reason (classified as an error)
    lines = (run.tmp / "s.csv").read_text().splitlines()
    rows = [r.split(",") for r in lines[1:] if r and not r.startswith("#")]
    col = lines[0].split(",") if not lines[0].startswith("#") else next(r for r in lines if not r.startswith("#")).split(",")
    amp, conv = col.index("amplitude_m"), col.index("converged")
    zero = [r for r in rows if r[amp] in ("0", "0.0")]
    bad = [r for r in rows if r[conv] not in ("1", "1.0", "True")]
    if zero:
        return f"{len(zero)} rows written as amplitude 0"
    if bad and run.rc != 3:
        return f"{len(bad)} unconverged rows but exit {run.rc}"
    if any(r[amp].lower() != "nan" for r in bad):
        return "an unconverged row carries a number"
    if re.search(r"-> \S+ Hz, \S+ [fpnµm]?m -> 0 m\b", run.out):
        return "a jump to 0 is printed"
    return None


def same_as_dopri5(*sim_args: str):
    """RK4 and DOPRI5 report the same amplitude, or both say the motion is not periodic: at k_nl = 1e20
    the driven motion is chaotic after ~40 ms, so no integrator's amplitude is a steady state there."""
    def check(run: Run) -> str | None:
        return _same_as_dopri5(run, sim_args)
    return check


def _same_as_dopri5(run: Run, sim_args) -> str | None:
    other = subprocess.run([FWNAV, "-q", "simulate", *sim_args, "--integrator", "dopri5"], capture_output=True,
                           text=True, cwd=run.tmp, timeout=600)
    pattern = rf"amplitude over the last tenth of the run {LENGTH}"
    a = [metres(*m) for m in re.findall(pattern, run.out)]
    b = [metres(*m) for m in re.findall(pattern, other.stdout)]
    if other.returncode != 0 or not a or not b:
        return f"no comparison (dopri5 exit {other.returncode})"
    flagged = ["not periodic" in text for text in (run.err, other.stderr)]
    if all(flagged):
        return None
    if any(flagged):
        return "only one of rk4 and dopri5 says the motion is not periodic"
    x, y = a[0], b[0]
    return None if abs(x / y - 1) < 0.01 else f"rk4 {x:.4g} m vs dopri5 {y:.4g} m"


def kem_at_rest(run: Run) -> str | None:
    if "no k_em at rest" in run.out + run.err:
        return None                      # the rest offset is outside the table, and it says so
    m = re.search(r"k_em at rest \(s = [^)]*\) = ([-0-9.]+) mN/A", run.out)
    if not m:
        return "no k_em at rest printed"
    got = float(m.group(1)) * 1e-3
    return None if abs(got / KEM_REST_N_PER_A - 1) < 1e-3 else f"k_em at rest {got * 1e3:.4g} mN/A"


def tampered_rebuilt(run: Run) -> str | None:
    wrong = kem_at_rest(run)
    if wrong:
        return wrong
    n = run.err.lower().count("invalid")
    return None if n == 1 else f"the invalid-cache warning is printed {n} times"


def tmp_cleaned(run: Run) -> str | None:
    left = list((run.tmp / "cache").glob("*.tmp"))
    mode = [oct(p.stat().st_mode & 0o777) for p in (run.tmp / "cache").glob("kem_*.h5")]
    if left:
        return f"orphan {left[0].name} left"
    if not mode or mode[0] != "0o644":
        return f"cache file mode {mode}"
    return None


def interrupted_keeps_old(run: Run) -> str | None:
    d = run.tmp / "results"
    if run.rc == 0:
        # the run ended before the signal took effect: a whole new report, no stale file of the old one
        if (d / "report.html").read_text(errors="replace") == "OLD REPORT":
            return "exit 0 but the old report is still there"
        if (d / "ringdown.png").exists() and (d / "ringdown.png").read_bytes() == b"old figure":
            return "a stale figure of the old run is left beside the new report"
        return None
    if (d / "report.html").read_text(errors="replace") != "OLD REPORT":
        return "the old report was replaced by a partial one"
    if (d / "ringdown.png").read_bytes() != b"old figure":
        return "old figure replaced"
    extra = [p.name for p in d.iterdir() if p.name not in ("report.html", "ringdown.png", ".fwnav-manifest.json")]
    return f"new files mixed in: {extra[:3]}" if extra else None


def cause(word: str, budget_s: float | None = None):
    def check(run: Run) -> str | None:
        if word not in run.out:
            return f"cause is not {word!r}"
        if budget_s is not None and run.seconds > budget_s:
            return f"took {run.seconds:.0f} s (goal {budget_s:.0f} s)"
        return None
    return check


def read_within(budget_s: float):
    def check(run: Run) -> str | None:
        m = re.search(r"read the measured data: ([0-9.]+) s", run.err + run.out)
        took = float(m.group(1)) if m else 0.0
        return None if took < budget_s else f"reading took {took:.1f} s (goal {budget_s:g} s)"
    return check


def cli_advice_named(run: Run) -> str | None:
    if run.rc != 2:
        return None
    if "initial=" in run.err:
        return "API advice (initial=...) on the CLI"
    return None if "timeseries.csv" in run.err else "the message does not name the file"


# ---------------------------------------------------------------------------------------------
# the cases

SWEEP = ["sweep", "--current-rms", "0.02", "--f-start", "200", "--f-stop", "350", "--points", "31"]
SIM = ["simulate", "--current-rms", "0.02", "--frequency", "268", "--duration", "0.05"]
SIM_KNL = ["--current-rms", "0.02", "--frequency", "268", "--duration", "0.2", "--cubic-stiffness", "1e20",
           "--coupling", "constant"]
EX_SWEEPS = str(EXAMPLE / "sweeps.csv")

CASES = [
    Case(1, "sweep --out unwritable", "error", [*SWEEP, "--out", f"{UNWRITABLE}/s.csv"]),
    Case(1, "sweep --plot unwritable", "error", [*SWEEP, "--plot", f"{UNWRITABLE}/s.png"]),
    Case(1, "simulate --out unwritable", "error", [*SIM, "--out", f"{UNWRITABLE}/s.csv"]),
    Case(1, "efficiency --json unwritable", "error", ["efficiency", "--current-rms", "0.02", "--json",
                                                      f"{UNWRITABLE}/e.json"]),
    Case(1, "diagnose --json unwritable", "error", ["diagnose", EX_SWEEPS, "--json", f"{UNWRITABLE}/d.json"]),
    Case(1, "diagnose --report unwritable", "error", ["diagnose", EX_SWEEPS, "--report", f"{UNWRITABLE}/r"]),
    Case(2, "sweep with the cache on a full 1 MiB tmpfs", "result", [*SWEEP, "--cache-dir", "{tmp}/full"],
         setup=mount_tmpfs, check=closed_form_peak(268.0, 0.02, rel=0.05)),
    Case(3, "reproduce --out unwritable", "error", ["reproduce", "--out", f"{UNWRITABLE}/results"]),
    Case(4, "reproduce interrupted into an existing results/", "either", ["reproduce", "--out", "{tmp}/results"],
         setup=old_results, check=interrupted_keeps_old, interrupt_after_s=5.0),
    Case(5, "diagnose x.csv --json x.csv", "error", ["diagnose", "{tmp}/x.csv", "--json", "{tmp}/x.csv"],
         setup=write_sweep("x.csv"), check=unchanged("x.csv", "frequency_Hz")),
    Case(6, "k_em values x10 in a valid cache file", "result", ["table", "build", "--cache-dir", "{tmp}/cache"],
         setup=tampered_cache, check=tampered_rebuilt),
    Case(6, "orphan *.tmp in the cache; file mode", "result", ["table", "build", "--cache-dir", "{tmp}/cache"],
         setup=orphan_tmp, check=tmp_cleaned),
    Case(6, "table clear on a read-only cache", "either", ["table", "clear", "--cache-dir", "{tmp}/ro"],
         setup=read_only_cache),
    Case(7, "sweep --method hb --current-rms 2", "either",
         ["sweep", "--method", "hb", "--current-rms", "2", "--f-start", "200", "--f-stop", "350", "--points", "62",
          "--out", "{tmp}/s.csv"], check=hb_unconverged),
    Case(7, "sweep --method hb --current-rms 0.5 (past the folds)", "either",
         ["sweep", "--method", "hb", "--current-rms", "0.5", "--f-start", "200", "--f-stop", "350", "--points", "62",
          "--out", "{tmp}/s.csv"], check=hb_unconverged),
    Case(7, "time-domain sweep at damping 1e-6", "either",
         ["sweep", "--device", "{tmp}/d.toml", "--current-rms", "0.001", "--f-start", "200", "--f-stop", "350",
          "--points", "9", "--coupling", "constant"],
         setup=write_device("d.toml", damping_N_s_per_m="1e-6"), check=says(absent=("inf",))),
    Case(8, "sweep --f-start 5", "result",
         ["sweep", "--current-rms", "0.02", "--f-start", "5", "--f-stop", "6", "--points", "3", "--coupling",
          "constant"], check=closed_form_peak(5.0, 0.02, rel=0.02), timeout_s=600),
    Case(8, "efficiency --frequency 1", "result", ["efficiency", "--current-rms", "0.02", "--frequency", "1"],
         check=says(absent=("left the table", "escape displacement")), timeout_s=600),
    Case(8, "sweep --cubic-stiffness 1e20", "either", [*SWEEP, "--cubic-stiffness", "1e20"],
         check=says(absent=("escape displacement inf",))),
    Case(8, "simulate --cubic-stiffness 1e20 (rk4 vs dopri5)", "result", ["simulate", *SIM_KNL],
         check=same_as_dopri5(*SIM_KNL), timeout_s=600),
    Case(8, "simulate --cubic-stiffness 1e20 for 10 ms (rk4 vs dopri5)", "result",
         ["simulate", *SIM_KNL, "--duration", "0.01"], check=same_as_dopri5(*SIM_KNL, "--duration", "0.01"),
         timeout_s=600),
    Case(9, "turns = 1e20", "error", ["table", "build", "--device", "{tmp}/d.toml", "--cache-dir", "{tmp}/cache"],
         setup=write_device("d.toml", turns="1e20")),
    Case(9, "turns = 1e6", "error", ["table", "build", "--device", "{tmp}/d.toml", "--cache-dir", "{tmp}/cache"],
         setup=write_device("d.toml", turns="1000000"), timeout_s=120),
    Case(9, "simulate --frequency 1e9", "error", ["simulate", "--current-rms", "0.02", "--frequency", "1e9",
                                                  "--duration", "1"]),
    Case(9, "simulate --duration 1e5", "error", ["simulate", "--current-rms", "0.02", "--frequency", "268",
                                                 "--duration", "1e5"]),
    Case(9, "sweep --method hb --points 1e6", "error", [*SWEEP[:-2], "--points", "1e6", "--method", "hb"],
         timeout_s=120),
    Case(9, "mass 1e300", "error", [*SWEEP, "--device", "{tmp}/d.toml"], setup=write_device("d.toml", mass_kg="1e300")),
    Case(9, "stiffness 1e300", "error", [*SWEEP, "--device", "{tmp}/d.toml"],
         setup=write_device("d.toml", stiffness_N_per_m="1e300")),
    Case(9, "damping 1e300", "error", [*SWEEP, "--device", "{tmp}/d.toml"],
         setup=write_device("d.toml", damping_N_s_per_m="1e300")),
    Case(10, "wire radius bigger than the bore", "error", ["table", "build", "--device", "{tmp}/d.toml",
                                                           "--cache-dir", "{tmp}/cache"],
         setup=write_device("d.toml", wire_radius_m="2e-3")),
    Case(10, "wire_radius_m = 0.06", "error", ["table", "build", "--device", "{tmp}/d.toml", "--cache-dir",
                                                "{tmp}/cache"], setup=write_device("d.toml", wire_radius_m="0.06")),
    Case(10, "magnet height_m = 0.05", "either", ["table", "build", "--device", "{tmp}/d.toml", "--cache-dir",
                                                   "{tmp}/cache"], setup=write_device("d.toml", height_m="0.05"),
         check=says(absent=("= 0 mN/A", "+0 mN/A", "-0 mN/A"))),
    Case(10, "table build --z-range excluding the rest offset", "either",
         ["table", "build", "--z-range", "1e-3", "3e-3", "--cache-dir", "{tmp}/cache"], check=kem_at_rest),
    Case(10, "UTF-8 BOM in a device file", "result", ["table", "build", "--device", "{tmp}/d.toml", "--cache-dir",
                                                      "{tmp}/cache"], setup=write_device("d.toml", bom=True),
         check=kem_at_rest),
    Case(11, "frequencies in kHz", "either", ["diagnose", "{tmp}/k.csv"], setup=write_sweep("k.csv", f_scale=1e-3),
         check=says("if these are kHz")),
    Case(11, "flat response, no resonance in the band", "error", ["diagnose", "{tmp}/f.csv"],
         setup=write_sweep("f.csv", flat=True)),
    Case(11, "drive of 0", "error", ["diagnose", "{tmp}/z.csv"], setup=write_sweep("z.csv", levels=(0.0, 0.02))),
    Case(11, "frequency and amplitude columns exchanged", "error", ["diagnose", "{tmp}/s.csv"],
         setup=write_sweep("s.csv", header="amplitude_m,current_rms_A,frequency_Hz,sweep"),
         check=says("exchanged")),
    Case(11, "drive and response columns exchanged", "error", ["diagnose", "{tmp}/s.csv"],
         setup=write_sweep("s.csv", header="frequency_Hz,amplitude_m,current_rms_A,sweep"), check=says("exchanged")),
    Case(11, "semicolon separators", "error", ["diagnose", "{tmp}/s.csv"], setup=write_sweep("s.csv", sep=";"),
         check=says("semicolon")),
    Case(11, "decimal commas", "error", ["diagnose", "{tmp}/s.csv"],
         setup=write_sweep("s.csv", decimal=","), check=says("decimal")),
    Case(11, "1 MHz ring-down, SNR 600", "result", ["diagnose", EX_SWEEPS, "{tmp}/rd.csv"], setup=write_ringdown_1mhz,
         check=says("selected", absent=("half-cycle extrema",)), timeout_s=900),
    Case(12, "time series without a device: CLI advice", "either", ["diagnose", "{tmp}/timeseries.csv"],
         setup=write_timeseries, check=cli_advice_named, timeout_s=900),
    Case(13, "120k-row sweep", "result", ["diagnose", "{tmp}/sweeps.csv"], setup=write_big_sweep(20_000),
         check=cause("hardening", 120.0), timeout_s=900),
    Case(14, "1M-row ring-down with spikes", "either", ["diagnose", "{tmp}/rd.csv", EX_SWEEPS],
         setup=write_ringdown_spikes, check=read_within(10.0), timeout_s=900),
]
BIG = [Case(13, "1.2M-row sweep", "result", ["diagnose", "{tmp}/sweeps.csv"], setup=write_big_sweep(200_000),
            check=cause("hardening", 60.0), timeout_s=1800)]

# ---------------------------------------------------------------------------------------------
# issue 23, input side (items 6, 14, 15, 18, 19): every name starts with "in23" (--only in23)


def write_levels(name, written, true=None, f_scale=1.0, head="", scale_m=1.0):
    """Up and down sweeps of the linear prototype (closed form, 1 % seeded noise) at the ``true``
    current levels (A rms), with ``written`` in the current column (a level in mA: 60 for 0.06)."""
    def setup(tmp: Path) -> None:
        f = np.linspace(200.0, 350.0, 31)
        rng = np.random.default_rng(7)
        rows = []
        for lw, lt in zip(written, true or written):
            a = np.array([linear_peak_m(x, lt) for x in f])
            for way, ff, aa in (("up", f, a), ("down", f[::-1], a[::-1])):
                aa = aa * (1 + 0.01 * rng.standard_normal(f.size))
                rows += [f"{x * f_scale:.9g},{lw:g},{y * scale_m:.9g},{way}" for x, y in zip(ff, aa)]
        (tmp / name).write_text(head + "frequency_Hz,current_rms_A,amplitude_m,sweep\n" + "\n".join(rows) + "\n")
    return setup


def with_cell(name, line, column, value):
    """After the setup of the sweep ``name``: one cell replaced (``line`` counted from 1, the header is 1)."""
    def setup(tmp: Path) -> None:
        write_levels(name, (0.02, 0.04, 0.06))(tmp)
        lines = (tmp / name).read_text().splitlines()
        cells = lines[line - 1].split(",")
        cells[column] = value
        lines[line - 1] = ",".join(cells)
        (tmp / name).write_text("\n".join(lines) + "\n")
    return setup


def two_names_one_file(tmp: Path) -> None:
    write_levels("s.csv", (0.02, 0.04, 0.06))(tmp)
    (tmp / "link.csv").symlink_to(tmp / "s.csv")


def copied(tmp: Path) -> None:
    write_levels("s.csv", (0.02, 0.04, 0.06))(tmp)
    shutil.copy(tmp / "s.csv", tmp / "copy.csv")


def fifo(tmp: Path) -> str | None:
    try:
        os.mkfifo(tmp / "pipe.csv")
    except (OSError, AttributeError) as exc:
        return f"cannot make a FIFO here ({exc})"
    return None


def binary_file(tmp: Path) -> None:
    (tmp / "b.csv").write_bytes(b"frequency_Hz,current_rms_A,amplitude_m\n" + bytes(range(256)) * 64)


# A child's ru_maxrss includes the memory of the process it was forked from (Linux records the old
# image's high-water mark at exec), so fwnav is started by a small launcher, not by this script,
# whose own RSS grows with the cases before it.
LAUNCHER = """
import os, sys
pid = os.fork()
if pid == 0:
    fd = os.open(os.devnull, os.O_WRONLY)
    os.dup2(fd, 1); os.dup2(fd, 2)
    os.execv(sys.argv[1], sys.argv[1:])
_, status, usage = os.wait4(pid, 0)
print(os.waitstatus_to_exitcode(status), usage.ru_utime + usage.ru_stime, usage.ru_maxrss / 1024)
"""


def bounded(cpu_s: float, rss_MB: float):
    """The command again, measured by wait4: CPU time (user + system) and peak RSS of the process.
    CPU, not wall time: the wall time of a 2-core machine shared by several jobs says little."""
    def check(run: Run) -> str | None:
        argv = [a.replace("{tmp}", str(run.tmp)) for a in ["diagnose", "/dev/zero"]]
        out = subprocess.run([sys.executable, "-c", LAUNCHER, FWNAV, *argv], capture_output=True, text=True,
                             cwd=run.tmp, check=True).stdout.split()
        cpu, rss = float(out[1]), float(out[2])
        if cpu > cpu_s or rss > rss_MB:
            return f"CPU {cpu:.2f} s, peak RSS {rss:.0f} MB (goal {cpu_s:g} s, {rss_MB:g} MB)"
        return None
    return check


def clean_warnings(run: Run) -> str | None:
    if "Warning:" in run.err or "return get_table" in run.err or ".py:" in run.err:
        return "raw Python warning lines on stderr"
    if "warning:" in run.out:
        return "a warning on stdout"
    return None if "warning:" in run.err else "no warning: line"


def api(code: str) -> list[str]:
    """argv of a Python run of ``code``: a TypeError/ValueError becomes one 'api: error:' line, exit 2."""
    wrapped = ("import sys, warnings\nwarnings.simplefilter('error')\ntry:\n"
               + "".join(f"    {line}\n" for line in code.splitlines())
               + "except (TypeError, ValueError) as e:\n"
               "    print(f'api: error: {type(e).__name__}: {e}', file=sys.stderr)\n    sys.exit(2)\n"
               "print('api: accepted')\n")
    return ["-c", wrapped]


def api_case(name: str, code: str, *words: str, setup=None) -> Case:
    return Case(19, f"in23 API {name}", "error", api(code), setup=setup, check=says(*words),
                program=sys.executable)


DEV_FILE = "{tmp}/d.toml"
SWEEP5 = ["sweep", "--device", DEV_FILE, "--current-rms", "0.02", "--f-start", "200", "--f-stop", "350", "--points",
          "5"]
MA_LEVEL = ("the 6e+04 mA rms level", "divide this level by 1000")

CASES += [
    Case(6, "in23 diagnose /dev/zero (2 s CPU, 200 MB)", "error", ["diagnose", "/dev/zero"], timeout_s=30,
         check=bounded(2.0, 200.0)),
    Case(6, "in23 diagnose a FIFO", "error", ["diagnose", "{tmp}/pipe.csv"], setup=fifo, timeout_s=30,
         check=says("not a regular file")),
    Case(6, "in23 diagnose a binary file", "error", ["diagnose", "{tmp}/b.csv"], setup=binary_file, timeout_s=30,
         check=says("binary")),
    Case(6, "in23 table build --device /dev/zero", "error", ["table", "build", "--device", "/dev/zero"], timeout_s=30,
         check=says("not a regular file")),
    Case(6, "in23 design /dev/zero", "error", ["design", "/dev/zero", "--out", "{tmp}/d"], timeout_s=30,
         check=says("not a regular file")),
    Case(14, "in23 two response_unit lines", "error", ["diagnose", "{tmp}/u.csv"],
         setup=write_levels("u.csv", (0.02, 0.04), head="# response_unit = strain\n# response_unit = V\n"),
         check=says("response_unit is declared twice", "u.csv:2")),
    Case(14, "in23 drive and response in sensor units", "result", ["diagnose", "{tmp}/u.csv"],
         setup=write_levels("u.csv", (0.02, 0.04), head="# response_unit = V\n# drive_unit = V\n"),
         check=says("gain per unit mass", absent=("N/(A·kg)", "N/(A*kg)", "mN/A"))),
    Case(14, "in23 response in sensor units, with a device", "result", ["diagnose", "{tmp}/u.csv", "--device",
                                                                       str(DEVICE)],
         setup=write_levels("u.csv", (0.02, 0.04), head="# response_unit = V\n"),
         check=says("V/(s²·A)", absent=("N/(A·kg)", "mN/A"))),
    Case(14, "in23 one level written in mA", "error", ["diagnose", "{tmp}/m.csv"],
         setup=write_levels("m.csv", (0.02, 0.04, 60), (0.02, 0.04, 0.06)),
         check=says(*MA_LEVEL, absent=("no resonance", "outside the measured band"))),
    Case(14, "in23 one level written in mA, with a device", "error", ["diagnose", "{tmp}/m.csv", "--device",
                                                                     str(DEVICE)],
         setup=write_levels("m.csv", (0.02, 0.04, 60), (0.02, 0.04, 0.06)),
         check=says("60 A", absent=("no resonance", "outside the measured band"))),
    Case(14, "in23 frequencies x1e7", "either", ["diagnose", "{tmp}/f.csv"],
         setup=write_levels("f.csv", (0.02, 0.04), f_scale=1e7),
         check=says("check the unit of the column", absent=("outside the measured band", "no resonance"))),
    Case(14, "in23 frequencies x1e7, with a device", "error", ["diagnose", "{tmp}/f.csv", "--device", str(DEVICE)],
         setup=write_levels("f.csv", (0.02, 0.04), f_scale=1e7),
         check=says("natural frequency", "times outside the band", absent=("outside the measured band",))),
    Case(15, "in23 the same file twice", "error", ["diagnose", "{tmp}/s.csv", "{tmp}/s.csv"],
         setup=write_levels("s.csv", (0.02, 0.04, 0.06)), check=says("the same file is given twice")),
    Case(15, "in23 one file under two names (a link)", "error", ["diagnose", "{tmp}/s.csv", "{tmp}/link.csv"],
         setup=two_names_one_file, check=says("the same file is given twice")),
    Case(15, "in23 a copy of a file", "error", ["diagnose", "{tmp}/s.csv", "{tmp}/copy.csv"], setup=copied,
         check=says("the same contents as")),
    Case(15, "in23 amplitude 1e308", "error", ["diagnose", "{tmp}/s.csv"], setup=with_cell("s.csv", 10, 2, "1e308"),
         check=says("s.csv:10: column 'amplitude_m'", absent=("RuntimeWarning", "encountered in"))),
    Case(15, "in23 every amplitude x1e95 (overflowed in the fit)", "error", ["diagnose", "{tmp}/s.csv"],
         setup=write_levels("s.csv", (0.02, 0.04), scale_m=1e95), check=says("column 'amplitude_m'")),
    Case(18, "in23 rest_offset_m = 0.05: warnings", "result", SWEEP5,
         setup=write_device("d.toml", rest_offset_m="0.05"), check=clean_warnings),
    Case(18, "in23 mass_kg = 1e-30", "error", SWEEP5, setup=write_device("d.toml", mass_kg="1e-30"),
         check=says("d.toml: [mechanics] mass_kg:", absent=("Mechanics(...)",))),
    Case(18, "in23 stiffness_N_per_m = 1e-20", "error", SWEEP5,
         setup=write_device("d.toml", stiffness_N_per_m="1e-20"),
         check=says("d.toml: [mechanics] stiffness_N_per_m:", absent=("Mechanics(...)", "] mass_kg"))),
    Case(18, "in23 wire_radius_m = 0.999e-3: warning on stderr", "result",
         ["table", "build", "--device", DEV_FILE, "--cache-dir", "{tmp}/cache"],
         setup=write_device("d.toml", wire_radius_m="0.999e-3"), check=clean_warnings),
    Case(18, "in23 efficiency, mass_kg = 1", "error", ["efficiency", "--device", DEV_FILE, "--current-rms", "0.02"],
         setup=write_device("d.toml", mass_kg="1"), check=says("decays", absent=("max_cycles", "max-cycles"))),
    Case(18, "in23 efficiency --frequency 1e9", "error", ["efficiency", "--current-rms", "0.02", "--frequency", "1e9"],
         check=says("decays", absent=("max_cycles", "max-cycles"))),
    api_case("parse_device('x')", "from emfield import parse_device\nparse_device('x')", "TypeError", "data"),
    api_case("read_measured_set('good.csv')",
             "from resonator.diagnosis.measured import read_measured_set\nread_measured_set('s.csv')",
             "TypeError", "paths", setup=write_levels("s.csv", (0.02, 0.04))),
    api_case("get_table(str)", "from emfield import get_table\nget_table(str)", "TypeError", "device"),
    api_case("diagnose(None, ...)", "from resonator.diagnosis.diagnose import diagnose\ndiagnose(None, None)",
             "TypeError", "data"),
    api_case("diagnose(data, 'dev.toml')",
             "from resonator.diagnosis.measured import read_measured_set\n"
             "from resonator.diagnosis.diagnose import diagnose\n"
             "diagnose(read_measured_set(['s.csv']), 'dev.toml')", "TypeError", "device",
             setup=write_levels("s.csv", (0.02, 0.04))),
    api_case("parse_space([])", "from fwnav.design.space import parse_space\nparse_space([])", "TypeError", "data"),
    api_case("coil_resistance_ohm('coil')", "from emfield import coil_resistance_ohm\ncoil_resistance_ohm('coil')",
             "TypeError", "coil"),
    api_case("simulate(duration_s=True)",
             "from emfield import paper_prototype\nfrom resonator import CurrentSine, Model, simulate\n"
             "model = Model.from_device(paper_prototype(), coupling='constant')\n"
             "simulate(model, CurrentSine(0.02, 268.0), duration_s=True)", "TypeError", "duration_s"),
    api_case("Device(magnet='x')", "from emfield import Device\nDevice(magnet='x')", "TypeError", "magnet"),
]



# ---------------------------------------------------------------------------------------------
# issue 23, items 1-5, 7-9, 16, 17: output folders, resource bounds, interrupts, integrity
# (names start with "23-out": `--only 23-out` runs this block)

USER_BYTES = b"the user's own notes \x00\xff\n"
SMALL_SPACE = """
[space]
wire_radius_m = [40e-6, 60e-6, 80e-6]
turns_per_layer = [4, 8]
layers = [1, 2]
material = ["copper", "aluminium"]

[outputs]
map_variables = ["wire_radius_m", "turns_per_layer"]
"""
DESIGN_SRC = ROOT / "src" / "fwnav" / "design" / "data" / "default_space.toml"


def folder_with(name: str | None = None, folder: str = "D", space: str | None = None):
    """A folder with the user's important.txt (and a sweep, or a space file, named ``name``)."""
    def setup(tmp: Path) -> None:
        d = tmp / folder
        d.mkdir()
        (d / "important.txt").write_bytes(USER_BYTES)
        if space is not None:
            (d / name).write_text(space)
        elif name is not None:
            write_sweep(name)(tmp)
            (tmp / name).replace(d / name)
    return setup


def snapshot_kept(folder: str = "D", must: tuple[str, ...] = ()):
    """Every file in the folder before the run is still there, byte for byte; ``must`` were written."""
    def check(run: Run) -> str | None:
        d = run.tmp / folder
        if (d / "important.txt").read_bytes() != USER_BYTES:
            return "important.txt changed or removed"
        for name in d.iterdir():
            if name.suffix == ".csv" and not name.read_text().startswith("frequency_Hz"):
                return f"{name.name} overwritten"
        missing = [m for m in must if not (d / m).exists()]
        return f"not written: {missing}" if missing else None
    return check


def no_path(name: str):
    def check(run: Run) -> str | None:
        return f"{name} was created" if (run.tmp / name).exists() else None
    return check


def quick(budget_s: float, then=None):
    """Refused before the work: at most ``budget_s`` of CPU time (as :func:`bounded`, CPU and not wall
    time, which a loaded machine stretches)."""
    def check(run: Run) -> str | None:
        if run.cpu_s > budget_s:
            return f"took {run.cpu_s:.1f} s of CPU (goal {budget_s:g} s: before the work)"
        return then(run) if then else None
    return check


def write_space(name: str, text: str):
    def setup(tmp: Path) -> None:
        (tmp / name).write_text(text)
    return setup


def space_and_tmpfs(tmp: Path) -> str | None:
    (tmp / "s.toml").write_text(SMALL_SPACE)
    return mount_tmpfs(tmp)


def big_space(tmp: Path) -> None:
    """The bundled space with polarization_T varied over 10 values (181 440 designs)."""
    text = DESIGN_SRC.read_text(encoding="utf-8")
    text = re.sub(r"^polarization_T = .*$", "", text, flags=re.M)
    text = text.replace("[space]\n", "[space]\npolarization_T = {min = 1.0, max = 1.45, n = 10}\n", 1)
    (tmp / "big.toml").write_text(text)


def interrupted_cleanly(run: Run) -> str | None:
    if "SystemError" in run.err or "CPUDispatcher" in run.err:
        return "SystemError from a numba dispatcher"
    if run.rc != 130:
        return f"exit {run.rc}, expected 130"
    lines = [ln for ln in run.err.splitlines() if ln.strip()]
    return None if lines and lines[-1] == "fwnav: interrupted" else f"last line {lines[-1:]!r}"


def edited_chunk(tmp: Path) -> None:
    (tmp / "s.toml").write_text(SMALL_SPACE)
    subprocess.run([FWNAV, "-q", "design", str(tmp / "s.toml"), "--out", str(tmp / "d"), "--workers", "0",
                    "--no-recheck"], check=True, capture_output=True, env={**os.environ, "FWNAV_CACHE": str(tmp / "cache")})
    chunk = tmp / "d" / "chunks" / "chunk_000000.csv"
    lines = chunk.read_text().split("\n")
    col = lines[1].split(",").index("eta_e")
    row = lines[2].split(",")
    row[col] = "0.95"
    lines[2] = ",".join(row)
    chunk.write_text("\n".join(lines))


def rekeyed_cache(rekey: bool):
    """k_em x10 with arrays_sha256 recomputed (and, with rekey, the geometry key too)."""
    def setup(tmp: Path) -> None:
        import glob

        import h5py

        from emfield import cache as c

        cache = tmp / "cache"
        subprocess.run([FWNAV, "-q", "table", "build", "--cache-dir", str(cache)], check=True, capture_output=True)
        path = sorted(glob.glob(str(cache / "kem_*.h5")))[0]
        with h5py.File(path, "r+") as f:
            f["kem_N_per_A"][...] = 10 * f["kem_N_per_A"][...]
            checksum = c.arrays_checksum(*(f[n][()] for n in c.DATASETS))
            f.attrs[c.CHECKSUM_ATTR] = checksum
            if rekey:
                f.attrs[c.KEY_ATTR] = c.geometry_key({k: c._attr(v) for k, v in f.attrs.items()}, checksum)
    return setup


HOLDER = """
import os, sys, time
from filelock import FileLock
lock = FileLock(sys.argv[1])
lock.acquire()
open(sys.argv[1] + ".pid", "w").write(f"{os.getpid()}\\n")
open(sys.argv[2], "w").write(f"{os.getpid()}\\n")
time.sleep(float(sys.argv[3]))
lock.release()
"""


def held_lock(tmp: Path) -> str | None:
    """Another process holds the default table's lock for 20 s (and says so, as fwnav does): longer than
    fwnav's start-up on a loaded machine, so the 2 s notice is due before the lock is free."""
    cache = tmp / "cache"
    cache.mkdir()
    ready = tmp / "holder.pid"
    subprocess.Popen([sys.executable, "-c", HOLDER, str(cache / f"kem_{DEFAULT_IDENTITY}.h5.lock"), str(ready), "20"],
                     stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    for _ in range(200):
        if ready.exists() and ready.read_text().strip():
            return None
        time.sleep(0.05)
    return "the lock holder did not start"


def waited_with_pid(run: Run) -> str | None:
    pid = (run.tmp / "holder.pid").read_text().strip()
    want = f"waiting for another fwnav building the same table (pid {pid})"
    if want not in run.err:
        return f"does not say {want!r}"
    return kem_at_rest(run)


FINE_NSGA2 = """
[space]
wire_radius_m = {min = 20e-6, max = 80e-6, n = 10000}
magnet_height_m = {min = 0.3e-3, max = 1.0e-3, n = 10000}
coil_gap_m = {min = 0.25e-3, max = 0.4e-3, n = 10000}

[search]
method = "nsga2"
population = 40
generations = 10

[outputs]
map_variables = ["wire_radius_m", "magnet_height_m"]
"""


def design_outputs(folder: str, budget_s: float):
    def check(run: Run) -> str | None:
        if run.cpu_s > budget_s:
            return f"took {run.cpu_s:.0f} s of CPU (goal {budget_s:g} s)"
        missing = [n for n in ("designs.csv", "eta_map.png", "design.html") if not (run.tmp / folder / n).is_file()]
        return f"not written: {missing}" if missing else None
    return check


DESIGN_SMALL = ["design", "{tmp}/s.toml", "--workers", "0", "--no-recheck"]

OUTPUT_CASES = [
    Case(1, "23-out diagnose D/data.csv --report D", "error", ["diagnose", "{tmp}/D/data.csv", "--report", "{tmp}/D"],
         setup=folder_with("data.csv"), check=quick(10.0, snapshot_kept())),
    Case(1, "23-out reproduce --data D/x.csv --out D", "error", ["reproduce", "--data", "{tmp}/D/x.csv", "--out",
                                                                "{tmp}/D"],
         setup=folder_with("x.csv"), check=quick(10.0, snapshot_kept())),
    Case(1, "23-out diagnose --report D keeps the user's file", "result",
         ["diagnose", EX_SWEEPS, "--report", "{tmp}/D"], setup=folder_with(), check=snapshot_kept(must=("index.html",)),
         timeout_s=900),
    Case(1, "23-out reproduce --out D keeps the user's file", "result", ["reproduce", "--out", "{tmp}/D"],
         setup=folder_with(), check=snapshot_kept(must=("report.html", "summary.json")), timeout_s=1200),
    Case(2, "23-out diagnose --json X --report X", "error",
         ["diagnose", EX_SWEEPS, "--json", "{tmp}/x.json", "--report", "{tmp}/x.json"], check=quick(10.0, no_path("x.json"))),
    Case(3, "23-out design D/best.toml --out D", "error", ["design", "{tmp}/D/best.toml", "--out", "{tmp}/D",
                                                          "--workers", "0"],
         setup=folder_with("best.toml", space=SMALL_SPACE), check=quick(10.0, unchanged("D/best.toml", "\n[space]"))),
    Case(4, "23-out diagnose --report . with the data in .", "error", ["diagnose", "{tmp}/s.csv", "--report", "."],
         setup=write_sweep("s.csv"), check=quick(10.0, unchanged("s.csv", "frequency_Hz"))),
    Case(4, "23-out diagnose --report . (data elsewhere)", "result", ["diagnose", EX_SWEEPS, "--report", "."],
         check=lambda run: None if (run.tmp / "index.html").is_file() else "no index.html in .", timeout_s=900),
    Case(5, "23-out design --out /proc/x/d", "error", [*DESIGN_SMALL, "--out", "/proc/x/d"],
         setup=write_space("s.toml", SMALL_SPACE)),
    Case(5, "23-out design --out on a full 1 MiB tmpfs", "error", [*DESIGN_SMALL, "--out", "{tmp}/full/d"],
         setup=space_and_tmpfs),
    Case(5, "23-out table list >&- (stdout closed)", "error", ["table", "list"], stdout="closed"),
    Case(5, "23-out table list > /dev/full", "error", ["table", "list"], stdout="/dev/full"),
    Case(5, "23-out design --out a/b/c", "error", [*DESIGN_SMALL, "--out", "{tmp}/a/b/c"],
         setup=write_space("s.toml", SMALL_SPACE), check=no_path("a")),
    Case(7, "23-out design with a range of n = 1e9", "error", ["design", "{tmp}/s.toml", "--out", "{tmp}/d"],
         setup=write_space("s.toml", "[space]\npolarization_T = {min = 1.0, max = 1.45, n = 1000000000}\n"),
         check=quick(10.0, no_path("d"))),
    Case(8, "23-out nsga2 over three n = 10000 ranges (eta map)", "result",
         ["design", "{tmp}/s.toml", "--out", "{tmp}/d", "--workers", "0", "--no-recheck"],
         setup=write_space("s.toml", FINE_NSGA2), check=design_outputs("d", 120.0), timeout_s=300),
    Case(9, "23-out table build while another holds the lock", "result",
         ["table", "build", "--cache-dir", "{tmp}/cache"], setup=held_lock, check=waited_with_pid, timeout_s=120),
    *[Case(16, f"23-out Ctrl-C {t:g} s into design big.toml --workers 0", "either",
           ["design", "{tmp}/big.toml", "--out", "{tmp}/d", "--workers", "0"], setup=big_space,
           check=interrupted_cleanly, interrupt_after_s=t) for t in (8.0, 11.5, 14.0)],
    Case(17, "23-out hand-edited eta_e in a chunk, resumed", "error", [*DESIGN_SMALL, "--out", "{tmp}/d"],
         setup=edited_chunk, check=says("sha256")),
    Case(17, "23-out cache k_em x10, arrays_sha256 recomputed", "result",
         ["table", "build", "--cache-dir", "{tmp}/cache"], setup=rekeyed_cache(False), check=tampered_rebuilt),
    Case(17, "23-out cache k_em x10, checksum and geometry key recomputed", "result",
         ["table", "build", "--cache-dir", "{tmp}/cache"], setup=rekeyed_cache(True), check=tampered_rebuilt),
]
CASES += OUTPUT_CASES


# ---------------------------------------------------------------------------------------------
# issue 23, items 10-13: numbers that contradict themselves (names start with "num23": --only num23)

PROTO_M, PROTO_K, PROTO_R = 6.78e-6, 19.1, 0.00085     # the linear paper prototype (linear_peak_m)


def write_decay(name, noise_rel=0.005, seed=0, clip_m=None, gap_s=None, t_scale=1.0):
    """A free decay of the linear prototype from 50 µm (closed form, seeded noise), sampled at
    20 kHz for 0.1 s; optionally clipped, with a stretch of time left out, or time_s rescaled."""
    def setup(tmp: Path) -> None:
        write_sweep("s.csv")(tmp)
        rng = np.random.default_rng(seed)
        wn = math.sqrt(PROTO_K / PROTO_M)
        zeta = PROTO_R / (2 * PROTO_M * wn)
        t = np.arange(2000) / 2e4
        x = 50e-6 * np.exp(-zeta * wn * t) * np.cos(wn * math.sqrt(1 - zeta ** 2) * t)
        x += noise_rel * 50e-6 * rng.standard_normal(t.size)
        if clip_m is not None:
            x = np.clip(x, -clip_m, clip_m)
        if gap_s is not None:
            keep = ~((t > gap_s[0]) & (t < gap_s[1]))
            t, x = t[keep], x[keep]
        (tmp / name).write_text("time_s,displacement_m\n" + "\n".join(f"{a * t_scale:.7f},{b:.6e}"
                                                                     for a, b in zip(t, x)) + "\n")
    return setup


def write_static(name, noise_rel=0.0, flat=False, points=41):
    """Sweeps plus a static curve of the linear prototype's spring (F = k·z), exact or with noise."""
    def setup(tmp: Path) -> None:
        write_sweep("s.csv")(tmp)
        z = np.linspace(-40e-6, 40e-6, points)
        f = PROTO_K * z * (1 + noise_rel * np.random.default_rng(3).standard_normal(points))
        if flat:
            z = np.full(points, 1e-5)
        (tmp / name).write_text("displacement_m,force_N\n" + "\n".join(f"{a:.6e},{b:.6e}" for a, b in zip(z, f))
                                + "\n")
    return setup


def sigmas_below(limit: float, *absent: str, then=None):
    """No σ count above ``limit`` (a count above 1e6 is a bug, never a finding), none of ``absent``,
    and ``then``'s check."""
    def check(run: Run) -> str | None:
        text = run.out + run.err
        big = [float(v) for v in re.findall(r"([0-9.]+(?:e[+-]?[0-9]+)?) σ", text) if float(v) > limit]
        bad = [w for w in absent if w in text]
        if big or bad:
            return f"σ counts {big[:3]}" if big else f"says {bad}"
        return then(run) if then else None
    return check


def gapped_timeseries(tmp: Path) -> None:
    """make_case's time series (with its device) with 14 % of its samples left out in gaps of 9."""
    from resonator.diagnosis.synthetic import make_case

    make_case(5, ("cubic_stiffness:hardening",), tmp, kinds=("sweeps", "timeseries"), with_device=True)
    lines = (tmp / "timeseries.csv").read_text().splitlines()
    head = [ln for ln in lines if ln.startswith("#")] + [next(ln for ln in lines if not ln.startswith("#"))]
    rows = lines[len(head):]
    keep = np.ones(len(rows), dtype=bool)
    for s0 in np.random.default_rng(0).permutation(np.arange(20, len(rows) - 20, 12)):
        if (~keep).mean() >= 0.14:
            break
        if keep[s0 - 12:s0 + 22].all():
            keep[s0:s0 + 9] = False
    (tmp / "timeseries.csv").write_text("\n".join(head + [r for r, k in zip(rows, keep) if k]) + "\n")


def own_simulation(tmp: Path) -> None:
    """Two levels of fwnav's own noise-free time-domain sweep, as the diagnosis reads them."""
    rows = []
    for level in ("0.02", "0.04"):
        out = tmp / f"sim{level}.csv"
        subprocess.run([FWNAV, "sweep", "--current-rms", level, "--f-start", "200", "--f-stop", "350", "--points",
                        "31", "--out", str(out)], check=True, capture_output=True, env={**os.environ,
                                                                                       "FWNAV_CACHE": str(tmp / "cache")})
        lines = [ln for ln in out.read_text().splitlines() if ln and not ln.startswith("#")]
        if not rows:
            rows.append(lines[0])
        rows += lines[1:]
        out.unlink()
    (tmp / "own.csv").write_text("\n".join(rows) + "\n")


S_CSV = "{tmp}/s.csv"
CASES += [
    Case(10, "num23 an exactly linear static curve", "result", ["diagnose", S_CSV, "{tmp}/st.csv"],
         setup=write_static("st.csv"), check=sigmas_below(1e6, "inadequate", then=says("selected: nothing"))),
    Case(10, "num23 a 21-point static curve with 1 % noise", "result", ["diagnose", S_CSV, "{tmp}/st.csv"],
         setup=write_static("st.csv", noise_rel=0.01, points=21),
         check=sigmas_below(1e6, then=says("selected: nothing"))),
    Case(10, "num23 a static curve that never moves", "error", ["diagnose", S_CSV, "{tmp}/st.csv"],
         setup=write_static("st.csv", flat=True), check=says("never changes")),
    Case(11, "num23 ring-down: a pure exponential", "result", ["diagnose", S_CSV, "{tmp}/rd.csv"],
         setup=write_decay("rd.csv"), check=says("selected: nothing", absent=("decays faster at large amplitude",))),
    Case(11, "num23 ring-down clipped at ±30 µm", "result", ["diagnose", S_CSV, "{tmp}/rd.csv"],
         setup=write_decay("rd.csv", clip_m=30e-6),
         check=says("warning:", "clipped at", "selected: nothing", absent=("quadratic damping fits",))),
    Case(11, "num23 ring-down with a 10 ms gap in time", "result", ["diagnose", S_CSV, "{tmp}/rd.csv"],
         setup=write_decay("rd.csv", gap_s=(0.02, 0.03)),
         check=says("gap(s) in time", "selected: nothing", absent=("outlier",))),
    Case(11, "num23 ring-down with time_s in ms (30 s budget)", "error", ["diagnose", S_CSV, "{tmp}/rd.csv"],
         setup=write_decay("rd.csv", t_scale=1e3), check=quick(30.0, says("time_s looks like milliseconds"))),
    Case(12, "num23 time series with 14 % of the samples missing", "result",
         ["diagnose", "{tmp}/timeseries.csv", "--device", "{tmp}/device.toml"],
         setup=gapped_timeseries, check=says("hardening", "are missing in"), timeout_s=900),
    Case(13, "num23 fwnav's own noise-free sweeps", "result", ["diagnose", "{tmp}/own.csv"], setup=own_simulation,
         check=says(absent=("a jump (",)), timeout_s=900),
]


def run_case(case: Case, root: Path) -> tuple[str, str, float]:
    try:
        return _run_case(case, root)
    finally:
        while MOUNTS:                    # the mounts a setup made end with its case
            subprocess.run(["umount", str(MOUNTS.pop())], capture_output=True)


def _newest_mtime(folder: Path) -> float:
    """The newest modification time of FOLDER and anything in it (a rename into a folder updates its own)."""
    return max(p.stat().st_mtime for p in [folder, *folder.rglob("*")])


def _run_case(case: Case, root: Path) -> tuple[str, str, float]:
    tmp = Path(tempfile.mkdtemp(prefix="case-", dir=root))
    why = case.setup(tmp) if case.setup else None
    if why:
        return "not run", why, 0.0
    argv = [a.replace("{tmp}", str(tmp)) for a in case.argv]
    env = {**os.environ, "FWNAV_CACHE": str(tmp / "cache"), **case.env}
    if "--cache-dir" not in argv and case.item not in (6,):
        env["FWNAV_CACHE"] = str(root / "shared-cache")
    t0, cpu0 = time.perf_counter(), _children_cpu_s()
    stdout, preexec = subprocess.PIPE, None
    if case.stdout == "closed":
        preexec = lambda: os.close(1)  # noqa: E731 - the child starts with stdout closed (`>&-`)
    elif case.stdout is not None:
        stdout = open(case.stdout, "w")
    proc = subprocess.Popen([case.program or FWNAV, *argv], cwd=tmp, env=env, stdout=stdout, stderr=subprocess.PIPE,
                            text=True, preexec_fn=preexec)
    try:
        if case.interrupt_after_s is not None:
            try:
                out, err = proc.communicate(timeout=case.interrupt_after_s)
                if proc.returncode == 0:
                    # the command ended before the Ctrl-C was due (a fast machine): nothing was interrupted
                    return ("not run", f"finished in {time.perf_counter() - t0:.1f} s, before the Ctrl-C at "
                            f"{case.interrupt_after_s:g} s", time.perf_counter() - t0)
            except subprocess.TimeoutExpired:
                signalled = time.time()
                proc.send_signal(signal.SIGINT)
                out, err = proc.communicate(timeout=120)
                if proc.returncode == 0 and _newest_mtime(tmp) <= signalled:
                    # every file was written before the Ctrl-C: it landed in the interpreter's exit,
                    # which fwnav ignores (a finished run is not reported as interrupted)
                    return ("not run", f"finished (every file written) before the Ctrl-C at "
                            f"{case.interrupt_after_s:g} s; exit 0 from the interpreter's exit",
                            time.perf_counter() - t0)
        else:
            out, err = proc.communicate(timeout=case.timeout_s)
        rc = proc.returncode
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate()
        return "misbehaved", f"no end within {case.timeout_s:g} s", time.perf_counter() - t0
    finally:
        if stdout is not subprocess.PIPE:
            stdout.close()
    out = out or ""
    run = Run(rc, out, err, time.perf_counter() - t0, tmp, _children_cpu_s() - cpu0)
    verdict, why = classify(case, run)
    return verdict, why, run.seconds


def classify(case: Case, run: Run) -> tuple[str, str]:
    if "Traceback" in run.err or "Segmentation" in run.err:
        return "misbehaved", f"traceback (exit {run.rc})"
    errors = [line for line in run.err.splitlines() if ": error:" in line]
    extra = case.check(run) if case.check else None
    if case.interrupt_after_s is not None:
        return ("correct", f"interrupted, exit {run.rc}") if extra is None else ("misbehaved", f"exit {run.rc}: {extra}")
    if run.rc == 2:
        if len(errors) != 1:
            return "misbehaved", f"exit 2 with {len(errors)} error lines"
        if case.expect == "result":
            return "misbehaved", "refused: " + errors[0][:140]
        if extra and case.expect == "error":
            return "misbehaved", extra + ": " + errors[0][:100]
        return "clear error", errors[0][:160]
    if run.rc in (0, 3):
        if case.expect == "error":
            return "misbehaved", f"accepted (exit {run.rc})" + (f"; {extra}" if extra else "")
        return ("correct", f"exit {run.rc}") if extra is None else ("misbehaved", extra)
    return "misbehaved", f"exit {run.rc}: " + (errors[0][:120] if errors else run.err.strip()[-120:])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--big", action="store_true", help="also the 1.2M-row sweep")
    ap.add_argument("--only", help="run the cases whose name contains this word")
    ap.add_argument("--json", type=Path, help="write the table as JSON")
    args = ap.parse_args(argv)
    cases = CASES + (BIG if args.big else [])
    if args.only:
        cases = [c for c in cases if args.only.lower() in c.name.lower()]
    rows = []
    with tempfile.TemporaryDirectory(prefix="fwnav-faults-") as root:
        for c in cases:
            verdict, why, secs = run_case(c, Path(root))
            rows.append({"item": c.item, "case": c.name, "verdict": verdict, "seconds": round(secs, 1), "detail": why})
            print(f"{c.item:>2}  {c.name:<50} {verdict:<12} {secs:6.1f} s  {why}", flush=True)
    counts = {v: sum(r["verdict"] == v for r in rows) for v in ("clear error", "correct", "misbehaved", "not run")}
    print(f"\ntried {len(rows)}: {counts['clear error']} clear error, {counts['correct']} correct result, "
          f"{counts['misbehaved']} misbehaved, {counts['not run']} not run")
    if args.json:
        args.json.write_text(json.dumps({"rows": rows, "counts": counts}, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
