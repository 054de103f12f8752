"""Diagnose a user's measured sweep CSV: what the linear model gets wrong, the cause, the gain.

With CSV arguments it diagnoses those files (schema: docs/measured-data.md). Without arguments it
first writes a demo file — SYNTHETIC data, simulated here from the paper prototype with a hidden
hardening cubic spring plus 2 % noise — and diagnoses that, so the script runs as written.

Run:  python examples/diagnose_csv.py [DATA.csv ...] [--device DEVICE.toml] [--out OUT_DIR]
"""

import argparse
import json
from pathlib import Path

import numpy as np

from emfield import get_table, load_device
from resonator.diagnosis.diagnose import diagnose
from resonator.diagnosis.measured import read_measured_set
from resonator.model import Model
from resonator.steady import sweep


def write_demo_csv(path: Path, device) -> Path:
    """Synthetic sweeps (3 levels, up and down) with a hidden k_nl = 126e6 N/m³ and 2 % noise."""
    model = Model.from_device(device, table=get_table(device), coupling="constant",
                              cubic_stiffness_N_per_m3=126e6)
    rng = np.random.default_rng(2024)  # seeded: the demo is reproducible
    lines = ["# SYNTHETIC demo data written by examples/diagnose_csv.py (hidden effect: cubic stiffness)",
             "frequency_Hz,current_rms_A,amplitude_m,sweep"]
    for current_rms_A in (0.03, 0.055, 0.08):
        f_Hz = np.linspace(240.0, 320.0, 25)
        sw = sweep(model, f_Hz, [current_rms_A], "both", method="hb")
        for k, d in enumerate(sw.directions):   # rows in measurement order: down from the top
            order = slice(None) if d == "up" else slice(None, None, -1)
            for f, a in zip(f_Hz[order], sw.amplitude_m[0, k][order]):
                lines.append(f"{f:.3f},{current_rms_A},{a * (1.0 + 0.02 * rng.standard_normal()):.6e},{d}")
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


ap = argparse.ArgumentParser(description="diagnose measured sweep CSV files")
ap.add_argument("data", nargs="*", type=Path, help="CSV files (default: a synthetic demo file)")
ap.add_argument("--device", type=Path, default=None, help="device TOML (default: the paper prototype)")
ap.add_argument("--out", type=Path, default=Path("example_output"), help="output folder")
args = ap.parse_args()
args.out.mkdir(parents=True, exist_ok=True)
device = load_device(args.device)
paths = args.data or [write_demo_csv(args.out / "demo_sweeps_synthetic.csv", device)]

data = read_measured_set(paths, device)          # validates; warnings name file/line/reason
result = diagnose(data, device)

files = ", ".join(f"{d['path']} ({d['kind']}, {d['rows']} rows)" for d in result.data)
print(f"data: {files}")
print("what the linear model gets wrong:")
for d in result.discrepancies:
    if d["significant"]:
        print(f"  - {d['text']}")
print(f"selected: {result.selected or ['nothing: the linear model is adequate']}")
print(f"held-out gain: {result.gain:.1f}x  (per level: "
      + ", ".join(f"{lv} {g:.1f}x" for lv, g in zip(result.levels, result.gain_per_level)) + ")")
for name, p in result.selected_candidate.params.items():
    print(f"  {name} = {p['value']:.4g} ± {p['uncertainty']:.2g} {p['unit']}")
print(f"cause: {result.cause}")
out_json = args.out / "diagnosis.json"
out_json.write_text(result.to_json(), encoding="utf-8")
print(f"wrote {out_json}")
