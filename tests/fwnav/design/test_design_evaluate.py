"""fwnav.design.evaluate: the paper prototype as a design, hand-checked formulas, the |k_em| peak."""

from __future__ import annotations

import math

import numpy as np
import pytest

import emfield
from fwnav.design.evaluate import electrical_efficiency, evaluate_ids, evaluate_values
from fwnav.design.space import parse_space


def _one(space):
    t = evaluate_ids(space, [0])
    return {k: v[0] for k, v in t.columns.items()}


def test_prototype_as_design_matches_emfield_table_and_resistance():
    space = parse_space({"search": {"quadrature": 3}})  # every variable at the prototype's value
    assert space.size == 1
    row = _one(space)
    device = emfield.paper_prototype()
    rest = device.mechanics.rest_offset_m
    assert row["rest_offset_m"] == rest
    ref = emfield.compute_coupling(device, [rest], "per_turn", 3).kem_N_per_A[0]
    assert row["kem_rest_N_per_A"] == pytest.approx(ref, rel=1e-9)
    table = emfield.build_table(device)  # the `fwnav table` default: per_turn, quadrature 3, 2001 points
    assert row["kem_rest_N_per_A"] == pytest.approx(table.kem_at(rest), rel=1e-6)
    assert row["resistance_ohm"] == pytest.approx(emfield.coil_resistance_ohm(device.coil), rel=1e-13)
    assert row["wire_length_m"] == pytest.approx(emfield.wire_length_m(device.coil), rel=1e-13)
    # `fwnav efficiency` uses the declared Table-1 resistance: eta_e = 21.6 %
    eta = electrical_efficiency(row["kem_rest_N_per_A"], device.coil.resistance_ohm, device.mechanics.damping_N_s_per_m)
    assert round(float(eta) * 100, 1) == 21.6
    # the paper's masses: magnet ~6.6 mg, coil ~5 mg, m_eq 6.78 mg = structure + magnet
    assert row["magnet_mass_kg"] == pytest.approx(6.6e-6, rel=0.01)
    assert row["coil_mass_kg"] == pytest.approx(5.4e-6, rel=0.01)
    assert row["moving_mass_kg"] == pytest.approx(device.mechanics.mass_kg, rel=1e-12)
    assert math.sqrt(row["stiffness_N_per_m"] / row["moving_mass_kg"]) / (2 * math.pi) == pytest.approx(
        space.target.frequency_Hz, rel=1e-12)


@pytest.mark.slow
def test_eta_e_formula_equals_time_domain_power_ledger():
    # eta_e = beta/(beta + R_m) against the Bond Graph ledger of `fwnav efficiency` (constant coupling)
    from resonator.model import Model
    from resonator.power import power_ledger

    device = emfield.paper_prototype()
    model = Model.from_device(device, coupling="constant")
    led = power_ledger(model, 0.06, model.natural_frequency_Hz, tight=True)
    eta = electrical_efficiency(model.kem_rest_N_per_A, model.resistance_ohm, model.damping_N_s_per_m)
    assert led.eta_e == pytest.approx(float(eta), rel=1e-6)
    assert round(led.eta_e * 100, 1) == 21.6


def test_mass_resistance_and_operating_point_by_hand():
    space = parse_space({
        "fixed": {"magnet_diameter_m": 1.2e-3, "magnet_height_m": 0.8e-3, "coil_gap_m": 0.3e-3,
                  "wire_radius_m": 50e-6, "insulation_m": 5e-6, "turns_per_layer": 3, "layers": 2,
                  "material": "aluminium", "magnet_density_kg_per_m3": 7400.0, "rest_offset_m": 0.7e-3},
        "target": {"frequency_Hz": 250.0, "amplitude_m": 80e-6, "mechanical_damping_N_s_per_m": 1e-3,
                   "structure_mass_kg": 0.2e-6},
    })
    row = _one(space)
    # turn centres: radius 0.6 + 0.3 + 0.05 + 0.005 = 0.955 mm, second layer + 0.11 mm; 3 turns each
    length = 3 * 2 * math.pi * 0.955e-3 + 3 * 2 * math.pi * 1.065e-3
    area = math.pi * 50e-6 ** 2
    assert row["turns"] == 6
    assert row["wire_length_m"] == pytest.approx(length, rel=1e-13)
    assert row["resistance_ohm"] == pytest.approx(2.65e-8 * length / area, rel=1e-13)
    assert row["coil_mass_kg"] == pytest.approx(2700.0 * area * length, rel=1e-13)
    magnet = 7400.0 * math.pi * 0.6e-3 ** 2 * 0.8e-3
    assert row["magnet_mass_kg"] == pytest.approx(magnet, rel=1e-13)
    assert row["actuator_mass_kg"] == pytest.approx(magnet + 2700.0 * area * length, rel=1e-13)
    m = 0.2e-6 + magnet
    w = 2 * math.pi * 250.0
    assert row["stiffness_N_per_m"] == pytest.approx(m * w * w, rel=1e-13)
    k, r = row["kem_rest_N_per_A"], row["resistance_ohm"]
    i = 1e-3 * w * 80e-6 / abs(k) / math.sqrt(2)
    assert row["current_rms_A"] == pytest.approx(i, rel=1e-13)
    # input power = Joule loss + mechanical power R_m (omega A)^2 / 2
    assert row["input_power_W"] == pytest.approx(r * i * i + 1e-3 * (w * 80e-6) ** 2 / 2, rel=1e-12)
    assert row["eta_e"] == pytest.approx(1e-3 * (w * 80e-6) ** 2 / 2 / row["input_power_W"], rel=1e-12)
    assert row["current_density_A_per_m2"] == pytest.approx(i / area, rel=1e-13)
    # k_em from Magpylib for the same winding (filament rule, the space default)
    dev = emfield.Device(magnet=emfield.Magnet(diameter_m=1.2e-3, height_m=0.8e-3, polarization_T=1.4),
                         coil=emfield.Coil(inner_radius_m=0.9e-3, wire_radius_m=50e-6, turns=6, layers=2,
                                           insulation_m=5e-6))
    assert k == pytest.approx(emfield.compute_coupling(dev, [0.7e-3], "per_turn", 1).kem_N_per_A[0], rel=1e-9)


def test_peak_rest_offset_is_the_maximum_of_abs_kem():
    fixed = {"magnet_height_m": 0.7e-3, "turns_per_layer": 10, "layers": 2, "wire_radius_m": 40e-6,
             "rest_offset_m": "peak"}
    row = _one(parse_space({"fixed": fixed}))
    dense = dict(fixed, rest_offset_m=0.0)
    space = parse_space({"fixed": dense})
    s = np.linspace(0.0, 3e-3, 30001)
    values = {k: np.array([v[0]] * s.size, dtype=object) for k, v in space.levels.items()}
    values["rest_offset_m"] = s
    scan = np.abs(evaluate_values(space, values).columns["kem_rest_N_per_A"])
    j = int(np.argmax(scan))
    assert abs(row["rest_offset_m"] - s[j]) < 1e-6
    assert abs(row["kem_rest_N_per_A"]) >= scan[j] * (1 - 1e-9)


def test_magnet_that_does_not_fit_is_infeasible_with_a_reason_and_no_number():
    space = parse_space({"fixed": {"coil_inner_radius_m": 0.7e-3}})  # magnet radius 0.75 mm
    row = _one(space)
    assert not row["feasible"]
    assert "magnet_does_not_fit" in row["reason"]
    assert math.isnan(row["kem_rest_N_per_A"]) and math.isnan(row["eta_e"])
