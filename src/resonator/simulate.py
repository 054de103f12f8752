"""Validated API: transient simulation of the actuator + resonator (fixed-step RK4 or adaptive DOPRI5).

Current drive (the paper's flow source): i(t) imposed, state (z, ż), coil voltage
``U = R_b i + L di/dt + k_em ż``. Voltage drive (a battery): U(t) imposed, the current is a state,
``L di/dt = U − R_b i − k_em ż``; with ``L = 0`` the current is algebraic, ``i = (U − k_em ż)/R_b``.

Voltage drive with L > 0 is stiff: the electrical time constant L/R_b (~2 µs for the paper's coil)
is ~2000 times shorter than the mechanical period. RK4 then takes a step <= L/R_b (stable, slow);
DOPRI5 finds its stability-limited step itself. Since ωL/R_b ~ 3e-3 at resonance
(:mod:`emfield.inductance`), ``L = 0`` is an accurate and fast alternative.

The integrals of every element's power (source, R_b, R_eq, c2, Fc, gyrator) are integrated with
the motion, so :mod:`resonator.power` can close the energy balance without re-quadrature.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from emfield.errors import InputError
from emfield.units import format_quantity
from resonator import _integrator_kernels as integrators
from resonator import force_kernels
from resonator import layout
from resonator._checks import finite_number
from resonator.results import ResultProtocol, result_repr
from resonator.csvwriter import TIME_SERIES_COLUMNS, write_csv
from resonator.drive import Drive, highest_frequency_Hz
from resonator.model import Model

__all__ = ["simulate", "SimulationResult", "METHODS", "divergence_message", "motion_limits_m"]

METHODS = ("rk4", "dopri5")
DEFAULT_STEPS_PER_PERIOD = 128     # RK4: phase error ~ (2π/128)^4/120 per period ~ 5e-8
DEFAULT_SAMPLES_PER_PERIOD = 64    # output sampling of DOPRI5 runs
DEFAULT_RTOL = 1e-9
DEFAULT_MAX_STEPS = 50_000_000
ESCAPE_FACTOR = 2.0                # stop when |z| exceeds 2x the softening escape displacement
HARD_LIMIT_M = 1.0                 # no device of this class moves a metre: the state has diverged
STIFF_STEP_FRACTION = 1.0          # RK4 step <= this x L/R_b in voltage mode (RK4 stable to 2.78)
STEP_REFINEMENTS = 3               # default RK4 step: re-runs at the stiffened-spring period
MAX_OUTPUT_BYTES = 4 * 2 ** 30     # refuse a run whose output would not fit comfortably in memory
MAX_STEPS_TOTAL = 2e10             # ~ an hour of RK4: refuse with the estimate instead of hanging


@dataclass(frozen=True, eq=False)
class SimulationResult(ResultProtocol):
    """Time series of a transient simulation (arrays share the time axis).

    Attributes
    ----------
    time_s : ndarray
        Sample times, s.
    displacement_m, velocity_m_per_s : ndarray
        Magnet displacement z from rest (m) and velocity (m/s).
    current_A, voltage_V : ndarray
        Coil current (A) and terminal voltage (V).
    kem_N_per_A, force_N : ndarray
        Coupling k_em(rest + z) seen at each sample (N/A) and the electromagnetic force k_em·i (N).
    energy_J : dict of str -> ndarray
        Running integrals from t_start of the element powers: 'source' (U i), 'joule' (R_b i²),
        'damping' (R_eq ż²), 'quadratic_damping' (c2 |ż|³), 'friction' (Fc tanh(ż/v_s) ż),
        'mgy' (k_em ż i).
    drive_mode : str
        'current', 'voltage' or 'voltage_algebraic' (L = 0).
    method : str
        'rk4' or 'dopri5'.
    steps, rejected_steps : int
        Accepted and rejected integration steps.
    status : str
        'ok' (failures raise InputError instead).
    message : str
        Human-readable summary.
    model : Model
        The simulated model.
    """

    time_s: np.ndarray
    displacement_m: np.ndarray
    velocity_m_per_s: np.ndarray
    current_A: np.ndarray
    voltage_V: np.ndarray
    kem_N_per_A: np.ndarray
    force_N: np.ndarray
    energy_J: dict
    drive_mode: str
    method: str
    steps: int
    rejected_steps: int
    status: str
    message: str
    model: Any = field(repr=False)

    def __repr__(self) -> str:
        t = self.time_s
        return result_repr(self, method=self.method, drive_mode=self.drive_mode, samples=int(t.size),
                           duration_s=float(t[-1] - t[0]) if t.size else 0.0,
                           max_abs_displacement_m=float(np.nanmax(np.abs(self.displacement_m))) if t.size else 0.0,
                           steps=int(self.steps))

    def to_csv(self, path) -> Path:
        """Write ``time_s,current_A,voltage_V,displacement_m`` (one row per sample, in one piece; the
        parent folders are created); returns the path."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        columns = dict(zip(TIME_SERIES_COLUMNS, (self.time_s, self.current_A, self.voltage_V, self.displacement_m)))
        return write_csv(path, columns, "%.10e")

    def plot(self, path=None):
        """Displacement, current and voltage versus time.

        Returns the matplotlib Figure; it is written to ``path`` (.png, .svg or .pdf) only when one is given.
        """
        from resonator.plotting import plot_simulation

        return plot_simulation(self, path)


def _mode(model: Model, drive) -> int:
    if drive.quantity == "current":
        return layout.MODE_CURRENT
    if model.resistance_ohm <= 0.0:
        raise InputError("voltage drive needs a coil resistance > 0 (Model.resistance_ohm = 0)")
    return layout.MODE_VOLTAGE if model.inductance_H > 0.0 else layout.MODE_VOLTAGE_ALGEBRAIC


_MODE_NAMES = {layout.MODE_CURRENT: "current", layout.MODE_VOLTAGE: "voltage", layout.MODE_VOLTAGE_ALGEBRAIC: "voltage_algebraic"}


def motion_limits_m(model: Model) -> tuple[float, float, float]:
    """(z_min, z_max) covered by the k_em table and the |z| escape limit, m (inf where none applies)."""
    zlo, zhi = model.table_z_range_m
    esc = model.escape_displacement_m()
    zlim = min(HARD_LIMIT_M, ESCAPE_FACTOR * esc) if math.isfinite(esc) else HARD_LIMIT_M
    return zlo, zhi, zlim


def divergence_message(status: int, t_s: float | None, model: Model) -> str:
    """One clear sentence for a kernel failure status (:data:`resonator.layout.MESSAGES`, used by
    simulate and the sweeps): ``t_s`` is the time of the failure, s, or None for a sweep point,
    whose caller names the frequency instead."""
    template = layout.MESSAGES.get(status)
    at = "" if t_s is None else f" at t = {t_s:.6g} s"
    if template is None:
        return f"integrator status {status}{at}"
    zlo, zhi, zlim = motion_limits_m(model)
    esc = model.escape_displacement_m() if status == layout.ST_ESCAPED else math.nan
    return template.format(at=at, zlo=zlo, zhi=zhi, zlim=zlim, esc=esc)


def _drive_period_s(drive) -> float:
    """Period of the drive's highest frequency (a sampled waveform: 64 of its sample intervals)."""
    f = highest_frequency_Hz(drive)
    if f is not None:
        return 1.0 / f
    return float(drive.time_s[1] - drive.time_s[0]) * DEFAULT_SAMPLES_PER_PERIOD


def _time_scale_s(model: Model, drive) -> float:
    """Shortest period that matters: the drive's highest frequency or the natural period."""
    return min(1.0 / model.natural_frequency_Hz, _drive_period_s(drive))


def _step_s(p: np.ndarray, period_s: float, steps_per_period: int, amplitude_m: float) -> float:
    """RK4 step (or DOPRI5 output interval): a whole number of them per quarter drive period, and
    ``steps_per_period`` of them per drive period and per period of the fastest mechanical rate at
    ``amplitude_m`` (natural, stiffened spring, damping), by the sweeps' rule; where the drive is so slow
    that this count passes the kernels' bound, the fast period alone sets the step."""
    omega = 2.0 * math.pi / period_s
    n = int(integrators.steps_per_period_with(steps_per_period, steps_per_period, omega, p, amplitude_m))
    if n < integrators.MAX_STEPS_PER_PERIOD:
        return period_s / (n + n % 4)  # whole quarter periods: the drive's extremes are sample points
    return 2.0 * math.pi / float(integrators.fastest_rate_rad_per_s(p, amplitude_m)) / steps_per_period


def _check_work(where: str, steps: float, samples: float) -> int:
    """Refuse before allocating: the output memory and the step count, with the estimate."""
    mem = (samples + 1.0) * layout.N_STATE * 8.0 * 2.0  # state rows + the derived output arrays
    if not (math.isfinite(mem) and mem <= MAX_OUTPUT_BYTES):
        raise InputError(f"{where}: the output would need about {mem / 2 ** 30:.3g} GiB ({samples:.3g} samples); "
                         f"the limit is {MAX_OUTPUT_BYTES / 2 ** 30:.3g} GiB: shorten the duration or sample "
                         f"less often (sample_interval_s)")
    if not (math.isfinite(steps) and steps <= MAX_STEPS_TOTAL):
        raise InputError(f"{where}: about {steps:.3g} integration steps (limit {MAX_STEPS_TOTAL:.3g}); the "
                         f"duration spans too many periods of the fastest time scale: shorten it")
    return int(math.floor(samples + 1e-9)) if steps < samples else int(math.ceil(steps - 1e-9))


def simulate(model: Model, drive, duration_s: float, *, method: str = "rk4",
             step_s: float | None = None, steps_per_period: int = DEFAULT_STEPS_PER_PERIOD,
             sample_interval_s: float | None = None, rtol: float = DEFAULT_RTOL,
             atol_m: float | None = None, initial_displacement_m: float = 0.0,
             initial_velocity_m_per_s: float = 0.0, initial_current_A: float = 0.0,
             t_start_s: float = 0.0, max_steps: int = DEFAULT_MAX_STEPS) -> SimulationResult:
    """Integrate the model under a drive from an initial state.

    Parameters
    ----------
    model : Model
        The actuator + resonator.
    drive : CurrentSine, CurrentMultisine, CurrentWaveform, VoltageSine, VoltageMultisine or VoltageWaveform
        The source; its ``quantity`` selects current or voltage drive.
    duration_s : float
        Simulated time, s (> 0).
    method : {'rk4', 'dopri5'}
        Fixed-step classical Runge–Kutta or adaptive Dormand–Prince 5(4) with dense output.
    step_s : float, optional
        RK4 step, s (default: shortest period / steps_per_period; <= L/R_b in voltage mode).
    steps_per_period : int
        RK4 steps per shortest period when step_s is not given: the drive, the natural period and,
        once the amplitude is known, the period of the spring's tangent stiffness at that amplitude
        (the run is repeated with the finer step when the spring stiffened); rounded so that a whole
        number of steps spans the drive period.
    sample_interval_s : float, optional
        Output spacing, s (default: the RK4 step, or for dopri5 1/64 of the shortest period, with the
        run repeated at the finer spacing when the spring stiffened). For RK4 it is rounded to a whole
        number of steps.
    rtol : float
        DOPRI5 relative tolerance.
    atol_m : float, optional
        DOPRI5 absolute tolerance on z, m (velocity and current tolerances are scaled from it by the
        time scale); default rtol x 1e-6 m.
    initial_displacement_m, initial_velocity_m_per_s, initial_current_A : float
        Initial state (m, m/s, A; the current only in voltage drive with L > 0).
    t_start_s : float
        Time of the initial state, s (the drive is evaluated at absolute time).
    max_steps : int
        Step budget of the adaptive method.

    Returns
    -------
    SimulationResult

    Raises
    ------
    InputError
        Bad arguments, or the motion diverged / left the k_em table (the message says when and why).
    """
    if not isinstance(model, Model):
        raise InputError(f"simulate: model expected a resonator.Model, got {type(model).__name__}")
    if not isinstance(drive, Drive):
        raise InputError(f"simulate: drive expected one of {[c.__name__ for c in Drive]}, got {type(drive).__name__}")
    if method not in METHODS:
        raise InputError(f"simulate: method expected one of {METHODS}, got {method!r}")
    duration_s = finite_number("simulate", "duration_s", duration_s, positive=True)
    initial_displacement_m = finite_number("simulate", "initial_displacement_m", initial_displacement_m)
    initial_velocity_m_per_s = finite_number("simulate", "initial_velocity_m_per_s", initial_velocity_m_per_s)
    initial_current_A = finite_number("simulate", "initial_current_A", initial_current_A)
    t_start_s = finite_number("simulate", "t_start_s", t_start_s)
    mode = _mode(model, drive)
    p = model.pack()
    d = drive.pack()
    zlo, zhi, zlim = motion_limits_m(model)
    if not (zlo <= initial_displacement_m <= zhi):
        raise InputError(f"simulate: initial_displacement_m = {initial_displacement_m:g} m is outside the "
                         f"k_em table range [{zlo:.4g}, {zhi:.4g}] m")
    y0 = np.zeros(layout.N_STATE)
    y0[layout.Y_Z] = initial_displacement_m
    y0[layout.Y_V] = initial_velocity_m_per_s
    if mode == layout.MODE_VOLTAGE:
        y0[layout.Y_I] = initial_current_A
    t_scale = _time_scale_s(model, drive)
    stiff = model.inductance_H / model.resistance_ohm if mode == layout.MODE_VOLTAGE else math.inf

    if method == "rk4":
        auto_step = step_s is None
        if auto_step:
            if not (isinstance(steps_per_period, (int, np.integer)) and steps_per_period >= 4):
                raise InputError(f"simulate: steps_per_period expected an integer >= 4, got {steps_per_period!r}")
            period = _drive_period_s(drive)
            step_s = min(_step_s(p, period, int(steps_per_period), abs(float(initial_displacement_m))),
                         STIFF_STEP_FRACTION * stiff)
        if not (math.isfinite(step_s) and step_s > 0.0):
            raise InputError(f"simulate: step_s expected a finite number > 0, got {step_s!r}")
        for refinement in range(STEP_REFINEMENTS + 1):
            if auto_step and sample_interval_s is None and duration_s / step_s <= MAX_STEPS_TOTAL:
                # end on duration_s: a whole number of steps, unchanged when it spans whole drive periods
                step_s = duration_s / math.ceil(duration_s / step_s - 1e-9)
            interval = step_s if sample_interval_s is None else float(sample_interval_s)
            if not (math.isfinite(interval) and interval > 0.0):
                raise InputError(f"simulate: sample_interval_s expected > 0, got {sample_interval_s!r}")
            every = max(1, int(round(interval / step_s)))
            h = interval / every if sample_interval_s is not None else step_s
            n_steps = _check_work("simulate", duration_s / h, duration_s / interval)
            n_steps = max(every, (n_steps + every - 1) // every * every)
            out = np.zeros((n_steps // every + 1, layout.N_STATE))
            status, done = integrators.integrate_rk4(y0, float(t_start_s), h, n_steps, every, p, d, mode, zlo, zhi, zlim, out)
            if not auto_step or refinement == STEP_REFINEMENTS:
                break
            # the default step follows the stiffened spring at the amplitude reached, and a divergence
            # that a 4x finer step removes was numerical, not physical
            amp = float(np.max(np.abs(out[: done // every + 1, layout.Y_Z])))
            finer = (min(_step_s(p, period, int(steps_per_period), amp), STIFF_STEP_FRACTION * stiff)
                     if math.isfinite(amp) else 0.25 * step_s)
            if status != layout.ST_OK:
                finer = min(finer, 0.25 * step_s)
            if not finer < 0.9 * step_s:
                break
            step_s = finer
        if status != layout.ST_OK:
            raise InputError("simulate: " + divergence_message(status, t_start_s + done * h, model))
        t = t_start_s + h * every * np.arange(out.shape[0])
        steps, rejected = n_steps, 0
    else:
        auto_interval = sample_interval_s is None
        period = _drive_period_s(drive)
        interval = (_step_s(p, period, DEFAULT_SAMPLES_PER_PERIOD, abs(float(initial_displacement_m)))
                    if auto_interval else float(sample_interval_s))
        if not (math.isfinite(interval) and interval > 0.0):
            raise InputError(f"simulate: sample_interval_s expected > 0, got {sample_interval_s!r}")
        if not (math.isfinite(rtol) and 1e-15 <= rtol < 1.0):
            raise InputError(f"simulate: rtol expected in [1e-15, 1), got {rtol!r}")
        atol_z = rtol * 1e-6 if atol_m is None else float(atol_m)
        if not (math.isfinite(atol_z) and atol_z > 0.0):
            raise InputError(f"simulate: atol_m expected > 0, got {atol_m!r}")
        omega = 2.0 * math.pi / t_scale
        # current tolerance from the force it makes: k_em·δi ~ k·δz
        kem = max(abs(model.kem_rest_N_per_A), 1e-12)
        atol = np.array([atol_z, atol_z * omega, atol_z * model.stiffness_N_per_m / kem])
        h0 = min(t_scale / 100.0, stiff)
        for refinement in range(STEP_REFINEMENTS + 1):
            _check_work("simulate", duration_s / t_scale * 200.0, duration_s / interval)
            # the samples span the duration; the step estimate above only bounds the work
            n_out = int(math.floor(duration_s / interval + 1e-9)) + 1
            t = t_start_s + interval * np.arange(n_out)
            if t[-1] < t_start_s + duration_s * (1 - 1e-12):
                t = np.append(t, t_start_s + duration_s)
            out = np.zeros((t.shape[0], layout.N_STATE))
            status, steps, rejected, t_fail = integrators.integrate_dopri5(y0, float(t_start_s), t, h0, float(rtol), atol,
                                                                 int(max_steps), p, d, mode, zlo, zhi, zlim, out)
            if status != layout.ST_OK:
                raise InputError("simulate: " + divergence_message(status, t_fail, model))
            if not auto_interval or refinement == STEP_REFINEMENTS:
                break
            # the default samples resolve the stiffened spring at the amplitude reached, as RK4's step does
            finer = _step_s(p, period, DEFAULT_SAMPLES_PER_PERIOD, float(np.max(np.abs(out[:, layout.Y_Z]))))
            if not finer < 0.9 * interval:
                break
            interval = finer
    z = out[:, layout.Y_Z].copy()
    v = out[:, layout.Y_V].copy()
    current = np.empty(t.shape[0])
    voltage = np.empty(t.shape[0])
    integrators.coil_outputs(t, out, p, d, mode, current, voltage)
    kem = force_kernels.gain_array(z, p)
    energies = {name: out[:, idx].copy() for name, idx in (
        ("source", layout.Q_SOURCE), ("joule", layout.Q_JOULE), ("damping", layout.Q_DAMP),
        ("quadratic_damping", layout.Q_C2), ("friction", layout.Q_FC), ("mgy", layout.Q_MGY))}
    return SimulationResult(
        time_s=t, displacement_m=z, velocity_m_per_s=v, current_A=current, voltage_V=voltage,
        kem_N_per_A=kem, force_N=kem * current, energy_J=energies, drive_mode=_MODE_NAMES[mode],
        method=method, steps=int(steps), rejected_steps=int(rejected), status="ok",
        message=(f"{method}: {int(steps)} steps ({int(rejected)} rejected), {t.shape[0]} samples over "
                 f"{duration_s:g} s, {_MODE_NAMES[mode]} drive, max |z| = {format_quantity(np.max(np.abs(z)), 'm', 4)}"),
        model=model,
    )
