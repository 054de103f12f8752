"""Validated API: time-domain steady-state frequency sweeps (the paper's Fig. 8/10 experiment, simulated).

For each drive level (sinusoidal current of rms I: i = sqrt(2) I sin(2π f t)) and direction, the
frequencies are visited in order with the state (z, ż at drive phase 0) carried from one frequency
to the next — as in a slow experimental sweep — so the Duffing jumps and the up/down hysteresis
appear. At each frequency, RK4 periods (``steps_per_period`` steps each) are integrated until the
cycle-to-cycle change of the state, in the energy norm ``sqrt((ω_n δz)² + δż²) / (ω_n A)``, and its
geometric extrapolation to the periodic orbit (``e·r/(1−r)``, r the measured contraction per period)
are both below ``tol``; then one more period is recorded and analysed:

* amplitude: half peak-to-peak of the trigonometric interpolant of the recorded samples (extrema
  refined by Newton, so it is not limited by the sample spacing);
* DC offset, harmonics 1..H as ``z_h(t) = A_h sin(h·2πft + φ_h)`` — ``phase_rad`` is φ_1, the phase
  of the displacement fundamental relative to the drive current (≈ 0 far below resonance, −π/2 at
  resonance, → −π above);
* cycle-mean powers of the source, R_b, the gyrator and every mechanical dissipator.

Accuracy: with 64 steps/period the amplitude is within ~2e-5 (linear, closed form) and ~8e-5 (Duffing
with the k_em table, vs 512 steps/period) of the exact steady state. Smoothed Coulomb friction is the
exception: its reversal (width ~v_s/|z̈|) is far shorter than a step at the default v_s = 1e-4 m/s, and the
fixed-step error grows to ~3e-3 (Fc = 20 µN; 2e-5 at v_s = 1e-2 m/s) — raise ``steps_per_period`` or v_s,
or use the harmonic balance, when friction matters at that level.

Independent sweeps (levels × directions) run in parallel on all cores (numba ``prange``;
``parallel=False`` runs the same kernel on one thread).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numba
import numpy as np

from emfield.errors import InputError
from resonator import _integrator_kernels as integrators
from resonator import _sweep_kernels as sweep_loops
from resonator import force_kernels
from resonator import layout
from resonator.results import ResultProtocol, result_repr
from resonator._checks import finite_number, finite_vector
from resonator.csvwriter import SWEEP_COLUMNS, Indexed, write_csv
from resonator.model import Model
from resonator.simulate import divergence_message, motion_limits_m

__all__ = ["sweep", "SweepResult", "METHODS", "DIRECTIONS", "SWEEP_CSV_COLUMNS", "Jump"]

METHODS = ("time", "hb")
DIRECTIONS = ("up", "down", "both")
SWEEP_CSV_COLUMNS = SWEEP_COLUMNS
DEFAULT_STEPS_PER_PERIOD = 64   # RK4 phase error per period ~5e-6 rad: amplitude error ~2e-5 at Q = 13
DEFAULT_TOL = 1e-5              # estimated relative distance to the periodic orbit
DEFAULT_MIN_CYCLES = 3
DEFAULT_MAX_CYCLES = 5000
DEFAULT_HARMONICS = 5
_CSV_FORMATS = ("%.10g", "%.10g", "%.10e", "%s", "%.10f", "%.10e", "%d")   # the columns of SweepResult.to_csv
JUMP_THRESHOLD = 0.25           # relative amplitude change between neighbours that counts as a jump
SQRT2 = math.sqrt(2.0)


@dataclass(frozen=True)
class Jump:
    """A jump of the steady-state amplitude between two neighbouring frequencies of one sweep."""

    current_rms_A: float
    sweep: str
    frequency_from_Hz: float
    frequency_to_Hz: float
    amplitude_from_m: float
    amplitude_to_m: float


@dataclass(frozen=True, eq=False)
class SweepResult(ResultProtocol):
    """Steady-state sweep results; arrays are indexed [level, direction, frequency (ascending)].

    Attributes
    ----------
    frequency_Hz : ndarray (nf,)
        Frequencies, ascending, Hz.
    current_rms_A : ndarray (na,)
        Drive levels (rms of the sinusoidal current), A.
    directions : tuple of str
        'up' and/or 'down'.
    amplitude_m, offset_m, phase_rad : ndarray (na, nd, nf)
        Half peak-to-peak displacement (m), mean displacement (m), fundamental phase vs drive (rad).
    harmonic_amplitude_m, harmonic_phase_rad : ndarray (na, nd, nf, H)
        Harmonics 1..H of z: z_h = A_h sin(h ω t + φ_h) (harmonic balance: evaluated on first access).
    power_W : mapping of str -> ndarray (na, nd, nf)
        Cycle means: 'source' <U i>, 'joule' <R_b i²>, 'mgy' <k_em ż i>, 'damping' <R_eq ż²>,
        'quadratic_damping' <c2|ż|³>, 'friction' <Fc tanh(ż/v_s) ż>, W.
    cycles : ndarray of int (na, nd, nf)
        Periods integrated per point.
    converged : ndarray of bool (na, nd, nf)
        Cycle-to-cycle convergence reached within max_cycles.
    error_estimate : ndarray (na, nd, nf)
        Estimated relative distance of the analysed cycle from the periodic orbit.
    final_state : ndarray (na, nd, 2)
        (z, ż) at drive phase 0 after the last frequency of each sweep (m, m/s): a steady state
        to continue from.
    method : str
        'time' (this engine) or 'hb'.
    status : str
        'ok' or 'not_converged' (some points did not converge: they hold NaN, ``converged`` False).
    message : str
        Summary.
    model : Model
        The swept model.
    fold_passed : ndarray of bool (na, nd, nf)
        The harmonic balance passed a fold (the branch ended) on the way to this point; False for
        the time-domain engine, which has no fold information.
    """

    frequency_Hz: np.ndarray
    current_rms_A: np.ndarray
    directions: tuple
    amplitude_m: np.ndarray
    offset_m: np.ndarray
    phase_rad: np.ndarray
    power_W: Mapping
    cycles: np.ndarray
    converged: np.ndarray
    error_estimate: np.ndarray
    final_state: np.ndarray
    method: str
    status: str
    message: str
    model: Any = field(repr=False, default=None)
    fold_passed: np.ndarray | None = field(repr=False, default=None)
    # (harmonic_amplitude_m, harmonic_phase_rad), or a function giving them when first read
    _harmonics: Any = field(repr=False, default=None)

    _SKIP_FIELDS = ("model",)  # harmonics (lazy) are private; power_W is evaluated

    def __post_init__(self):
        if self.fold_passed is None:
            object.__setattr__(self, "fold_passed", np.zeros(self.amplitude_m.shape, dtype=bool))

    def __repr__(self) -> str:
        f = self.frequency_Hz
        amp = self.amplitude_m
        return result_repr(self, method=self.method, levels=len(self.current_rms_A), directions=tuple(self.directions),
                           frequencies=int(f.size), f_min_Hz=float(f[0]) if f.size else 0.0,
                           f_max_Hz=float(f[-1]) if f.size else 0.0,
                           peak_amplitude_m=float(np.nanmax(amp)) if np.any(np.isfinite(amp)) else float("nan"),
                           converged=f"{int(np.count_nonzero(self.converged))}/{self.converged.size}")

    def _harmonic_arrays(self) -> tuple:
        if callable(self._harmonics):
            object.__setattr__(self, "_harmonics", self._harmonics())
        return self._harmonics

    @property
    def harmonic_amplitude_m(self) -> np.ndarray:
        """Amplitudes A_h of harmonics 1..H of z, (na, nd, nf, H), m."""
        return self._harmonic_arrays()[0]

    @property
    def harmonic_phase_rad(self) -> np.ndarray:
        """Phases φ_h of z_h = A_h sin(h ω t + φ_h), (na, nd, nf, H), rad."""
        return self._harmonic_arrays()[1]

    def _order(self, direction: str) -> np.ndarray:
        """Frequency indices in the order the sweep visited them."""
        idx = np.arange(len(self.frequency_Hz))
        return idx if direction == "up" else idx[::-1]

    def rows(self):
        """Rows (frequency_Hz, current_rms_A, amplitude_m, sweep, phase_rad, offset_m, converged) in sweep order."""
        for a, level in enumerate(self.current_rms_A):
            for d, name in enumerate(self.directions):
                for j in self._order(name):
                    yield (float(self.frequency_Hz[j]), float(level), float(self.amplitude_m[a, d, j]), name,
                           float(self.phase_rad[a, d, j]), float(self.offset_m[a, d, j]),
                           bool(self.converged[a, d, j]))

    def to_csv(self, path) -> Path:
        """Write the sweep schema ``frequency_Hz,current_rms_A,amplitude_m,sweep,phase_rad,offset_m,converged``
        in sweep order (unconverged points: NaN values, converged = 0), in one piece. The parent
        folder must exist."""
        na, nd, nf = len(self.current_rms_A), len(self.directions), len(self.frequency_Hz)
        a = np.repeat(np.arange(na), nd * nf)           # row -> level, direction, frequency index
        d = np.tile(np.repeat(np.arange(nd), nf), na)
        j = np.tile(np.concatenate([self._order(name) for name in self.directions] or [np.empty(0, int)]), na)
        columns = dict(zip(SWEEP_CSV_COLUMNS, (
            Indexed(self.frequency_Hz, j), Indexed(np.asarray(self.current_rms_A, dtype=float), a),
            self.amplitude_m[a, d, j], Indexed(np.array(self.directions, dtype=str), d), self.phase_rad[a, d, j],
            self.offset_m[a, d, j], self.converged[a, d, j].astype(int))))
        return write_csv(path, columns, dict(zip(SWEEP_CSV_COLUMNS, _CSV_FORMATS)))

    def plot(self, path=None, title: str | None = None):
        """Amplitude vs frequency, one colour per level, up solid / down dashed.

        Returns the matplotlib Figure; it is written to ``path`` (.png, .svg or .pdf) only when one is given.
        """
        from resonator.plotting import plot_sweep

        return plot_sweep(self, path, title=title)

    def jumps(self, threshold: float = JUMP_THRESHOLD) -> list[Jump]:
        """Jumps: neighbouring converged points (in sweep order) whose amplitudes differ by more than
        ``threshold`` (relative), where there is evidence of one — the other sweep direction differs
        there by more than ``threshold / 2`` (hysteresis), or the harmonic balance passed a fold there.
        A steep but single-valued curve on a coarse grid is not a jump."""
        dirs = self.directions
        both = set(dirs) == {"up", "down"}

        def swept(values):     # every (level, direction) at once, in sweep order
            return _reverse_down(values, dirs)

        amp, ok, fold = swept(self.amplitude_m), swept(self.converged), swept(self.fold_passed)
        a0, a1 = amp[..., :-1], amp[..., 1:]
        big = ok[..., :-1] & ok[..., 1:] & (np.abs(a1 - a0) > threshold * np.maximum(np.maximum(a0, a1), 1e-300))
        if both:
            # the other direction at the same frequencies, in this direction's order
            other, other_ok = swept(self.amplitude_m[:, ::-1]), swept(self.converged[:, ::-1])
            differs = other_ok & (np.abs(amp - other) > 0.5 * threshold * np.maximum(amp, other))
            evidence = differs[..., :-1] | differs[..., 1:]
        else:
            evidence = np.zeros(big.shape, dtype=bool)
        evidence |= fold[..., 1:]
        out = []
        nf = len(self.frequency_Hz)
        for a, d, k in zip(*np.nonzero(big & evidence)):
            j0, j1 = (k, k + 1) if dirs[d] == "up" else (nf - 1 - k, nf - 2 - k)
            out.append(Jump(float(self.current_rms_A[a]), dirs[d], float(self.frequency_Hz[j0]),
                            float(self.frequency_Hz[j1]), float(a0[a, d, k]), float(a1[a, d, k])))
        return out

    def hysteresis(self) -> np.ndarray:
        """Per level: max |A_up − A_down| / max A over the band (0 without both directions)."""
        if set(self.directions) != {"up", "down"}:
            return np.zeros(len(self.current_rms_A))
        u = self.directions.index("up")
        d = self.directions.index("down")
        diff = np.abs(self.amplitude_m[:, u] - self.amplitude_m[:, d])
        both = self.converged[:, u] & self.converged[:, d]
        diff = np.where(both, diff, 0.0).max(axis=1)
        return diff / np.maximum(np.where(self.converged, self.amplitude_m, 0.0).max(axis=(1, 2)), 1e-300)

    def peak_frequency_Hz(self) -> np.ndarray:
        """Frequency of the largest converged amplitude per (level, direction), Hz."""
        return self.frequency_Hz[np.argmax(np.where(self.converged, self.amplitude_m, -np.inf), axis=2)]


def _reverse_down(values: np.ndarray, directions) -> np.ndarray:
    """[level, direction, frequency, ...] arrays between ascending frequency and sweep order (a
    down sweep visits frequency nf-1-k at step k; the map is its own inverse); a copy."""
    out = np.array(values, copy=True)
    for d, name in enumerate(directions):
        if name == "down":
            out[:, d] = out[:, d, ::-1].copy()
    return out


def _check_array(name: str, values, positive: bool) -> np.ndarray:
    return finite_vector("sweep", name, values, positive=positive, nonneg=not positive)


# Options of each method (keyword name -> default); an option of the other method is an error.
_TIME_OPTIONS = {"steps_per_period": DEFAULT_STEPS_PER_PERIOD, "tol": DEFAULT_TOL, "min_cycles": DEFAULT_MIN_CYCLES,
                 "max_cycles": DEFAULT_MAX_CYCLES, "harmonics": DEFAULT_HARMONICS, "parallel": True,
                 "accelerate": True, "initial_displacement_m": 0.0, "initial_velocity_m_per_s": 0.0}
_HB_OPTIONS = {"harmonics": None, "tol": None}


def sweep(model: Model, frequency_Hz: Sequence[float], current_rms_A, direction: str = "both", *,
          method: str = "time", **options) -> SweepResult:
    """Steady-state response over frequencies × drive levels, up and/or down, state carried.

    One call for both engines, in the manner of ``scipy.integrate.solve_ivp(method=...)``: the
    same drive, the same default direction and one :class:`SweepResult` with the same array shapes.

    Parameters
    ----------
    model : Model
        The actuator + resonator (current drive; with constant coupling and kem_rest_N_per_A = 1 the
        "current" is a force in N).
    frequency_Hz : sequence of float
        Frequencies, Hz (> 0); sorted ascending internally, swept in the requested direction(s).
    current_rms_A : float or sequence of float
        Drive levels, rms of the sinusoidal current i = √2·I_rms·sin(2π f t), A (>= 0).
    direction : {'up', 'down', 'both'}
        Sweep direction(s).
    method : {'time', 'hb'}
        'time': RK4 periods until the cycle-to-cycle change is below ``tol`` (this module).
        'hb': branch-following harmonic balance (:func:`resonator.hb.sweep_packed`), with the jumps
        integrated in the time domain.
    **options
        method='time': ``steps_per_period`` (int, minimum RK4 steps per drive period, even,
        >= 16; raised where the natural or stiffened-spring period is shorter), ``tol`` (relative
        distance to the periodic orbit), ``min_cycles``, ``max_cycles`` (periods per frequency),
        ``harmonics`` (reported displacement harmonics), ``parallel`` (bool, all cores),
        ``accelerate`` (bool, secant extrapolation of transients), ``initial_displacement_m``,
        ``initial_velocity_m_per_s`` (state at the first frequency, m and m/s).
        method='hb': ``harmonics`` (H of the Fourier ansatz) and ``tol`` (Newton step / |x|).

    Returns
    -------
    SweepResult
        Points that did not converge hold NaN and ``converged`` False; they are never data.

    Raises
    ------
    InputError
        Bad arguments, an option of the other method, or a divergence (softening escape,
        leaving the k_em table) — the same error for both methods.
    """
    if method not in METHODS:
        raise InputError(f"sweep: method expected one of {METHODS}, got {method!r}")
    allowed = _TIME_OPTIONS if method == "time" else _HB_OPTIONS
    unknown = sorted(set(options) - set(allowed))
    if unknown:
        other = "'hb'" if method == "time" else "'time'"
        known = set(_TIME_OPTIONS) | set(_HB_OPTIONS)
        what = "an option of method=" + other + " only" if set(unknown) <= known else "not a sweep option"
        raise InputError(f"sweep: {unknown[0]!r} is {what}; method={method!r} takes "
                         f"{', '.join(sorted(allowed))}")
    if not isinstance(model, Model):
        raise InputError(f"sweep: model expected a resonator.Model, got {type(model).__name__}")
    if direction not in DIRECTIONS:
        raise InputError(f"sweep: direction expected one of {DIRECTIONS}, got {direction!r}")
    f = np.sort(_check_array("frequency_Hz", frequency_Hz, positive=True))
    levels = _check_array("current_rms_A", np.atleast_1d(current_rms_A), positive=False)
    if method == "hb":
        return _sweep_hb(model, f, levels, direction, **{**_HB_OPTIONS, **options})
    return _sweep_time(model, f, levels, direction, **{**_TIME_OPTIONS, **options})


MAX_SWEEP_STEPS = 5e10  # ~ 10 minutes of RK4 on one core: refuse with the estimate instead


def _check_time_scales(model: Model, p: np.ndarray, f: np.ndarray, steps_per_period: int, sweeps: int,
                       min_cycles: int) -> None:
    """Refuse a time-domain sweep whose fastest mechanical rate makes the RK4 work absurd (a unit
    slip in the mass or stiffness, usually), with the estimate, before integrating anything."""
    n = int(integrators.steps_per_period_for(steps_per_period, 2.0 * math.pi * float(f[0]), p, 0.0))
    work = float(n) * f.size * sweeps * min_cycles
    if n < integrators.MAX_STEPS_PER_PERIOD and work <= MAX_SWEEP_STEPS:
        return
    rate = float(integrators.fastest_rate_rad_per_s(p, 0.0))
    raise InputError(
        f"sweep: the fastest time scale of the model (natural frequency {model.natural_frequency_Hz:.3g} Hz, "
        f"damping rate R/m = {model.damping_N_s_per_m / model.mass_kg:.3g} 1/s, from mass {model.mass_kg:g} kg, "
        f"stiffness {model.stiffness_N_per_m:g} N/m, damping {model.damping_N_s_per_m:g} N s/m) is "
        f"{rate / (2.0 * math.pi * float(f[0])):.3g} times faster than the drive at {float(f[0]):g} Hz: about "
        f"{work:.3g} RK4 steps would be needed (limit {MAX_SWEEP_STEPS:.3g}); check the units of the mass and "
        f"stiffness, or use method='hb'")


def _sweep_time(model: Model, f: np.ndarray, levels: np.ndarray, direction: str, *, steps_per_period: int,
                tol: float, min_cycles: int, max_cycles: int, harmonics: int, parallel: bool, accelerate: bool,
                initial_displacement_m: float, initial_velocity_m_per_s: float) -> SweepResult:
    """The time-domain engine of :func:`sweep` (arguments validated there, f ascending)."""
    if not (isinstance(steps_per_period, (int, np.integer)) and steps_per_period >= 16 and steps_per_period % 2 == 0):
        raise InputError(f"sweep: steps_per_period expected an even integer >= 16, got {steps_per_period!r}")
    if not (isinstance(harmonics, (int, np.integer)) and 1 <= harmonics <= steps_per_period // 2 - 1):
        raise InputError(f"sweep: harmonics expected an integer in [1, {steps_per_period // 2 - 1}], got {harmonics!r}")
    if not (math.isfinite(tol) and 0.0 < tol < 1.0):
        raise InputError(f"sweep: tol expected in (0, 1), got {tol!r}")
    if not (isinstance(min_cycles, (int, np.integer)) and isinstance(max_cycles, (int, np.integer))
            and 2 <= min_cycles <= max_cycles):
        raise InputError(f"sweep: expected integers 2 <= min_cycles <= max_cycles, got {min_cycles!r}, {max_cycles!r}")
    dirs = ("up", "down") if direction == "both" else (direction,)
    na, nd, nf = levels.size, len(dirs), f.size
    freqs = np.empty((na * nd, nf))
    amps = np.empty(na * nd)
    for a in range(na):
        for d, name in enumerate(dirs):
            freqs[a * nd + d] = f if name == "up" else f[::-1]
            amps[a * nd + d] = SQRT2 * levels[a]
    zlo, zhi, zlim = motion_limits_m(model)
    if not (zlo <= initial_displacement_m <= zhi):
        raise InputError(f"sweep: initial_displacement_m = {initial_displacement_m:g} m is outside the k_em "
                         f"table range [{zlo:.4g}, {zhi:.4g}] m")
    p = model.pack()
    ns = na * nd
    _check_time_scales(model, p, f, int(steps_per_period), ns, int(min_cycles))
    scalars = np.zeros((ns, nf, layout.N_SCALARS))
    h_amp = np.zeros((ns, nf, harmonics))
    h_ph = np.zeros((ns, nf, harmonics))
    z0 = np.full(ns, float(initial_displacement_m))
    v0 = np.full(ns, float(initial_velocity_m_per_s))
    threads = numba.get_num_threads()
    if not (parallel and ns > 1):
        numba.set_num_threads(1)
    try:
        settings = sweep_loops.SweepSettings(int(steps_per_period), float(tol), int(min_cycles), int(max_cycles),
                                   int(harmonics), bool(accelerate))
        sweep_loops.sweep_parallel(p, freqs, amps, settings, sweep_loops.MotionLimits(float(zlo), float(zhi), float(zlim)), z0, v0,
                         sweep_loops.SweepOut(scalars, h_amp, h_ph), int(force_kernels.accel_kind_of(p)))
    finally:
        numba.set_num_threads(threads)
    status = scalars[..., layout.S_STATUS].astype(int)
    bad = (status != layout.ST_OK) & (status != layout.ST_NOT_CONVERGED)
    if np.any(bad):
        s, j = np.argwhere(bad)[0]
        code = int(status[s, j])
        level = levels[s // nd]
        where = f"sweep: at {level * 1e3:.4g} mA rms, {dirs[s % nd]} sweep, {freqs[s, j]:.6g} Hz: "
        if code == layout.ST_MAX_STEPS:
            raise InputError(where + f"the RK4 integration stays unstable at the finest step tried: the spring "
                             f"stiffens too much at the response amplitude (k_nl = {model.cubic_stiffness_N_per_m3:g} "
                             f"N/m^3, k2 = {model.quadratic_stiffness_N_per_m2:g} N/m^2) for a step of the drive "
                             f"period's scale; check the units of the non-linear stiffness, or use method='hb'")
        raise InputError(where + divergence_message(code, None, model))

    def grid(values: np.ndarray) -> np.ndarray:
        """(ns, nf, ...) in sweep order -> (na, nd, nf, ...) at ascending frequency."""
        out = values.reshape((na, nd, nf) + values.shape[2:]).copy()
        for d, name in enumerate(dirs):
            if name == "down":
                out[:, d] = out[:, d, ::-1]
        return out

    sc = grid(scalars)
    converged = sc[..., layout.S_STATUS].astype(int) == layout.ST_OK
    n_bad = int(np.count_nonzero(~converged))
    h_amp, h_ph = grid(h_amp), grid(h_ph)
    for values in (sc[..., :layout.S_CYCLES], h_amp, h_ph):
        values[~converged] = np.nan  # the last period of an unconverged point is not a steady state
    total_cycles = int(sc[..., layout.S_CYCLES].sum())
    message = (f"time-domain sweep: {na} level(s) x {nd} direction(s) x {nf} frequencies, "
               f"{steps_per_period} RK4 steps/period, {total_cycles} periods in total")
    if n_bad:
        message += (f"; {n_bad} point(s) did not converge within {max_cycles} periods (written as NaN; "
                    f"increase max_cycles)")
    return SweepResult(
        frequency_Hz=f, current_rms_A=levels, directions=dirs,
        amplitude_m=sc[..., layout.S_AMPLITUDE], offset_m=sc[..., layout.S_OFFSET],
        phase_rad=h_ph[..., 0], _harmonics=(h_amp, h_ph),
        power_W={"source": sc[..., layout.S_P_SOURCE], "joule": sc[..., layout.S_P_JOULE], "mgy": sc[..., layout.S_P_MGY],
                 "damping": sc[..., layout.S_P_DAMP], "quadratic_damping": sc[..., layout.S_P_C2],
                 "friction": sc[..., layout.S_P_FC]},
        cycles=sc[..., layout.S_CYCLES].astype(int), converged=converged, error_estimate=sc[..., layout.S_ERROR],
        final_state=np.stack([z0, v0], axis=-1).reshape(na, nd, 2),
        method="time", status="ok" if n_bad == 0 else "not_converged", message=message, model=model,
    )


HB_POWER_SAMPLES = 64  # time samples per period for the cycle-mean powers of an HB solution
POWER_NAMES = ("source", "joule", "mgy", "damping", "quadratic_damping", "friction")


class _DeferredPowers(Mapping):
    """The ``power_W`` mapping of a harmonic-balance sweep, evaluated on first access: a sweep
    that only needs amplitudes (the CLI, the diagnosis) does not pay for the cycle means."""

    def __init__(self, fill, shape):
        self._fill = fill
        self._shape = shape
        self._values = None

    def _get(self) -> dict:
        if self._values is None:
            self._values = {k: np.full(self._shape, np.nan) for k in POWER_NAMES}
            self._fill(self._values)
            self._fill = None
        return self._values

    def __getitem__(self, key):
        return self._get()[key]

    def __iter__(self):
        return iter(POWER_NAMES)

    def __len__(self):
        return len(POWER_NAMES)


def _hb_powers(model: Model, p, coeffs, omega, u_peak, theta, out, idx) -> None:
    """Cycle-mean powers of the HB rows (Fourier series ``coeffs``, one row per ω) on the samples
    ``theta`` of the cos drive, into ``out[name][idx]`` — all rows at once."""
    hs = np.arange(1, (coeffs.shape[1] - 1) // 2 + 1)
    cos_t = np.cos(np.outer(hs, theta))              # (H, S)
    sin_t = np.sin(np.outer(hs, theta))
    a, b = coeffs[:, 1::2], coeffs[:, 2::2]
    z = coeffs[:, :1] + a @ cos_t + b @ sin_t        # (rows, S)
    v = omega[:, None] * ((hs * b) @ cos_t - (hs * a) @ sin_t)
    i = u_peak * np.cos(theta)
    g = force_kernels.gain_array(z.ravel(), p).reshape(z.shape)
    joule = np.mean(model.resistance_ohm * i * i)
    mgy = np.mean(g * v * i, axis=1)
    out["joule"][idx] = joule
    out["mgy"][idx] = mgy
    out["source"][idx] = joule + mgy
    out["damping"][idx] = np.mean(model.damping_N_s_per_m * v * v, axis=1)
    out["quadratic_damping"][idx] = np.mean(model.quadratic_damping_N_s2_per_m2 * np.abs(v) ** 3, axis=1)
    out["friction"][idx] = (np.mean(model.coulomb_force_N * np.tanh(v / model.coulomb_smoothing_m_per_s) * v,
                                    axis=1) if model.coulomb_force_N else 0.0)


def _sweep_hb(model: Model, f: np.ndarray, levels: np.ndarray, direction: str, *, harmonics, tol) -> SweepResult:
    """The harmonic-balance engine of :func:`sweep` (:func:`resonator.hb.sweep_packed` of every level,
    solved into one buffer).

    Harmonics, phases and offsets come from the HB Fourier series; the cycle-mean powers are
    evaluated from it on ``HB_POWER_SAMPLES`` points per period. HB uses the drive i = U cos ωt; the
    reported phases are already in the shared convention (docs/architecture.md) and ``final_state``
    is given at the phase-0 point of the sin drive used here.
    """
    from resonator import hb

    p = model.pack()
    # the checks and defaults of hb.sweep_packed, once for all levels
    H, N = hb._check_harmonics(hb.DEFAULT_HARMONICS if harmonics is None else harmonics, None, p)
    tol = hb.DEFAULT_TOL if tol is None else finite_number("sweep", "tol", tol, positive=True)
    u_peaks = SQRT2 * levels
    lv = hb._sweep_levels(p, u_peaks, f, direction, H, N, tol, stop_on_divergence=True)
    dirs = lv.directions
    na, nd, nf = levels.size, len(dirs), f.size
    shape = (na, nd, nf)
    messages = []
    status = "ok"
    for a, level in enumerate(levels):
        code = lv.level_status(a)
        if code in hb._DIVERGED:
            # the same error as the time engine: the level, the sweep and the frequency it failed at
            d = next(d for d in range(nd) if lv.status[a, d] == code)
            f_fail = float(lv.sweep_Hz(d)[min(int(lv.done[a, d]), nf - 1)])
            raise InputError(f"sweep: at {level * 1e3:.4g} mA rms, {dirs[d]} sweep, {f_fail:.6g} Hz: "
                             + divergence_message(code, None, model))
        if code != layout.ST_OK:
            messages.append(f"{level * 1e3:.4g} mA rms: " + "; ".join(lv.failure_messages(a, p)))
    # rows in sweep order -> ascending frequency (row k of a down sweep is frequency nf-1-k)
    solved_rows = np.arange(nf) < lv.done[:, :, None]
    if (lv.done < nf).any() or (lv.status != layout.ST_OK).any():
        status = "not_converged"

    def grid(rows, fill) -> np.ndarray:
        # points the continuation did not reach stay ``fill``: an unsolved steady state is not data
        mask = solved_rows.reshape(shape + (1,) * (np.ndim(rows) - 3))
        return _reverse_down(np.where(mask, rows, fill), dirs)

    coeffs = lv.coefficients_m
    solved = grid(True, False)
    folds = grid(lv.jumped, False)
    amp = grid(0.5 * (lv.zmax_m - lv.zmin_m), np.nan)
    off = grid(coeffs[..., 0], np.nan)
    ph = grid(hb._fundamental_phase(coeffs.reshape(-1, coeffs.shape[-1])).reshape(shape), np.nan)
    # (z, ż) at the sin-drive phase 0 (cos-drive phase -π/2) after the last solved row of each sweep
    final = np.zeros((na, nd, 2))
    has = lv.done > 0
    if has.any():
        last = np.maximum(lv.done - 1, 0)
        c = np.take_along_axis(coeffs, last[:, :, None, None], axis=2)[:, :, 0]        # (na, nd, 2H+1)
        w = 2.0 * np.pi * np.stack([lv.sweep_Hz(d)[last[:, d]] for d in range(nd)], axis=1)   # (na, nd)
        t0 = -0.5 * np.pi
        hs = np.arange(1, H + 1)
        z0 = c[..., 0] + np.sum(c[..., 1::2] * np.cos(hs * t0) + c[..., 2::2] * np.sin(hs * t0), axis=-1)
        v0 = np.sum(hs * w[..., None] * (c[..., 2::2] * np.cos(hs * t0) - c[..., 1::2] * np.sin(hs * t0)), axis=-1)
        final[..., 0] = np.where(has, z0, 0.0)
        final[..., 1] = np.where(has, v0, 0.0)
    n_harm = hb.REPORTED_HARMONICS
    theta = 2.0 * np.pi * np.arange(HB_POWER_SAMPLES) / HB_POWER_SAMPLES

    def harmonics() -> tuple:
        # read from the HB series only when asked for: the CLI and the fits do not need them
        h_amp, h_ph = hb._harmonics(coeffs.reshape(-1, coeffs.shape[-1]), H)
        return grid(h_amp.reshape(shape + (n_harm,)), np.nan), grid(h_ph.reshape(shape + (n_harm,)), np.nan)

    def fill(out: dict) -> None:
        for a in range(na):
            for d in range(nd):
                k = int(lv.done[a, d])
                if k:
                    idx = np.arange(k) if dirs[d] == "up" else nf - 1 - np.arange(k)
                    _hb_powers(model, p, coeffs[a, d, :k], 2.0 * np.pi * f[idx], float(u_peaks[a]), theta,
                               {name: v[a, d] for name, v in out.items()}, idx)

    message = (f"harmonic-balance sweep: {na} level(s) x {nd} direction(s) x {nf} frequencies"
               + ("; " + "; ".join(messages) if messages else ""))
    return SweepResult(
        frequency_Hz=f, current_rms_A=levels, directions=dirs, amplitude_m=amp, offset_m=off, phase_rad=ph,
        _harmonics=harmonics, power_W=_DeferredPowers(fill, shape),
        cycles=np.zeros(shape, dtype=int), converged=solved, error_estimate=np.where(solved, 0.0, np.nan),
        final_state=final, fold_passed=folds,
        method="hb", status=status, message=message, model=model,
    )
