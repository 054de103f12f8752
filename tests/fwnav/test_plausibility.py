"""fwnav._plausibility: the current density, heating and stroke checks, against the wire's own numbers
(j = I / (pi a^2) of the bare conductor) and the coil height of the paper prototype."""

from __future__ import annotations

import logging
import math
from types import SimpleNamespace

import pytest

from emfield import paper_prototype
from emfield.errors import InputError
from fwnav._plausibility import FUSING_A_PER_M2, HEATING_A_PER_M2, check_current, check_motion, check_voltage

DEVICE = paper_prototype()
WIRE_AREA_M2 = math.pi * DEVICE.coil.wire_radius_m ** 2     # the bare conductor, by hand
MODEL = SimpleNamespace(resistance_ohm=0.075, coupling="constant")  # the two fields the checks read


def test_current_fuses_just_above_the_fusing_density_and_names_the_slip():
    fuse_A = FUSING_A_PER_M2 * WIRE_AREA_M2
    radius_um = f"{DEVICE.coil.wire_radius_m * 1e6:.3g}"
    with pytest.raises(InputError, match=rf"^--current-rms {1.01 * fuse_A:g} A gives 101 A/mm² rms in the "
                                         rf"{radius_um} µm radius wire \(copper fuses above ~100 A/mm²\)"):
        check_current(DEVICE, MODEL, 1.01 * fuse_A)
    check_current(DEVICE, MODEL, 0.99 * fuse_A * HEATING_A_PER_M2 / FUSING_A_PER_M2)  # below heating: silent
    # 20 written for 20 mA: the error says what the user meant
    with pytest.raises(InputError, match=r"did you mean 20 mA \(--current-rms 0\.02\)\?"):
        check_current(DEVICE, MODEL, 20.0)
    with pytest.raises(InputError, match=r"expected an rms current >= 0 A, got -1"):
        check_current(DEVICE, MODEL, -1.0)


def test_heating_warns_once_below_fusing_and_a_normal_current_is_silent(caplog):
    heat_A = HEATING_A_PER_M2 * WIRE_AREA_M2
    with caplog.at_level(logging.WARNING, logger="fwnav"):
        check_current(DEVICE, MODEL, 0.02)                   # the paper's 20 mA: 2.5 A/mm²
        assert not caplog.records
        check_current(DEVICE, MODEL, 1.5 * heat_A)
    assert len(caplog.records) == 1
    text = caplog.records[0].getMessage()
    assert f"{1.5 * HEATING_A_PER_M2 / 1e6:.3g} A/mm²" in text and "temperature rise" in text


def test_voltage_is_checked_at_the_blocked_magnet_current():
    fuse_V = FUSING_A_PER_M2 * WIRE_AREA_M2 * MODEL.resistance_ohm   # U = R_b I at the fusing current
    check_voltage(DEVICE, MODEL, 0.5 * HEATING_A_PER_M2 * WIRE_AREA_M2 * MODEL.resistance_ohm)
    fuse_A = FUSING_A_PER_M2 * WIRE_AREA_M2
    with pytest.raises(InputError, match=rf"drives up to {1.01 * fuse_A:.3g} A rms through R_b = 75 mΩ, 101 A/mm²"):
        check_voltage(DEVICE, MODEL, 1.01 * fuse_V)


def test_a_stroke_beyond_the_coil_height_warns(caplog):
    h = DEVICE.coil.height_m
    with caplog.at_level(logging.WARNING, logger="fwnav"):
        check_motion(DEVICE, MODEL, 0.5 * h)
        assert not caplog.records
        check_motion(DEVICE, MODEL, 1.1 * h, current_rms_A=0.08, frequency_Hz=301.0)
    text = caplog.records[-1].getMessage()
    assert f"stroke {1.1 * h * 1e3:.4g} mm at 80 mA rms, 301 Hz exceeds the coil height {h * 1e3:.4g} mm" in text
    assert "--coupling table" in text
