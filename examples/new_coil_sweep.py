"""New coil geometry -> k_em table -> frequency sweep (library calls only).

A two-layer, 16-turn coil of 40 µm wire around the paper's magnet, on the paper's resonator with
the Duffing term of Section IV: build (or load from the cache) its k_em(s) table, compare it with
the prototype's at the rest position, and sweep up and down through the resonance at 30 mA rms by
harmonic balance. Writes the sweep in the measured-data CSV schema and a figure.

Run:  python examples/new_coil_sweep.py [OUT_DIR]      (default OUT_DIR: example_output/)
"""

import sys
from pathlib import Path

import numpy as np

from emfield import Coil, Device, get_table, paper_prototype
from resonator.model import Model
from resonator.steady import sweep

CURRENT_RMS_A = 0.03  # the new coil has about twice the prototype's k_em
KNL_N_PER_M3 = 126e6  # the paper's Duffing stiffness (Section IV)

out = Path(sys.argv[1] if len(sys.argv) > 1 else "example_output")
out.mkdir(parents=True, exist_ok=True)

paper = paper_prototype()
coil = Coil(inner_radius_m=1.0e-3, wire_radius_m=40e-6, turns=16, layers=2)  # resistance from the wire
device = Device(magnet=paper.magnet, coil=coil, mechanics=paper.mechanics, source="examples/new_coil_sweep.py")

table = get_table(device)                                   # per-turn k_em(s), cached in HDF5
rest = device.mechanics.rest_offset_m
s_peak, kem_peak = table.peak()
print(f"k_em table: {table.points} points, file {table.path}")
print(f"  peak |k_em| = {abs(kem_peak) * 1e3:.3f} mN/A at s = {s_peak * 1e3:.3f} mm")
print(f"  at rest (s = {rest * 1e3:.2f} mm): {table.kem_at(rest) * 1e3:.3f} mN/A "
      f"(prototype: {get_table(paper).kem_at(rest) * 1e3:.3f} mN/A)")

model = Model.from_device(device, table=table, coupling="table", cubic_stiffness_N_per_m3=KNL_N_PER_M3)
print(f"  R_b = {model.resistance_ohm * 1e3:.1f} mOhm, f1 = {model.natural_frequency_Hz:.1f} Hz")

freq = np.linspace(200.0, 350.0, 301)
result = sweep(model, freq, [CURRENT_RMS_A], "both", method="hb")  # branch-following harmonic balance
if result.status != "ok":
    sys.exit(f"sweep failed: {result.message}")
for k, d in enumerate(result.directions):
    amp = result.amplitude_m[0, k]
    i = int(np.nanargmax(amp))
    jumps = freq[result.fold_passed[0, k]]
    print(f"  {d:4s} sweep: peak {amp[i] * 1e6:.1f} µm at {freq[i]:.1f} Hz; "
          f"jumps at {', '.join(f'{f:.1f}' for f in (jumps if d == 'up' else jumps[::-1])) or 'none'} Hz")
result.to_csv(out / "new_coil_sweep.csv")

import matplotlib  # noqa: E402  (plotting is the last, optional step)

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

fig, ax = plt.subplots(figsize=(6.4, 3.8), layout="constrained")
for k, (d, style) in enumerate(zip(result.directions, ("-", "--"))):
    ax.plot(freq, result.amplitude_m[0, k] * 1e6, style, label=f"{d} sweep")
ax.set_xlabel("drive frequency [Hz]")
ax.set_ylabel("displacement amplitude [µm]")
ax.set_title(f"16-turn, 2-layer coil, {CURRENT_RMS_A * 1e3:.0f} mA rms, k_nl = {KNL_N_PER_M3:.3g} N/m³")
ax.legend()
fig.savefig(out / "new_coil_sweep.png", dpi=100)
print(f"wrote {out / 'new_coil_sweep.csv'} and {out / 'new_coil_sweep.png'}")
