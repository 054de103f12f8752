"""Validated API: re-check a design with the full time-domain model (k_em(z) table in the loop).

The design estimate assumes a constant k_em (its rest value) over the stroke. Here best.toml is
simulated by :func:`resonator.power.power_ledger` (current drive at f1, steady state, k_em(s) from
a Magpylib per-turn table, coil inductance included) and the current is adjusted (secant on the
amplitude, which is nearly proportional to it) until the stroke amplitude is the target's. The
difference to the estimate is the coupling variation over the stroke: the force's fundamental is
``i * (1/pi) int k_em(rest - A cos t) sin^2 t dt`` at resonance, i.e. k_em weighted by sin^2,
which :func:`effective_coupling` computes from the same table.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from emfield import build_table, load_device
from emfield.errors import InputError
from emfield.units import format_quantity

__all__ = ["RecheckResult", "recheck", "effective_coupling", "AMPLITUDE_RTOL", "MAX_ITERATIONS"]

AMPLITUDE_RTOL = 1e-4
MAX_ITERATIONS = 6
TABLE_POINTS = 801
TABLE_SPAN_AMPLITUDES = 3.0
_PHASE_NODES = 256


@dataclass(frozen=True)
class RecheckResult:
    """Design estimate next to the time-domain simulation of the same device at the target amplitude."""

    amplitude_target_m: float
    amplitude_simulated_m: float
    current_rms_estimate_A: float
    current_rms_simulated_A: float
    input_power_estimate_W: float
    input_power_simulated_W: float
    eta_e_estimate: float
    eta_e_simulated: float
    voltage_rms_estimate_V: float
    voltage_rms_simulated_V: float
    kem_rest_N_per_A: float
    kem_effective_N_per_A: float
    closure_residual: float
    iterations: int
    explanation: str
    status: str = "ok"
    message: str = ""


def effective_coupling(table, rest_offset_m: float, amplitude_m: float) -> float:
    """k_em seen by the fundamental at resonance: (2/pi) int_0^pi k_em(rest - A cos t) sin^2 t dt, N/A."""
    t = (np.arange(_PHASE_NODES) + 0.5) * (math.pi / _PHASE_NODES)  # midpoint rule: spectral for periodic
    k = table.kem_at(rest_offset_m - amplitude_m * np.cos(t))
    return float(2.0 * np.mean(k * np.sin(t) ** 2))


def recheck(device_path, estimate: dict, frequency_Hz: float, amplitude_m: float, quadrature: int = 3) -> RecheckResult:
    """Simulate the device file at the target amplitude and compare with the design estimate.

    Parameters
    ----------
    device_path : str or Path
        best.toml (needs [magnet], [coil], [mechanics]).
    estimate : dict
        The design's row: current_rms_A, input_power_W, eta_e, voltage_rms_V, kem_rest_N_per_A.
    frequency_Hz : float
        Drive frequency f1, Hz.
    amplitude_m : float
        Target stroke amplitude, m.
    quadrature : int
        Wire cross-section order of the k_em table.
    """
    from resonator.model import Model
    from resonator.power import power_ledger

    device = load_device(device_path).require("magnet", "coil", "mechanics")
    rest = device.mechanics.rest_offset_m
    span = TABLE_SPAN_AMPLITUDES * amplitude_m
    table = build_table(device, "per_turn", quadrature, (rest - span, rest + span), TABLE_POINTS)
    model = Model.from_device(device, table=table, coupling="table")
    current = float(estimate["current_rms_A"])
    prev = None
    led = None
    for it in range(1, MAX_ITERATIONS + 1):
        led = power_ledger(model, current, frequency_Hz)
        err = led.amplitude_m / amplitude_m - 1.0
        if abs(err) <= AMPLITUDE_RTOL:
            break
        if prev is None:
            nxt = current * amplitude_m / led.amplitude_m
        else:
            (c0, a0) = prev
            slope = (led.amplitude_m - a0) / (current - c0)
            nxt = current + (amplitude_m - led.amplitude_m) / slope
        prev = (current, led.amplitude_m)
        current = nxt
    else:
        raise InputError(f"recheck: the amplitude did not reach {amplitude_m:g} m within {MAX_ITERATIONS} "
                         f"current adjustments (last {led.amplitude_m:g} m)")
    k_rest = float(table.kem_at(rest))
    k_eff = effective_coupling(table, rest, amplitude_m)
    ratio = k_eff / k_rest
    explanation = (
        f"The estimate holds k_em at its rest value {abs(k_rest) * 1e3:.4g} mN/A over the whole stroke. In the "
        f"time domain the magnet moves ±{format_quantity(amplitude_m, 'm')} through k_em(s); at resonance the "
        f"force's "
        f"fundamental sees the sin^2-weighted mean of k_em over the stroke, {abs(k_eff) * 1e3:.4g} mN/A "
        f"({ratio:.2%} of the rest value). Reaching the same amplitude therefore needs "
        f"{current / estimate['current_rms_A']:.4f} x the estimated current, so the Joule loss grows by "
        f"{(current / estimate['current_rms_A']) ** 2:.4f} x while the mechanical power R_m (omega A)^2/2 "
        f"stays: eta_e {estimate['eta_e']:.2%} -> {led.eta_e:.2%}, input power "
        f"{format_quantity(estimate['input_power_W'], 'W', 4)} -> {format_quantity(led.power_source_W, 'W', 4)}. "
        f"The voltage also "
        f"includes the coil inductance (omega L i, reactive) that the estimate neglects.")
    return RecheckResult(
        amplitude_target_m=amplitude_m, amplitude_simulated_m=led.amplitude_m,
        current_rms_estimate_A=float(estimate["current_rms_A"]), current_rms_simulated_A=current,
        input_power_estimate_W=float(estimate["input_power_W"]), input_power_simulated_W=led.power_source_W,
        eta_e_estimate=float(estimate["eta_e"]), eta_e_simulated=led.eta_e,
        voltage_rms_estimate_V=float(estimate["voltage_rms_V"]), voltage_rms_simulated_V=led.voltage_rms_V,
        kem_rest_N_per_A=k_rest, kem_effective_N_per_A=k_eff, closure_residual=led.closure_residual,
        iterations=it, explanation=explanation,
        message=f"power ledger at {frequency_Hz:g} Hz, {it} current adjustment(s), closure {led.closure_residual:.1e}")
