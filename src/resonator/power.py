"""Validated API: the Bond Graph power ledger of the actuator + resonator, and the efficiencies.

Elements (Fig. 3-5 of the paper, with the extensions of this model), instantaneous power with the
sign convention "power into the element" (the source's is the power it delivers):

=============  ====  ===============================  ===========================
element        type  power                            stored energy
=============  ====  ===============================  ===========================
source         Sf    U·i (current drive) / Se (volt.)  —
R_b            R     R_b·i²                           —
L              I     L·i·di/dt                        L i²/2
MGY            MGY   k_em(z)·ż·i  (= F_e·ż, lossless)  —
mass           I     m·z̈·ż                            m ż²/2
spring k       C     k·z·ż                            k z²/2
spring k_nl    C     k_nl·z³·ż                        k_nl z⁴/4
spring k2      C     k2·z²·ż                          k2 z³/3
R_eq           R     R_eq·ż²                          —
c2             R     c2·|ż|³                          —
Fc             R     Fc·tanh(ż/v_s)·ż  (>= 0)         —
=============  ====  ===============================  ===========================

Closure: ``|∫P_source − ΔE_stored − ∫P_dissipated| / ∫|P_source|`` over the recorded window, with the
integrals of the dissipations integrated together with the motion (not re-sampled).

Efficiencies from cycle means ⟨·⟩ (active power):

* ``P_a = ⟨P_source⟩`` (electrical input), ``P_m = ⟨P_MGY⟩`` (converted to mechanical power);
* ``η_e = P_m / P_a``;
* ``η_m = ⟨P_I + P_C⟩ / P_m`` — the share of the mechanical power that is not dissipated. Without a
  wing model the resonator has no output port, so in steady state ⟨P_I + P_C⟩ = 0 and η_m = 0: all
  the mechanical power ends in R_eq (whose aerodynamic part is what the wings would receive);
* ``η_t = η_e·η_m``; Joule share = ⟨P_Rb⟩ / (all dissipation), mechanical share = the rest.

The paper's ``P_u = P_I + P_C`` is not an active power (its cycle mean vanishes); the ledger therefore
also reports the non-active readings of it (``READINGS``): rms and half peak-to-peak of the
instantaneous P_I + P_C, the reactive power ω(m⟨ż²⟩ − k⟨z²⟩) of the I and C elements, and the sum of
their reactive magnitudes ω(m⟨ż²⟩ + k⟨z²⟩) (= 2ω⟨E_stored⟩). For each, ``η_t = P_u/P_a`` and the
mechanical share ``⟨P_Req⟩ / (⟨P_Req⟩ + P_u)`` (the split the paper's Fig. 11(b) plots).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from emfield.errors import InputError
from resonator.results import ResultProtocol, result_repr
from resonator._checks import json_text
from resonator import force_kernels
from resonator.drive import CurrentSine
from resonator.model import Model
from resonator.simulate import simulate
from resonator.steady import DEFAULT_MAX_CYCLES, sweep

__all__ = ["power_ledger", "PowerLedger", "ElementPower", "READINGS", "closure_residual",
           "ELECTRICAL_ELEMENTS", "MECHANICAL_ELEMENTS", "ELEMENTS",
           "electrical_efficiency", "resonance_current_drive",
           "DEFAULT_STEPS_PER_PERIOD", "TIGHT_RTOL"]

DEFAULT_STEPS_PER_PERIOD = 256   # RK4 per shortest period in the recorded window: closure residual ~1e-9
DEFAULT_CYCLES = 4
MIN_STEPS_PER_PERIOD = 16        # below, RK4 at the natural period is unstable or far from the closure goal
TIGHT_RTOL = 1e-12               # DOPRI5 tolerance of the tight ledger (closure <= 1e-9)
SETTLE_TOL = 1e-10
TIGHT_SETTLE_STEPS = 1024        # RK4 steps/period of the settling sweep of a tight ledger
SETTLE_STEPS_RANGE = (64, 512)   # RK4 steps/period of the ordinary settling sweep (clamped steps_per_period)
DOPRI5_SAMPLES_PER_PERIOD = 512  # output samples/period of DOPRI5 windows (the cycle means are trapezoidal)
VOLTAGE_RTOL = 1e-10             # DOPRI5 tolerance of an ordinary voltage-drive ledger
ATOL_PER_RTOL_M = 1e-6           # absolute displacement tolerance per unit rtol, m (µm-scale motion)
# The Bond Graph elements, the one list: each side of the gyrator (MGY is on both), and all in
# ledger order. Tables, figures and the report iterate these.
ELECTRICAL_ELEMENTS = ("source", "R_b", "L", "MGY")
MECHANICAL_ELEMENTS = ("MGY", "mass", "spring_k", "spring_knl", "spring_k2", "R_eq", "c2", "Fc")
ELEMENTS = tuple(dict.fromkeys(ELECTRICAL_ELEMENTS + MECHANICAL_ELEMENTS))
READINGS = ("active", "rms", "amplitude", "reactive", "reactive_magnitude")
READING_TEXT = {
    "active": "cycle mean of P_I + P_C (the active power; 0 in steady state)",
    "rms": "rms of the instantaneous P_I + P_C over a cycle",
    "amplitude": "half peak-to-peak of the instantaneous P_I + P_C",
    "reactive": "reactive power of I and C: ω (m⟨ż²⟩ − k⟨z²⟩)",
    "reactive_magnitude": "sum of the reactive magnitudes of I and C: ω (m⟨ż²⟩ + k⟨z²⟩)",
}


@dataclass(frozen=True)
class ElementPower:
    """One Bond Graph element in the ledger.

    Attributes
    ----------
    name : str
        Element name (source, R_b, L, MGY, mass, spring_k, spring_knl, spring_k2, R_eq, c2, Fc).
    kind : str
        Bond Graph type: Sf, Se, R, I, C or MGY.
    mean_W, rms_W, amplitude_W : float
        Cycle mean, rms and half peak-to-peak of the instantaneous power, W.
    stored_energy_mean_J : float
        Mean stored energy over the window (0 for sources, resistors and the gyrator), J.
    """

    name: str
    kind: str
    mean_W: float
    rms_W: float
    amplitude_W: float
    stored_energy_mean_J: float


@dataclass(frozen=True, eq=False)
class PowerLedger(ResultProtocol):
    """Power flow through every element over the recorded cycles, closure and efficiencies.

    Attributes
    ----------
    frequency_Hz, current_rms_A : float
        Drive frequency (Hz) and rms current (A).
    time_s : ndarray
        Sample times of the recorded window, s.
    power_W : dict of str -> ndarray
        Instantaneous power of every element (see the module table), W.
    elements : tuple of ElementPower
        Per-element summary.
    source_energy_J, dissipated_energy_J, stored_energy_change_J : float
        ∫P_source, ∫P_dissipated and ΔE_stored over the window, J.
    closure_residual : float
        |∫P_source − ΔE_stored − ∫P_dissipated| / ∫|P_source|, dimensionless.
    power_source_W, power_mgy_W, power_joule_W, power_mech_dissipated_W : float
        P_a, P_m, ⟨R_b i²⟩, ⟨R_eq ż² + c2|ż|³ + Fc tanh(ż/v_s) ż⟩, W.
    eta_e, eta_m, eta_t : float
        Active efficiencies, dimensionless (module docstring).
    joule_share, mechanical_share : float
        Shares of all dissipated power, dimensionless.
    readings : dict of str -> dict
        For each reading of P_u: 'P_u_W', 'eta_t', 'eta_m', 'mechanical_share', 'text'.
    amplitude_m : float
        Half peak-to-peak displacement, m.
    voltage_rms_V, current_rms_measured_A : float
        Rms coil voltage (V) and current (A) over the window.
    apparent_power_VA : float
        U_rms·I_rms, VA.
    status, message : str
    """

    frequency_Hz: float
    current_rms_A: float
    time_s: np.ndarray
    power_W: dict
    elements: tuple
    source_energy_J: float
    dissipated_energy_J: float
    stored_energy_change_J: float
    closure_residual: float
    power_source_W: float
    power_mgy_W: float
    power_joule_W: float
    power_mech_dissipated_W: float
    eta_e: float
    eta_m: float
    eta_t: float
    joule_share: float
    mechanical_share: float
    readings: dict
    amplitude_m: float
    voltage_rms_V: float
    current_rms_measured_A: float
    apparent_power_VA: float
    status: str
    message: str
    model: Any = field(repr=False, default=None)

    def __repr__(self) -> str:
        return result_repr(self, frequency_Hz=float(self.frequency_Hz), current_rms_A=float(self.current_rms_A),
                           power_source_W=float(self.power_source_W), eta_e=float(self.eta_e),
                           closure_residual=float(self.closure_residual))

    def to_dict(self) -> dict:
        """Scalars, element summary and readings (JSON-ready, SI units in the keys)."""
        return {
            "success": self.success,
            "frequency_Hz": self.frequency_Hz,
            "current_rms_A": self.current_rms_A,
            "amplitude_m": self.amplitude_m,
            "voltage_rms_V": self.voltage_rms_V,
            "apparent_power_VA": self.apparent_power_VA,
            "power_source_W": self.power_source_W,
            "power_mgy_W": self.power_mgy_W,
            "power_joule_W": self.power_joule_W,
            "power_mech_dissipated_W": self.power_mech_dissipated_W,
            "eta_e": self.eta_e,
            "eta_m": self.eta_m,
            "eta_t": self.eta_t,
            "joule_share": self.joule_share,
            "mechanical_share": self.mechanical_share,
            "closure_residual": self.closure_residual,
            "source_energy_J": self.source_energy_J,
            "dissipated_energy_J": self.dissipated_energy_J,
            "stored_energy_change_J": self.stored_energy_change_J,
            "elements": [e.__dict__ for e in self.elements],
            "readings": self.readings,
            "status": self.status,
            "message": self.message,
        }

    def to_json(self, indent: int | None = 2) -> str:
        """:meth:`to_dict` as JSON text."""
        return json_text(self.to_dict(), indent)

    def table(self) -> str:
        """The ledger as a plain-text table (the CLI prints it), every number in the prefix its size calls for."""
        from emfield.units import NOISE_RATIO, format_quantity as q, format_ratio, scale_for

        # one prefix per column group, from its largest entry: the rows stay comparable
        p_max = max([abs(v) for e in self.elements for v in (e.mean_W, e.rms_W, e.amplitude_W)] or [0.0])
        e_max = max([abs(e.stored_energy_mean_J) for e in self.elements] or [0.0])
        (pf, pu), (ef, eu) = scale_for(p_max, "W", 5), scale_for(e_max, "J", 5)
        lines = [f"Bond Graph power ledger at {self.frequency_Hz:.6g} Hz, {q(self.current_rms_A, 'A', 4)} rms "
                 f"(amplitude {q(self.amplitude_m, 'm')}, U_rms {q(self.voltage_rms_V, 'V', 4)})",
                 f"{'element':<12}{'type':<6}{f'mean [{pu}]':>12}{f'rms [{pu}]':>12}{f'ampl. [{pu}]':>12}"
                 f"{f'<E> [{eu}]':>12}"]
        for e in self.elements:
            lines.append(f"{e.name:<12}{e.kind:<6}{_cell(e.mean_W, pf, p_max)}{_cell(e.rms_W, pf, p_max)}"
                         f"{_cell(e.amplitude_W, pf, p_max)}{_cell(e.stored_energy_mean_J, ef, e_max)}")
        lines.append(f"P_a = {q(self.power_source_W, 'W')}, P_m = {q(self.power_mgy_W, 'W')}, "
                     f"η_e = {format_ratio(self.eta_e)}, η_m = {format_ratio(self.eta_m)}, "
                     f"η_t = {format_ratio(self.eta_t)}")
        lines.append(f"Joule share of losses {format_ratio(self.joule_share)}, mechanical share "
                     f"{format_ratio(self.mechanical_share)}; closure residual {self.closure_residual:.2g}")
        lines.append("paper's P_u = P_I + P_C, read as:")
        for name in READINGS:
            r = self.readings[name]
            # a magnitude of reactive power is no efficiency: a "ratio" above 100 % says so
            eta = format_ratio(r["eta_t"]) + (" (> 100 %: a reactive magnitude, not an efficiency)"
                                              if abs(r["eta_t"]) > 1.0 else "")
            p_u = r["P_u_W"] if abs(r["P_u_W"]) > NOISE_RATIO * abs(self.power_source_W) else 0.0
            lines.append(f"  {name:<19} P_u = {q(p_u, 'W', 4):>10}  η_t = {eta}  "
                         f"mech. share = {format_ratio(r['mechanical_share'])}  ({r['text']})")
        return "\n".join(lines)

    def plot(self, path=None):
        """Instantaneous power of every element over the recorded window.

        Returns the matplotlib Figure; it is written to ``path`` (.png, .svg or .pdf) only when one is given.
        """
        from resonator.plotting import plot_ledger

        return plot_ledger(self, path)


def _cell(value: float, factor: float, column_max: float) -> str:
    """A table cell in its column's prefix; below the round-off of the largest entry it is 0."""
    from emfield.units import NOISE_RATIO

    if abs(value) <= NOISE_RATIO * column_max:
        value = 0.0
    return f"{value / factor:12.4f}"


def _amp(x: np.ndarray) -> float:
    return 0.5 * float(np.max(x) - np.min(x))


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(x * x)))


def closure_residual(source_J: float, stored_change_J: float, dissipated_J: float, abs_source_J: float) -> float:
    """|∫P_source − ΔE_stored − ∫P_dissipated| / ∫|P_source| (0 when nothing flowed)."""
    if abs_source_J <= 0.0:
        return 0.0 if abs(stored_change_J) + abs(dissipated_J) == 0.0 else math.inf
    return abs(source_J - stored_change_J - dissipated_J) / abs_source_J


def electrical_efficiency(kem_N_per_A, resistance_ohm, damping_N_s_per_m):
    """eta_e = beta/(beta + R_m), beta = k_em^2/R_b: linear current drive at the velocity resonance.

    The closed form of the ledger's ``P_m / P_a`` there (``P_m = R_m <z'^2>``, ``P_a = P_m + R_b I^2``
    with ``k_em I = R_m z'``). Floats or arrays (broadcast).

    Parameters
    ----------
    kem_N_per_A : float or ndarray
        Coupling at rest, N/A.
    resistance_ohm : float or ndarray
        Coil resistance R_b, ohm.
    damping_N_s_per_m : float or ndarray
        Mechanical load R_m, N·s/m.
    """
    beta = np.asarray(kem_N_per_A) ** 2 / np.asarray(resistance_ohm)
    return beta / (beta + damping_N_s_per_m)


def resonance_current_drive(kem_N_per_A, resistance_ohm, damping_N_s_per_m, frequency_Hz: float, amplitude_m: float):
    """(eta_e, rms current A, rms voltage V) that hold the displacement amplitude at the velocity resonance.

    Linear resonator under current drive at ω = 2π f = sqrt(k/m): the force k_em √2 I balances the
    damping R_m ω A, so ``I = R_m ω A / (√2 |k_em|)``; the terminal voltage is in phase with it,
    ``U = (R_b + k_em²/R_m) I`` (inductance neglected, as the paper). Floats or arrays; a zero k_em
    gives an infinite current (the caller masks it).
    """
    omega = 2.0 * math.pi * frequency_Hz
    eta = electrical_efficiency(kem_N_per_A, resistance_ohm, damping_N_s_per_m)
    current = damping_N_s_per_m * omega * amplitude_m / (math.sqrt(2.0) * np.abs(kem_N_per_A))
    voltage = (resistance_ohm + kem_N_per_A * kem_N_per_A / damping_N_s_per_m) * current
    return eta, current, voltage


def _trapezoid(y: np.ndarray, t: np.ndarray) -> float:
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(t)))


def power_ledger(model: Model, current_rms_A: float | None, frequency_Hz: float, *, cycles: int = DEFAULT_CYCLES,
                 settle: bool = True, tight: bool = False, steps_per_period: int = DEFAULT_STEPS_PER_PERIOD,
                 voltage_rms_V: float | None = None) -> PowerLedger:
    """Power ledger under a sinusoidal current drive (the paper's Sf) or voltage drive (Se).

    Parameters
    ----------
    model : Model
        The actuator + resonator.
    current_rms_A : float or None
        Rms of the sinusoidal coil current, A (> 0); None with ``voltage_rms_V``.
    frequency_Hz : float
        Drive frequency, Hz (> 0).
    voltage_rms_V : float, optional
        Drive the coil by a sinusoidal voltage of this rms instead (V, > 0): the source is an Se
        element and the current follows from L di/dt = U − R_b i − k_em ż (algebraic for L = 0).
    cycles : int
        Drive periods recorded (whole periods, so cycle means are exact).
    settle : bool
        Start the recorded window on the steady state (time-domain sweep engine, tol 1e-10); False
        starts from rest, so the window contains the transient (closure then tests ΔE_stored ≠ 0).
    tight : bool
        Integrate the window with DOPRI5 at rtol 1e-12 (closure <= 1e-9) instead of RK4.
    steps_per_period : int
        RK4 steps per period of the default (non-tight) window: per drive period and per period of the
        fastest mechanical rate (natural, stiffened spring), whichever is shorter.

    Returns
    -------
    PowerLedger
    """
    if (current_rms_A is None) == (voltage_rms_V is None):
        raise InputError("power_ledger: give exactly one of current_rms_A and voltage_rms_V")
    level = current_rms_A if voltage_rms_V is None else voltage_rms_V
    level_name = "current_rms_A" if voltage_rms_V is None else "voltage_rms_V"
    for name, val in ((level_name, level), ("frequency_Hz", frequency_Hz)):
        if isinstance(val, bool) or not isinstance(val, (int, float, np.floating)) or not math.isfinite(val) or val <= 0:
            raise InputError(f"power_ledger: {name} expected a finite number > 0, got {val!r}")
    if not (isinstance(cycles, (int, np.integer)) and cycles >= 1):
        raise InputError(f"power_ledger: cycles expected an integer >= 1, got {cycles!r}")
    if not (isinstance(steps_per_period, (int, np.integer)) and steps_per_period >= MIN_STEPS_PER_PERIOD):
        raise InputError(f"power_ledger: steps_per_period expected an integer >= {MIN_STEPS_PER_PERIOD}, "
                         f"got {steps_per_period!r}")
    period = 1.0 / frequency_Hz
    if voltage_rms_V is not None:
        return _voltage_ledger(model, float(voltage_rms_V), float(frequency_Hz), cycles, settle, tight)
    z0 = v0 = 0.0
    if settle:
        lo, hi = SETTLE_STEPS_RANGE
        settle_steps = TIGHT_SETTLE_STEPS if tight else max(lo, min(int(steps_per_period), hi))
        settled = sweep(model, [frequency_Hz], [current_rms_A], "up", tol=SETTLE_TOL, steps_per_period=settle_steps,
                        parallel=False)
        if settled.status != "ok":
            # the sweep's own advice names its max_cycles, which power_ledger does not take: say why instead
            tau = 2.0 * model.mass_kg / model.damping_N_s_per_m if model.damping_N_s_per_m > 0 else math.inf
            raise InputError(f"power_ledger: no steady state at {frequency_Hz:g} Hz, {current_rms_A:g} A rms within "
                             f"the {DEFAULT_MAX_CYCLES} drive periods of the settling run: the free motion decays "
                             f"over 2 m/R_eq = {tau:.3g} s, {tau * frequency_Hz:.3g} drive periods (mass "
                             f"{model.mass_kg:g} kg, damping {model.damping_N_s_per_m:g} N·s/m, natural frequency "
                             f"{model.natural_frequency_Hz:.4g} Hz); a steady state this slow to reach is out "
                             f"of reach of the ledger: check the frequency and [mechanics]")
        z0, v0 = (float(x) for x in settled.final_state[0, 0])
    drive = CurrentSine(current_rms_A, frequency_Hz)
    duration = cycles * period
    if tight:
        res = simulate(model, drive, duration, method="dopri5", rtol=TIGHT_RTOL,
                       atol_m=TIGHT_RTOL * ATOL_PER_RTOL_M, sample_interval_s=period / DOPRI5_SAMPLES_PER_PERIOD,
                       initial_displacement_m=z0, initial_velocity_m_per_s=v0)
    else:
        # the step follows the fastest time scale, as in the settling sweep, and stays a divisor of
        # the period so the recorded cycles are whole
        res = simulate(model, drive, duration, method="rk4", steps_per_period=steps_per_period,
                       initial_displacement_m=z0, initial_velocity_m_per_s=v0)
    return _ledger_from(res, model, float(current_rms_A), float(frequency_Hz))


SETTLE_MAX_PERIODS = 4000
SETTLE_REL = 1e-10


def _voltage_ledger(model: Model, voltage_rms_V: float, frequency_Hz: float, cycles: int, settle: bool,
                    tight: bool) -> PowerLedger:
    """Se drive: settle by marching whole periods (DOPRI5, the electrical state is stiff) to convergence."""
    from resonator.drive import VoltageSine

    drive = VoltageSine(voltage_rms_V, frequency_Hz)
    period = 1.0 / frequency_Hz
    rtol = TIGHT_RTOL if tight else VOLTAGE_RTOL
    kw = dict(method="dopri5", rtol=rtol, atol_m=rtol * ATOL_PER_RTOL_M,
              sample_interval_s=period / DOPRI5_SAMPLES_PER_PERIOD)
    z0 = v0 = i0 = 0.0
    if settle:
        wn = 2.0 * math.pi * model.natural_frequency_Hz
        for _ in range(SETTLE_MAX_PERIODS):
            r = simulate(model, drive, period, initial_displacement_m=z0, initial_velocity_m_per_s=v0,
                         initial_current_A=i0, **kw)
            z1, v1, i1 = r.displacement_m[-1], r.velocity_m_per_s[-1], r.current_A[-1]
            amp = max(0.5 * float(np.ptp(r.displacement_m)), 1e-300)
            change = math.hypot(wn * (z1 - z0), v1 - v0) / (wn * amp)
            z0, v0, i0 = float(z1), float(v1), float(i1)
            if change < SETTLE_REL:
                break
        else:
            raise InputError(f"power_ledger: no steady state within {SETTLE_MAX_PERIODS} periods at "
                             f"{frequency_Hz:g} Hz, {voltage_rms_V:g} V rms")
    res = simulate(model, drive, cycles * period, initial_displacement_m=z0, initial_velocity_m_per_s=v0,
                   initial_current_A=i0, **kw)
    return _ledger_from(res, model, _rms(res.current_A[:-1]), frequency_Hz)


def _ledger_from(res, model: Model, current_rms_A: float, frequency_Hz: float) -> PowerLedger:
    t = res.time_s
    z, v, i, u, g = res.displacement_m, res.velocity_m_per_s, res.current_A, res.voltage_V, res.kem_N_per_A
    p = model.pack()
    m, k, knl, k2 = model.mass_kg, model.stiffness_N_per_m, model.cubic_stiffness_N_per_m3, model.quadratic_stiffness_N_per_m2
    f_int = np.array([force_kernels.internal_force(float(a), float(b), p) for a, b in zip(z, v)])
    accel = (g * i - f_int) / m
    omega = 2.0 * math.pi * frequency_Hz
    if res.drive_mode == "current":
        didt = np.sqrt(2.0) * current_rms_A * omega * np.cos(omega * t)
    elif res.drive_mode == "voltage":
        didt = (u - model.resistance_ohm * i - g * v) / model.inductance_H
    else:
        didt = np.zeros_like(t)  # L = 0: no inductive element
    fc_term = (model.coulomb_force_N * np.tanh(v / model.coulomb_smoothing_m_per_s) * v
               if model.coulomb_force_N else np.zeros_like(v))
    power = {
        "source": u * i,
        "R_b": model.resistance_ohm * i * i,
        "L": model.inductance_H * i * didt,
        "MGY": g * v * i,
        "mass": m * accel * v,
        "spring_k": k * z * v,
        "spring_knl": knl * z ** 3 * v,
        "spring_k2": k2 * z ** 2 * v,
        "R_eq": model.damping_N_s_per_m * v * v,
        "c2": model.quadratic_damping_N_s2_per_m2 * np.abs(v) ** 3,
        "Fc": fc_term,
    }
    stored = {
        "L": 0.5 * model.inductance_H * i * i,
        "mass": 0.5 * m * v * v,
        "spring_k": 0.5 * k * z * z,
        "spring_knl": 0.25 * knl * z ** 4,
        "spring_k2": k2 * z ** 3 / 3.0,
    }
    kinds = {"source": "Sf" if res.drive_mode == "current" else "Se", "R_b": "R", "L": "I", "MGY": "MGY", "mass": "I", "spring_k": "C",
             "spring_knl": "C", "spring_k2": "C", "R_eq": "R", "c2": "R", "Fc": "R"}
    span = t[-1] - t[0]
    e = res.energy_J
    delta = {name: float(e[name][-1] - e[name][0]) for name in e}
    means = {
        "source": delta["source"] / span, "R_b": delta["joule"] / span, "MGY": delta["mgy"] / span,
        "R_eq": delta["damping"] / span, "c2": delta["quadratic_damping"] / span, "Fc": delta["friction"] / span,
    }
    for name in ("L", "mass", "spring_k", "spring_knl", "spring_k2"):
        means[name] = float(stored[name][-1] - stored[name][0]) / span
    elements = tuple(
        ElementPower(name, kinds[name], float(means[name]), _rms(power[name]), _amp(power[name]),
                     float(np.mean(stored[name][:-1])) if name in stored else 0.0)
        for name in power)
    stored_change = float(sum(stored[n][-1] - stored[n][0] for n in stored))
    dissipated = delta["joule"] + delta["damping"] + delta["quadratic_damping"] + delta["friction"]
    residual = closure_residual(delta["source"], stored_change, dissipated, _trapezoid(np.abs(power["source"]), t))
    p_a, p_m = means["source"], means["MGY"]
    p_j = means["R_b"]
    p_md = means["R_eq"] + means["c2"] + means["Fc"]
    p_ic = means["mass"] + means["spring_k"] + means["spring_knl"] + means["spring_k2"]
    p_ic_t = power["mass"] + power["spring_k"] + power["spring_knl"] + power["spring_k2"]
    z2 = float(np.mean(z[:-1] ** 2))
    v2 = float(np.mean(v[:-1] ** 2))
    p_u = {
        "active": p_ic,
        "rms": _rms(p_ic_t[:-1]),
        "amplitude": _amp(p_ic_t),
        "reactive": omega * (m * v2 - k * z2),
        "reactive_magnitude": omega * (m * v2 + k * z2),
    }
    readings = {}
    for name in READINGS:
        pu = p_u[name]
        readings[name] = {
            "P_u_W": float(pu),
            "eta_t": float(pu / p_a) if p_a else 0.0,
            "eta_m": float(pu / p_m) if p_m else 0.0,
            "mechanical_share": float(means["R_eq"] / (means["R_eq"] + abs(pu))) if means["R_eq"] + abs(pu) > 0 else 0.0,
            "text": READING_TEXT[name],
        }
    eta_e = p_m / p_a if p_a else 0.0
    eta_m = p_ic / p_m if p_m else 0.0
    losses = p_j + p_md
    return PowerLedger(
        frequency_Hz=frequency_Hz, current_rms_A=current_rms_A, time_s=t, power_W=power, elements=elements,
        source_energy_J=delta["source"], dissipated_energy_J=dissipated, stored_energy_change_J=stored_change,
        closure_residual=residual, power_source_W=p_a, power_mgy_W=p_m, power_joule_W=p_j,
        power_mech_dissipated_W=p_md, eta_e=eta_e, eta_m=eta_m, eta_t=eta_e * eta_m,
        joule_share=p_j / losses if losses else 0.0, mechanical_share=p_md / losses if losses else 0.0,
        readings=readings, amplitude_m=_amp(z), voltage_rms_V=_rms(u[:-1]),
        current_rms_measured_A=_rms(i[:-1]), apparent_power_VA=_rms(u[:-1]) * _rms(i[:-1]),
        status="ok",
        message=(f"{res.method}: {len(t)} samples over {span / (1.0 / frequency_Hz):.3g} periods, "
                 f"closure residual {residual:.2e}"),
        model=model,
    )
