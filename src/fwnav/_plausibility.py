"""Edge: drives and results checked against the device, with the likely unit slip named.

The checks a person makes before trusting a number: the rms current density in the wire (a
copper winding fuses within seconds far above :data:`FUSING_A_PER_M2`, and heats well above
:data:`HEATING_A_PER_M2`), the temperature rise of the coil (the thermal model of
:mod:`emfield.thermal`), and the stroke against the coil height (the constant-k_em model presumes the magnet
stays where k_em is near its value at rest). A current that is impossible for the wire is an
InputError; heating and long strokes are warnings (logged, printed once on stderr).
"""

from __future__ import annotations

import logging
import math

from emfield.errors import InputError
from emfield.thermal import current_density_A_per_m2, temperature_rise_K

__all__ = ["FUSING_A_PER_M2", "HEATING_A_PER_M2", "HOT_K", "check_current", "check_voltage", "check_motion"]

log = logging.getLogger("fwnav")

FUSING_A_PER_M2 = 100e6      # 100 A/mm² rms: a fine copper wire melts within seconds
HEATING_A_PER_M2 = 20e6      # 20 A/mm² rms: beyond what a small coil in still air carries continuously
HOT_K = 50.0                  # temperature rise that changes R_b by 20 % and endangers the insulation


def _slip_hint(coil, option: str, value: float, unit: str) -> str:
    for factor, prefix in ((1e-3, "m"), (1e-6, "µ")):
        if current_density_A_per_m2(coil, value * factor) <= HEATING_A_PER_M2:
            return f"; did you mean {value:g} {prefix}{unit} ({option} {value * factor:g})?"
    return ""


def check_current(device, model, current_rms_A: float, option: str = "--current-rms") -> None:
    """Refuse a current that would fuse the wire; warn when it heats the coil. Names a mA slip."""
    if not math.isfinite(current_rms_A) or current_rms_A < 0:
        raise InputError(f"{option} expected an rms current >= 0 A, got {current_rms_A:g}")
    coil = device.coil
    j = current_density_A_per_m2(coil, current_rms_A)
    wire = f"the {coil.wire_radius_m * 1e6:.3g} µm radius wire"
    if j > FUSING_A_PER_M2:
        raise InputError(f"{option} {current_rms_A:g} A gives {j / 1e6:.3g} A/mm² rms in {wire} (copper fuses "
                         f"above ~{FUSING_A_PER_M2 / 1e6:.0f} A/mm²){_slip_hint(coil, option, current_rms_A, 'A')}")
    rise = temperature_rise_K(coil, model.resistance_ohm, current_rms_A)
    if j > HEATING_A_PER_M2 or rise > HOT_K:
        log.warning("warning: %s %g A: %.3g A/mm² rms in %s, Joule loss %.3g W, steady temperature rise ~%.0f K "
                    "in still air; R_b grows with temperature and the model keeps it fixed%s", option,
                    current_rms_A, j / 1e6, wire, model.resistance_ohm * current_rms_A ** 2, rise,
                    _slip_hint(coil, option, current_rms_A, "A"))


def check_voltage(device, model, voltage_rms_V: float, option: str = "--voltage-rms") -> None:
    """The current check for a voltage drive, at the blocked-magnet current U/R_b (an upper bound)."""
    if not math.isfinite(voltage_rms_V) or voltage_rms_V < 0:
        raise InputError(f"{option} expected an rms voltage >= 0 V, got {voltage_rms_V:g}")
    if model.resistance_ohm <= 0:
        return
    current = voltage_rms_V / model.resistance_ohm
    coil = device.coil
    if current_density_A_per_m2(coil, current) > FUSING_A_PER_M2:
        hint = _slip_hint(coil, option, voltage_rms_V, "V")
        raise InputError(f"{option} {voltage_rms_V:g} V drives up to {current:.3g} A rms through R_b = "
                         f"{model.resistance_ohm * 1e3:.3g} mΩ, {current_density_A_per_m2(coil, current) / 1e6:.3g} "
                         f"A/mm² in the wire (copper fuses above ~{FUSING_A_PER_M2 / 1e6:.0f} A/mm²){hint}")
    check_current(device, model, current, f"{option} (U/R_b)")


def check_motion(device, model, amplitude_m: float, current_rms_A: float | None = None,
                 frequency_Hz: float | None = None) -> None:
    """Warn when a stroke (half peak-to-peak) exceeds the coil height, or, with constant coupling, the
    range where k_em stays near its value at rest."""
    if not math.isfinite(amplitude_m):
        return
    coil_h = device.coil.height_m
    where = ""
    if current_rms_A is not None:
        where = f" at {current_rms_A * 1e3:.4g} mA rms" + ("" if frequency_Hz is None else f", {frequency_Hz:.5g} Hz")
    if amplitude_m > coil_h:
        extra = (" Under --coupling constant the force per ampere is held at its rest value; with the magnet "
                 "that far out of the coil it is not: use --coupling table." if model.coupling == "constant" else "")
        log.warning("warning: stroke %.4g mm%s exceeds the coil height %.4g mm: the magnet leaves the coil.%s",
                    amplitude_m * 1e3, where, coil_h * 1e3, extra)
