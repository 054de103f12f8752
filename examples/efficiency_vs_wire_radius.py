"""Efficiency versus wire radius: the paper's 8-turn coil wound from thinner or thicker wire.

For each wire radius: the coil resistance from the wire length, the per-turn k_em(s) table (a
thicker wire spreads the turns over a taller coil, which changes k_em at the rest position), then
the steady state at the resonance under 60 mA rms and the cycle-mean powers of the Bond Graph
elements: input P_a = <U i>, Joule loss <R_b i²>, converted power P_m = <k_em ż i>, and the
electromagnetic efficiency η_e = P_m / P_a (the paper's main loss, Section V).

Run:  python examples/efficiency_vs_wire_radius.py [OUT_DIR]     (default OUT_DIR: example_output/)
"""

import sys
from pathlib import Path

import numpy as np

from emfield import Coil, Device, coil_resistance_ohm, get_table, paper_prototype
from resonator.model import Model
from resonator.steady import sweep

CURRENT_RMS_A = 0.06
WIRE_RADII_M = (25e-6, 40e-6, 60e-6, 80e-6, 100e-6)

out = Path(sys.argv[1] if len(sys.argv) > 1 else "example_output")
out.mkdir(parents=True, exist_ok=True)
paper = paper_prototype()

rows = []
print(f"{'wire radius':>12} {'R_b':>9} {'k_em(rest)':>11} {'P_a':>9} {'Joule':>9} {'P_m':>9} {'eta_e':>7}")
for a in WIRE_RADII_M:
    coil = Coil(inner_radius_m=paper.coil.inner_radius_m, wire_radius_m=a, turns=8, layers=1)
    device = Device(magnet=paper.magnet, coil=coil, mechanics=paper.mechanics, source=f"wire radius {a:g} m")
    model = Model.from_device(device, table=get_table(device), coupling="table")
    f1 = model.natural_frequency_Hz
    res = sweep(model, [f1], [CURRENT_RMS_A], direction="up")
    p = {k: float(v[0, 0, 0]) for k, v in res.power_W.items()}
    eta_e = p["mgy"] / p["source"]
    rows.append({"wire_radius_um": a * 1e6, "resistance_mOhm": coil_resistance_ohm(coil) * 1e3,
                 "kem_rest_mN_per_A": model.kem_rest_N_per_A * 1e3, "frequency_Hz": f1,
                 "amplitude_um": float(res.amplitude_m[0, 0, 0]) * 1e6, "P_a_uW": p["source"] * 1e6,
                 "joule_uW": p["joule"] * 1e6, "P_m_uW": p["mgy"] * 1e6, "eta_e_pct": 100 * eta_e})
    r = rows[-1]
    print(f"{r['wire_radius_um']:9.0f} µm {r['resistance_mOhm']:6.1f} mΩ {r['kem_rest_mN_per_A']:7.3f} mN/A "
          f"{r['P_a_uW']:6.1f} µW {r['joule_uW']:6.1f} µW {r['P_m_uW']:6.2f} µW {r['eta_e_pct']:5.2f} %")

with open(out / "efficiency_vs_wire_radius.csv", "w", encoding="utf-8") as fh:
    fh.write(",".join(rows[0]) + "\n")
    for r in rows:
        fh.write(",".join(repr(float(v)) for v in r.values()) + "\n")

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

fig, ax = plt.subplots(figsize=(6.4, 3.6), layout="constrained")
ax.plot([r["wire_radius_um"] for r in rows], [r["eta_e_pct"] for r in rows], "o-")
ax.set_xlabel("wire radius [µm]")
ax.set_ylabel("electromagnetic efficiency η_e [%]")
ax.set_title(f"8-turn coil at the resonance, {CURRENT_RMS_A * 1e3:.0f} mA rms")
fig.savefig(out / "efficiency_vs_wire_radius.png", dpi=100)
print(f"wrote {out / 'efficiency_vs_wire_radius.csv'} and {out / 'efficiency_vs_wire_radius.png'}")
