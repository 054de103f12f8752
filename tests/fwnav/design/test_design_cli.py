"""`fwnav design` end to end on a small space: every output written, readable, and consistent."""

from __future__ import annotations

import csv
import json

import pytest

from emfield import load_device
from fwnav.cli import main

SPACE = """
[space]
wire_radius_m = [40e-6, 60e-6, 80e-6]
turns_per_layer = [4, 8]
layers = [1, 2]
material = ["copper", "aluminium"]

[target]
frequency_Hz = 267.0
amplitude_m = 100e-6
mechanical_damping_N_s_per_m = 0.00085
structure_mass_kg = 0.15e-6

[constraints]
actuator_mass_kg_max = 12.1e-6
current_rms_A_max = 0.2
voltage_rms_V_max = 1.0
current_density_A_per_m2_max = 3e7
kem_stroke_fraction_min = 0.9

[outputs]
map_variables = ["wire_radius_m", "turns_per_layer"]
"""


@pytest.mark.slow
def test_design_writes_every_output_and_rechecks_the_winner(tmp_path, capsys):
    space = tmp_path / "space.toml"
    space.write_text(SPACE, encoding="utf-8")
    out = tmp_path / "d"
    assert main(["design", str(space), "--out", str(out), "--workers", "0"]) == 0
    printed = capsys.readouterr().out
    assert "24 designs" in printed and "re-check" in printed
    assert " uW" not in printed and "e+0" not in printed   # input powers in the prefix of their size (µW, mW)
    for name in ("designs.csv", "pareto.csv", "best.toml", "design.html", "pareto.png", "eta_map.png", "kem.png"):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    rows = list(csv.DictReader((out / "designs.csv").read_text().splitlines()))
    front = list(csv.DictReader((out / "pareto.csv").read_text().splitlines()))
    assert len(rows) == 24 and 0 < len(front) <= 24
    assert all(r["feasible"] == "true" for r in front)
    best_eta = max(float(r["eta_e"]) for r in front)
    dev = load_device(out / "best.toml")  # a device file that fwnav reproduce --device takes
    assert dev.coil.turns in (4, 8, 16)
    html = (out / "design.html").read_text(encoding="utf-8")
    assert "Re-check" in html and "What changed" in html
    assert f"{100 * best_eta:.2f}" in html
    # a second run resumes from the stored chunks and changes nothing
    before = (out / "designs.csv").read_bytes()
    assert main(["design", str(space), "--out", str(out), "--workers", "0", "--no-recheck"]) == 0
    resumed = capsys.readouterr().out
    assert "24 reused" in resumed and "0 computed," in resumed and "nan" not in resumed  # no "nan designs/s"
    assert (out / "designs.csv").read_bytes() == before
    json.loads((out / "run.json").read_text())
