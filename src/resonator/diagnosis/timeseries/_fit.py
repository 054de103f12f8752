"""Validated API, private to :mod:`resonator.diagnosis.timeseries`: the output-error fit of a driven time series
(result classes, the problem, start values, the least-squares fit and the simulation of a fit)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any, Sequence

import numpy as np
from scipy.optimize import least_squares

from emfield.errors import InputError
from resonator._checks import json_text, plain
from resonator import layout
from resonator import force_kernels
from resonator.diagnosis.timeseries import _inverse as inverse
from resonator.diagnosis.timeseries import _kernels as ts_kernels
from resonator.diagnosis.common.vocabulary import BASE_POSITIONS, EFFECTS

DRIVE_KINDS = ("force", "current", "base_acceleration")
INTERPOLATIONS = ("band_limited", "cubic", "linear", "zoh")
# measured-data drive column (CSV) -> drive_kind
DRIVE_COLUMN_KINDS = {"force_N": "force", "current_A": "current",
                      "base_acceleration_m_s2": "base_acceleration"}
_INTERP_CODE = {"zoh": ts_kernels.INTERP_ZOH, "linear": ts_kernels.INTERP_LINEAR, "cubic": ts_kernels.INTERP_CUBIC}

MIN_SAMPLES = 64
# The diagnosis fits on the first 70 % and scores on the rest: a record of 150 samples (a phone
# camera's few seconds) leaves 45 held-out samples, enough for the held-out test of
# _ts_selection (its standard error counts the residual's correlation).
MIN_DIAGNOSIS_SAMPLES = 150
MIN_HELDOUT_SAMPLES = 45
# Relative spread of the sample interval tolerated as "uniform" (CSV rounding of time stamps).
UNIFORM_TOLERANCE = 1e-3
MAX_GAP_SAMPLES = 10           # longest run of left-out samples that is filled (see _fill_gaps)
# The drive in a gap: a generator of a few tones (sine, multisine) is filled from their least-squares
# fit to the measured samples when the tones explain it to this share of its rms; else linearly
MAX_DRIVE_TONES = 8
TONE_PEAK_FRACTION = 0.1       # spectral peaks above this share of the largest are the tones (the gaps
                               # modulate the filled record: side peaks of a few per cent)
TONE_FIT_RTOL = 0.01
# RK4 sub-steps: at least this many per resonance period, never fewer than MIN_SUBSTEPS (RK4's
# local error then stays ~1e-6 of the response).
SUBSTEPS_PER_PERIOD = 16
MIN_SUBSTEPS = 2
MAX_SUBSTEPS = 64
# Reflection padding (samples) of the Fourier interpolation, against wrap-around at the record ends.
BAND_LIMITED_PAD = 512
# Simulations beyond this multiple of the largest measured displacement count as diverged.
Z_LIMIT_FACTOR = 1e3
# Coulomb friction smoothing speed as a fraction of the rms velocity: sharp enough to act as
# sign(v) for 97 % of the motion, smooth enough for the fixed-step RK4 (no stiffness blow-up).
# Used where the record cannot be differentiated; otherwise see _friction_problem.
FRICTION_SMOOTHING_FRACTION = 0.03
# Where it can: v_ε as small as the RK4 sub-step allows. Below v_ε the friction is a damper
# Fc/v_ε, a rate λ = Fc/(m·v_ε); the sub-step keeps h·λ <= FRICTION_STEP_RATE for a friction up to
# FRICTION_MARGIN times the equation-error estimate, with at most MAX_FRICTION_SUBSTEPS sub-steps.
# RK4 is stable on a damper up to h·λ ≈ 2.79; a fit step beyond it diverges and is rejected.
FRICTION_STEP_RATE = 2.0
FRICTION_MARGIN = 2.0
MAX_FRICTION_SUBSTEPS = 8
# No spring: a closed-form stiffness below this share of m·ω² at the lowest excited frequency (or
# negative by no more than this share at the highest) is a free mass, started at k = 0; the fit
# keeps k >= 0.
FREE_MASS_TOLERANCE = 0.05
# Scale of the stiffness in the fit: never below this share of m·ω² at the top of the drive band,
# so that k -> 0 keeps a well-conditioned step (it is far below any real spring's k).
STIFFNESS_SCALE_FLOOR = 0.01
# Excited FFT bins for the closed-form linear start: drive power above this fraction of the peak.
EXCITED_BIN_FRACTION = 1e-4
LEAKAGE_BINS = 3
# The ARX start (_linear_arx) needs regressors that are not nearly collinear (a steady sine is).
ARX_MIN_SINGULAR = 1e-6
# Equation-error start values: derivatives band-limited to this factor times the motion's band.
EE_BAND_FACTOR = 1.2
FD_STEP = 1e-6                 # forward-difference step in scaled parameter units
# Relative tolerance of the least squares (cost and step): the selection compares rms errors to a
# few per cent, so 1e-7 of the cost is far below anything that matters.
LSQ_TOL = 1e-7
SHORT_HORIZON_FRACTION = 0.2   # first stage of the growing-horizon fit (see _fit_staged)
NOISE_FLOOR_MARGIN = 1.15      # a fit within this factor of the noise floor needs no second attempt
NOISE_BAND_FACTOR = 2.0        # noise floor measured above this factor times the motion's band
MAX_NFEV = 60                  # least-squares evaluations per fit
MAX_NFEV_CANDIDATE = 40        # ... per candidate fit in the diagnosis (they start near the optimum)
DEFAULT_HOLDOUT_FRACTION = 0.3
DEFAULT_INITIAL_SAMPLES = 50

# What the displacement of a base-excited record holds: the magnet relative to the base, or in the
# room (the base's displacement is then integrated from its acceleration, see _relative_position).
POSITIONS = BASE_POSITIONS
BASE_INTEGRATION_SUBSTEPS = 8  # points per sample of that double integral

_GAIN_NAMES = {"force": "force_gain", "current": "kem_rest_N_per_A",
               "base_acceleration": "base_gain_kg"}


# ------------------------------------------------------------------------------------------------
# results
@dataclass(frozen=True)
class TimeSeriesFit:
    """Output-error fit of one model structure to a time series.

    Parameters
    ----------
    effects : tuple of str
        Extensions fitted on top of the linear model (names of :data:`EFFECTS`).
    labels : tuple of str
        The same with the sign where it matters (``cubic_stiffness:hardening``).
    drive_kind : str
        ``force`` (drive in N), ``current`` (A) or ``base_acceleration`` (m/s²).
    params, uncertainty : dict of str to float
        Fitted parameters in SI units (names carry the unit) and their 1-sigma uncertainty from the
        Jacobian at the optimum scaled by the residual variance (0 for fixed parameters). The
        residuals are coloured, so these are lower bounds.
    p : ndarray
        Packed parameter array of :mod:`resonator.layout` at the optimum.
    force_offset_N, initial_state : float, tuple
        Time-series extension parameters: constant force offset (N); (z0 m, v0 m/s) at time_s[0].
    input_interpolation : str
        Reconstruction of the input between samples.
    substeps : int
        RK4 sub-steps per sample.
    sample_interval_s : float
        Sample interval, s.
    n_fit_samples : int
        Samples used by the fit (the first ones); the rest is held out.
    rms_error_m, heldout_rms_error_m : float, float or None
        Simulation rms error on the fitted part and on the held-out rest, m (None: nothing held out).
    simulated_m, residual_m : ndarray
        Simulated displacement over the whole record (m) and simulated minus measured (m).
    n_parameters : int
        Number of fitted parameters (initial state included).
    bic : float
        Bayesian information criterion on the fitted part, n·ln(mse) + k·ln(n).
    nfev : int
        Simulations used by the optimiser (Jacobians not counted).
    status : str
        ``ok``, ``max_iterations``, ``diverged`` or ``ill_conditioned``.
    message : str
        One sentence on how the fit went.
    """

    effects: tuple[str, ...]
    labels: tuple[str, ...]
    drive_kind: str
    params: dict
    uncertainty: dict
    p: np.ndarray = field(repr=False)
    force_offset_N: float
    initial_state: tuple[float, float]
    input_interpolation: str
    substeps: int
    sample_interval_s: float
    n_fit_samples: int
    rms_error_m: float
    heldout_rms_error_m: float | None
    simulated_m: np.ndarray = field(repr=False)
    residual_m: np.ndarray = field(repr=False)
    n_parameters: int
    bic: float
    nfev: int
    status: str
    message: str


@dataclass(frozen=True)
class TimeSeriesSimulation:
    """A free-run simulation of a fitted model driven by a sampled input.

    Parameters
    ----------
    time_s : ndarray
        Sample times, s.
    displacement_m : ndarray
        Simulated displacement at the sample times, m.
    initial_state : tuple of float
        (z0 in m, v0 in m/s) used at time_s[0].
    rms_error_m : float or None
        RMS of simulated minus measured after the initialisation samples, m (None without data).
    status, message : str
        ``ok`` or ``diverged``, and one sentence.
    """

    time_s: np.ndarray = field(repr=False)
    displacement_m: np.ndarray = field(repr=False)
    initial_state: tuple[float, float]
    rms_error_m: float | None
    status: str
    message: str


@dataclass(frozen=True)
class CandidateResult:
    """One candidate structure in the diagnosis, fitted on the first part of the record.

    Parameters
    ----------
    effects, labels : tuple of str
        The extensions and their signed labels.
    fit : TimeSeriesFit
        The fit (its ``heldout_rms_error_m`` is the out-of-sample score).
    heldout_rms_error_m : float
        Held-out simulation rms error, m.
    gain : float
        Baseline held-out rms error divided by this candidate's.
    delta_bic : float
        BIC of the candidate minus the baseline's (negative: preferred).
    significant : bool
        Whether it beats the baseline beyond the noise (see module constants).
    """

    effects: tuple[str, ...]
    labels: tuple[str, ...]
    fit: TimeSeriesFit = field(repr=False)
    heldout_rms_error_m: float
    gain: float
    delta_bic: float
    significant: bool


@dataclass(frozen=True)
class TimeSeriesDiagnosis:
    """Time-series diagnosis: baseline, candidates, held-out selection, gain and cause.

    Parameters
    ----------
    baseline : TimeSeriesFit
        Linear model fitted on the whole record (held-out score from the split fit).
    baseline_split : TimeSeriesFit
        Linear model fitted on the first part only.
    candidates : tuple of CandidateResult
        Every candidate, fitted on the first part and scored on the held-out rest.
    selected : tuple of str
        Labels of the selected extensions (empty when the linear model is adequate).
    selected_fit : TimeSeriesFit or None
        The selected structure fitted on the whole record (None when nothing is selected).
    gain : float
        Held-out rms error of the baseline over that of the selected model (1.0 when none).
    gain_per_segment : tuple of float
        The same on N_GAIN_SEGMENTS consecutive parts of the held-out data.
    ambiguous_with : tuple of tuple of str
        Other candidate label sets that explain the held-out data as well as the selection.
    separating_measurement : str
        Which measurement would separate ambiguous candidates ('' when not ambiguous).
    discrepancies : tuple of dict
        Features of the baseline residual: {feature, value, unit, significant, text}.
    noise_rms_m : float
        Noise level, m: the record's model-free noise floor (spectrum above the motion's band) where
        it can be measured and is the smaller, else the smallest in-sample rms error of all fits.
    input_interpolation : str
        Input reconstruction used (chosen by held-out error when 'auto').
    interpolation_heldout_m : dict of str to float
        With 'auto': held-out rms error of the simplest candidate per input reconstruction, m.
    holdout_start_index : int
        First held-out sample.
    equation_error : dict
        Where the record can be differentiated: per single effect, the inverse-dynamics (equation
        error) screen {coefficient, t_value, residual_drop} and whether it names the effect; empty
        otherwise.
    cause : str
        One sentence naming the cause with numbers.
    timings_s : dict
        Wall time per stage, s.
    status, message : str
        ``ok`` or ``degraded`` (a fit did not converge cleanly), and one sentence.
    """

    baseline: TimeSeriesFit = field(repr=False)
    baseline_split: TimeSeriesFit = field(repr=False)
    candidates: tuple[CandidateResult, ...] = field(repr=False)
    selected: tuple[str, ...]
    selected_fit: TimeSeriesFit | None = field(repr=False)
    gain: float
    gain_per_segment: tuple[float, ...]
    ambiguous_with: tuple[tuple[str, ...], ...]
    separating_measurement: str
    discrepancies: tuple[dict, ...]
    noise_rms_m: float
    input_interpolation: str
    interpolation_heldout_m: dict
    holdout_start_index: int
    cause: str
    timings_s: dict
    status: str
    message: str
    equation_error: dict = field(default_factory=dict)
    gaps_s: tuple = ()        # (first, last) time of the missing samples of each gap in time_s, s

    def to_json(self, indent: int | None = 2) -> str:
        """:meth:`to_dict` as JSON text."""
        return json_text(self.to_dict(), indent)

    def to_dict(self) -> dict:
        """The ``--json`` keys of this diagnosis: plain values, non-finite numbers as None."""
        return plain(self._document())

    def _document(self) -> dict:
        def fit_dict(f: TimeSeriesFit) -> dict:
            return {"params": dict(f.params), "uncertainty": dict(f.uncertainty),
                    "rms_error_m": f.rms_error_m, "heldout_rms_error_m": f.heldout_rms_error_m,
                    "n_parameters": f.n_parameters, "status": f.status}
        return {
            "baseline": fit_dict(self.baseline),
            "discrepancies": [dict(d) for d in self.discrepancies],
            "candidates": [{"effects": list(c.effects), "labels": list(c.labels),
                            "params": dict(c.fit.params), "heldout_rms_error_m": c.heldout_rms_error_m,
                            "gain": c.gain, "delta_bic": c.delta_bic, "significant": c.significant}
                           for c in self.candidates],
            "selected": list(self.selected),
            "selected_fit": fit_dict(self.selected_fit) if self.selected_fit is not None else None,
            "gain": self.gain,
            "gain_per_segment": list(self.gain_per_segment),
            "ambiguous_with": [list(a) for a in self.ambiguous_with],
            "separating_measurement": self.separating_measurement,
            "cause": self.cause,
            "noise_rms_m": self.noise_rms_m,
            "equation_error": {k: dict(v) for k, v in self.equation_error.items()},
            "input_interpolation": self.input_interpolation,
            "timings_s": dict(self.timings_s),
            "status": self.status,
            "message": self.message,
            "gaps_s": [list(g) for g in self.gaps_s],
        }


# ------------------------------------------------------------------------------------------------
# input checks and problem set-up
def _as_series(name: str, values, n: int | None = None) -> np.ndarray:
    try:
        a = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected a 1-D array of numbers") from None
    if a.ndim != 1:
        raise InputError(f"{name}: expected a 1-D array, got shape {a.shape}")
    if n is not None and a.shape[0] != n:
        raise InputError(f"{name}: expected {n} samples (the length of time_s), got {a.shape[0]}")
    bad = np.flatnonzero(~np.isfinite(a))
    if bad.size:
        raise InputError(f"{name}: sample {int(bad[0])} is {a[bad[0]]!r}; expected finite numbers")
    return np.ascontiguousarray(a)


def _sample_interval(time_s: np.ndarray) -> float:
    if time_s.shape[0] < MIN_SAMPLES:
        raise InputError(f"time_s: expected at least {MIN_SAMPLES} samples, got {time_s.shape[0]}")
    d = np.diff(time_s)
    if np.any(d <= 0.0):
        i = int(np.flatnonzero(d <= 0.0)[0])
        raise InputError(f"time_s: not increasing at sample {i + 1} ({time_s[i]!r} then {time_s[i + 1]!r})")
    dt = (time_s[-1] - time_s[0]) / (time_s.shape[0] - 1)
    dev = np.max(np.abs(d - dt)) / dt
    if dev > UNIFORM_TOLERANCE:
        i = int(np.argmax(np.abs(d - dt)))
        raise InputError(f"time_s: expected uniform sampling (interval {dt:g} s), but the interval at "
                         f"sample {i + 1} is {d[i]:g} s; resample the record first")
    return float(dt)


def _check_choice(name: str, value: str, allowed: Sequence[str]) -> str:
    if value not in allowed:
        raise InputError(f"{name}: expected one of {tuple(allowed)}, got {value!r}")
    return value


def _check_effects(effects, drive_kind: str, table) -> tuple[str, ...]:
    if isinstance(effects, str):
        effects = (effects,)
    out = []
    for e in effects:
        base = e.split(":")[0] if isinstance(e, str) else e
        if base not in EFFECTS:
            raise InputError(f"effects: unknown effect {e!r}; expected names from {EFFECTS}")
        if base == "coupling_variation" and (drive_kind != "current" or table is None):
            raise InputError("effects: 'coupling_variation' needs a current-driven time series and an "
                             "initial Model with a k_em table (initial=Model(..., coupling='table'))")
        if base not in out:
            out.append(base)
    return tuple(sorted(out, key=EFFECTS.index))


def effect_label(effect: str, params: dict) -> str:
    """label of a fitted effect: the cubic stiffness carries its sign."""
    if effect == "cubic_stiffness":
        return ("cubic_stiffness:hardening" if params.get("cubic_stiffness_N_per_m3", 0.0) >= 0.0
                else "cubic_stiffness:softening")
    return effect


def _band_limited_u3(u: np.ndarray, n_sub: int, delay_samples: float) -> np.ndarray:
    """Fourier (band-limited) interpolation of u on the RK4 points, with a fractional delay."""
    n = u.shape[0]
    pad = min(BAND_LIMITED_PAD, n - 2)
    ue = np.concatenate([u[pad:0:-1], u, u[-2:-pad - 2:-1]])
    m = ue.shape[0]
    spec = np.fft.rfft(ue)
    f = np.fft.rfftfreq(m)
    if delay_samples != 0.0:
        spec = spec * np.exp(-2j * np.pi * f * delay_samples)
    up = 2 * n_sub
    big = np.zeros(m * up // 2 + 1, dtype=complex)
    big[:spec.shape[0]] = spec
    if m % 2 == 0:
        big[spec.shape[0] - 1] *= 0.5  # the Nyquist bin is shared by +/- fs/2
    fine = np.fft.irfft(big, m * up) * up
    fine = fine[pad * up: pad * up + (n - 1) * up + 1]
    u3 = np.empty(((n - 1) * n_sub, 3))
    u3[:, 0] = fine[0:-1:2]
    u3[:, 1] = fine[1::2]
    u3[:, 2] = fine[2::2]
    return u3


def _input_points(u: np.ndarray, n_sub: int, interpolation: str, delay_samples: float) -> np.ndarray:
    if interpolation == "band_limited":
        return _band_limited_u3(u, n_sub, delay_samples)
    return ts_kernels.input_on_substeps(u, n_sub, _INTERP_CODE[interpolation], float(delay_samples))


def _choose_substeps(dt: float, f0_Hz: float, substeps: int | None) -> int:
    if substeps is not None:
        if isinstance(substeps, bool) or not isinstance(substeps, (int, np.integer)) or not (
                1 <= substeps <= MAX_SUBSTEPS):
            raise InputError(f"substeps: expected an integer in [1, {MAX_SUBSTEPS}], got {substeps!r}")
        return int(substeps)
    n = int(math.ceil(SUBSTEPS_PER_PERIOD * dt * max(f0_Hz, 0.0)))
    return int(min(MAX_SUBSTEPS, max(MIN_SUBSTEPS, n)))


@dataclass
class _Problem:
    """Mutable working set of one record (private): data, input points, scales."""

    dt: float
    u: np.ndarray
    y: np.ndarray
    drive_kind: str
    interpolation: str
    n_sub: int
    u3: np.ndarray
    z_limit: float
    amp_m: float
    f0_Hz: float
    table: Any
    fixed_mass_kg: float | None
    delay_s: float
    f_drive_max_Hz: float = 0.0
    noise_floor_m: float | None = None
    friction_smoothing_m_per_s: float = 1.0
    cache: dict = field(default_factory=dict, repr=False)
    # absolute base-excited records: the columns [1, s, s²] (s = time over the record) of the base's
    # unknown start position and speed and of the accelerometer's offset, removed from every residual
    trend: np.ndarray | None = field(default=None, repr=False)
    # 1 at measured samples, 0 at those filled into gaps of time_s (None: every sample measured): the
    # simulation runs through the gaps, the residuals, noise and likelihood use measured samples only
    weight: np.ndarray | None = field(default=None, repr=False)


def _measured_rms(prob: _Problem, r: np.ndarray, a: int, b: int) -> float:
    """rms of r[a:b] over the measured samples."""
    if prob.weight is None:
        return float(np.sqrt(np.mean(r[a:b] ** 2)))
    w = prob.weight[a:b]
    return float(np.sqrt(np.sum(w * r[a:b] ** 2) / max(np.sum(w), 1.0)))


def _trend_basis(n: int) -> np.ndarray:
    s = np.linspace(0.0, 1.0, n)
    return np.column_stack([np.ones(n), s, s * s])


def _minus_trend(basis: np.ndarray, r: np.ndarray, n_fit: int) -> np.ndarray:
    """r (rows: samples; a vector or the Jacobian's columns) less its least-squares trend on the
    first n_fit rows: variable projection, the trend's three coefficients solved for at every step,
    jointly with the model (Golub & Pereyra)."""
    B = basis[:r.shape[0]]
    coef, *_ = np.linalg.lstsq(B[:n_fit], r[:n_fit], rcond=None)
    return r - B @ coef


def _detrended(prob: _Problem, r: np.ndarray, n_fit: int) -> np.ndarray:
    """The fitted part's residual (or Jacobian) of the problem: less its trend where it has one."""
    return r if prob.trend is None else _minus_trend(prob.trend, r, n_fit)


def _record_residual(prob: _Problem, r: np.ndarray, n_fit: int) -> np.ndarray:
    """Residual over the whole record. With a trend, the fitted part and the held-out part each
    lose their own: the base's path is a nuisance, no prediction of the model (its integrated
    accelerometer noise wanders, so a trend extrapolated into the held-out part would score the
    accelerometer instead of the model)."""
    if prob.trend is None or n_fit >= r.shape[0]:
        return _detrended(prob, r, n_fit)
    return np.concatenate([_minus_trend(prob.trend, r[:n_fit], n_fit),
                           _minus_trend(prob.trend[n_fit:], r[n_fit:], r.shape[0] - n_fit)])
def _amplitude(y: np.ndarray) -> float:
    a = float(np.percentile(np.abs(y - np.median(y)), 99.0))
    return a if a > 0.0 else float(np.max(np.abs(y))) or 1.0


def _make_problem(dt, u, y, drive_kind, interpolation, f0_Hz, substeps, table, fixed_mass_kg,
                  delay_s, position="relative", filled=None) -> _Problem:
    n_sub = _choose_substeps(dt, f0_Hz, substeps)
    u3 = _input_points(u, n_sub, interpolation, delay_s / dt)
    amp = _amplitude(y)
    z_limit = Z_LIMIT_FACTOR * max(float(np.max(np.abs(y))), amp)
    U = np.abs(np.fft.rfft(u - np.mean(u))) ** 2
    f = np.fft.rfftfreq(u.shape[0], dt)
    excited = np.flatnonzero(U > EXCITED_BIN_FRACTION * np.max(U))
    f_drive_max = float(f[excited[-1]]) if excited.size else 0.0
    floor = _noise_floor(y, dt, max(f0_Hz, f_drive_max))
    v_rms = float(np.std(np.diff(y))) / dt
    return _Problem(dt, u, y, drive_kind, interpolation, n_sub, u3, z_limit, amp, f0_Hz, table,
                    fixed_mass_kg, delay_s, f_drive_max, floor,
                    max(FRICTION_SMOOTHING_FRACTION * v_rms, 1e-30),
                    trend=_trend_basis(y.shape[0]) if position == "absolute" else None,
                    weight=(~filled).astype(np.float64) if filled is not None and filled.any() else None)


def _ee_cut_Hz(prob: _Problem) -> float:
    # just above the band of the motion: the noise in ÿ grows with f_cut², biasing the mass
    return min(0.45 / prob.dt, EE_BAND_FACTOR * max(prob.f0_Hz, prob.f_drive_max_Hz))


def _derivatives(prob: _Problem, n_fit: int) -> inverse.Derivatives | None:
    """Savitzky–Golay derivatives of the fitted part (None: it cannot be differentiated)."""
    key = ("derivatives", n_fit)
    if key not in prob.cache:
        prob.cache[key] = inverse.derivatives(prob.y[:n_fit], prob.dt, _ee_cut_Hz(prob), prob.noise_floor_m)
    return prob.cache[key]


def _friction_problem(prob: _Problem, n_fit: int) -> _Problem:
    """The problem for candidates with Coulomb friction: v_ε and the RK4 sub-step sized together.

    A record that cannot be differentiated keeps the problem as it is (v_ε a share of the rms
    velocity). Otherwise v_ε is the smallest the sub-steps allow for FRICTION_MARGIN times the
    equation-error friction, never below the velocity noise: the smaller v_ε, the less a body that
    sticks in the data creeps in the simulation (without a spring such creep never comes back).
    """
    key = ("friction", n_fit)
    if key in prob.cache:
        return prob.cache[key]
    out = prob
    d = _derivatives(prob, n_fit)
    if d is not None:
        p = np.zeros(layout.P_FIXED_SIZE)
        p[layout.P_MASS] = 1.0  # only Fc/m is used, and it does not depend on a held mass
        p[layout.P_KEM0] = 1.0
        p[layout.P_VSMOOTH] = inverse.regressor_smoothing(d)
        q = _equation_error_q(prob, np.concatenate([p, np.zeros(ts_kernels.X_SIZE)]), layout.P_FIXED_SIZE,
                              ("coulomb_friction",), n_fit)
        v_noise = inverse.regressor_smoothing(d)
        a_fc = FRICTION_MARGIN * q[layout.P_FC] / q[layout.P_MASS] if q is not None else 0.0
        n_sub = prob.n_sub
        if a_fc > 0.0:
            need = int(math.ceil(prob.dt * a_fc / (FRICTION_STEP_RATE * v_noise)))
            n_sub = int(min(max(n_sub, need), max(MAX_FRICTION_SUBSTEPS, n_sub)))
        v_eps = max(v_noise, prob.dt / n_sub * a_fc / FRICTION_STEP_RATE)
        u3 = prob.u3 if n_sub == prob.n_sub else _input_points(prob.u, n_sub, prob.interpolation,
                                                                  prob.delay_s / prob.dt)
        out = replace(prob, n_sub=n_sub, u3=u3, friction_smoothing_m_per_s=v_eps, cache={})
        out.cache[("derivatives", n_fit)] = d
        out.cache[key] = out
    prob.cache[key] = out
    return out


def problem_for(prob: _Problem, effects, n_fit: int) -> _Problem:
    """The problem a candidate is fitted on (its own sub-steps with Coulomb friction)."""
    return _friction_problem(prob, n_fit) if "coulomb_friction" in effects else prob


# ------------------------------------------------------------------------------------------------
# closed-form linear start
def _linear_closed_form(dt: float, u: np.ndarray, y: np.ndarray) -> tuple[float, float, float]:
    """(k/g, m/g, R/g) from (k − m ω² + i ω R) Y = g U over the excited FFT bins (least squares)."""
    n = u.shape[0]
    win = np.hanning(n)
    U = np.fft.rfft((u - u.mean()) * win)
    Y = np.fft.rfft((y - y.mean()) * win)
    w = 2.0 * np.pi * np.fft.rfftfreq(n, dt)
    pu = np.abs(U) ** 2
    sel = (pu > EXCITED_BIN_FRACTION * pu.max()) & (w > 0.0) & (w < 0.8 * np.pi / dt)
    idx = np.flatnonzero(sel)
    # a single tone leaks into ±LEAKAGE_BINS bins of the Hann window: it is still one frequency
    if idx.size < 3 or (idx[-1] - idx[0] <= 2 * LEAKAGE_BINS and np.all(np.diff(idx) == 1)):
        raise InputError("drive: the time series excites fewer than 3 frequencies, so mass, "
                         "stiffness and damping cannot be separated; use a chirp, multisine or "
                         "noise drive, or pass initial=Model(...) with starting values")
    Ys, Us, ws = Y[sel], U[sel], w[sel]
    A = np.column_stack([Ys, -ws ** 2 * Ys, 1j * ws * Ys])
    scale = np.abs(Us)  # weight so every excited bin counts relative to its own drive level
    A = A / scale[:, None]
    b = Us / scale
    Ar = np.vstack([A.real, A.imag])
    br = np.concatenate([b.real, b.imag])
    col = np.linalg.norm(Ar, axis=0)
    col[col == 0.0] = 1.0
    sol, *_ = np.linalg.lstsq(Ar / col, br, rcond=None)
    k_g, m_g, r_g = sol / col
    if m_g > 0.0 and k_g <= FREE_MASS_TOLERANCE * m_g * float(ws.min()) ** 2:
        # friction and feedback bend a stage's response; only a negative k that matters even at the
        # top of the excited band is not a free mass
        if k_g < -FREE_MASS_TOLERANCE * m_g * float(ws.max()) ** 2:
            raise InputError("time series: the drive-to-displacement response does not look like a "
                             "resonator or a free mass (the linear fit gives a negative stiffness); "
                             "check the drive and displacement columns")
        # no spring: a free mass (a stage), its damping from the same fit
        return 0.0, float(m_g), float(max(r_g, 1e-3 * m_g * float(ws.min())))
    if not (k_g > 0.0 and m_g > 0.0):
        raise InputError("time series: the drive-to-displacement response does not look like a "
                         "resonator (the linear fit gives a negative stiffness or mass); check the "
                         "drive and displacement columns")
    return float(k_g), float(m_g), float(max(r_g, 1e-3 * math.sqrt(k_g * m_g)))


def _linear_arx(dt: float, u: np.ndarray, y: np.ndarray) -> tuple[float, float, float] | None:
    """(k/g, m/g, R/g) from a second-order ARX model, or None where it is no damped oscillator.

    y[j] = a1·y[j−1] + a2·y[j−2] + b0·u[j] + b1·u[j−1] + b2·u[j−2] + c is linear in its
    coefficients (one lstsq), and its autoregressive part holds the record's own free motion: a
    short record that starts mid-motion, or a free decay after the drive stops, is no error term
    here as it is for the frequency-domain fit. Its poles z give s = ln(z)/dt, so ω0² = s1·s2 and
    R/m = −(s1 + s2); its static gain (b0 + b1 + b2)/(1 − a1 − a2) is g/k. The signs are kept: a
    negative static gain is a displacement against the drive's sign convention. Output noise biases
    ARX, so this is a start, which the output-error fit refines."""
    if y.shape[0] < 8:
        return None
    A = np.column_stack([y[1:-1], y[:-2], u[2:], u[1:-1], u[:-2], np.ones(y.shape[0] - 2)])
    col = np.linalg.norm(A, axis=0)
    col[col == 0.0] = 1.0
    sol, _, rank, sv = np.linalg.lstsq(A / col, y[2:], rcond=None)
    if rank < A.shape[1] or sv[-1] < ARX_MIN_SINGULAR * sv[0]:
        return None  # a steady single tone: two samples of a sine determine every later one
    a1, a2, b0, b1, b2, _ = sol / col
    z = np.roots([1.0, -a1, -a2]).astype(complex)
    if z.shape[0] != 2 or np.any(np.abs(z) >= 1.0) or np.any(z == 0.0):
        return None
    s = np.log(z) / dt
    w2, r_m = float((s[0] * s[1]).real), float(-(s[0] + s[1]).real)
    dc = (b0 + b1 + b2) / (1.0 - a1 - a2)
    if not (w2 > 0.0 and r_m > 0.0 and math.isfinite(dc) and dc != 0.0):
        return None
    k_g = 1.0 / dc
    return float(k_g), float(k_g / w2), float(r_m * k_g / w2)


def _linear_estimates(dt: float, u: np.ndarray, y: np.ndarray) -> list[tuple[float, float, float]]:
    """Linear (k/g, m/g, R/g) estimates of the record: the frequency-domain closed form, then ARX.

    Raises the closed form's InputError only when neither gives a resonator or a free mass. A record
    with a visible free decay always gives one by ARX (see _linear_arx)."""
    out, err = [], None
    try:
        out.append(_linear_closed_form(dt, u, y))
    except InputError as exc:
        err = exc
    arx = _linear_arx(dt, u, y)
    if arx is not None:
        out.append(arx)
    if not out:
        raise err
    return out


def _p_of(prob: _Problem, est: tuple[float, float, float], held_mass_kg: float | None) -> np.ndarray:
    """Packed p of one linear estimate (k/g, m/g, R/g): the mass free for force drive, else held."""
    k_g, m_g, r_g = est
    p = np.zeros(layout.P_FIXED_SIZE)
    if prob.drive_kind == "force":
        g = 1.0
        m = m_g
    else:
        m = held_mass_kg if held_mass_kg is not None else abs(m_g)
        g = m / m_g
    p[layout.P_MASS] = m
    p[layout.P_K] = k_g * g
    p[layout.P_DAMP] = r_g * g
    p[layout.P_KEM0] = m if prob.drive_kind == "base_acceleration" else g
    p[layout.P_VSMOOTH] = 1.0
    p[layout.P_COUPLING] = layout.COUPLING_CONSTANT
    return p


def _physical_estimates(prob: _Problem) -> list[tuple[float, float, float]]:
    """The linear estimates of the record that its drive kind allows (cached on the problem).

    Force and base-acceleration records have a known gain sign (1; m with the kernel input of
    :func:`kernel_input`), so an estimate with m/g < 0 is a displacement that moves against the
    declared convention; current drive fits the gain, any sign."""
    key = ("linear_estimates",)
    if key not in prob.cache:
        est = _linear_estimates(prob.dt, prob.u, prob.y)
        if prob.drive_kind != "current":
            good = [e for e in est if e[1] > 0.0]
            arx_against = len(est) > 1 and est[-1][1] < 0.0 or (len(est) == 1 and est[0][1] < 0.0)
            if not good or (prob.drive_kind == "base_acceleration" and arx_against):
                # ARX holds the record's free motion (it needs no steady state): on a base-excited
                # record its sign outranks the frequency-domain fit's
                k_g, m_g, r_g = est[-1] if arx_against else est[0]
                raise InputError(
                    f"time series: the record is a damped oscillator (f0 ≈ {math.sqrt(k_g / m_g) / (2 * math.pi):.3g} Hz) "
                    f"whose displacement moves against the drive's sign convention"
                    + (" (relative to the base, m·x'' + internal force = −m·a_base, with x along the axis of the "
                       "base acceleration); if the position axis points the other way, negate the displacement; if "
                       "it is the position in the room, declare it absolute"
                       if prob.drive_kind == "base_acceleration" else
                       " (m·x'' + internal force = force_N, x along the force); check the signs of the columns"))
            est = good
        prob.cache[key] = est
    return prob.cache[key]


def _start_p(prob: _Problem, initial) -> np.ndarray:
    """Starting packed p of the linear baseline.

    The first linear estimate of the record (:func:`_linear_estimates`) gives k, R (and m for force
    drive): it is near the output-error optimum, whereas a device file's nominal values may be far
    enough off to land a lightly damped resonance in a wrong local minimum (the other estimates are
    further starts, see :func:`_baseline_starts`). The device model (``initial``) supplies the fixed
    mass for current and base-acceleration drive, and every start value when the record gives no
    estimate.
    """
    try:
        est = _physical_estimates(prob)
    except InputError:
        if initial is None:
            raise
        p = np.array(initial.pack()[:layout.P_FIXED_SIZE], dtype=np.float64)
        p[layout.P_KNL] = p[layout.P_K2] = p[layout.P_C2] = p[layout.P_FC] = 0.0
        if prob.drive_kind == "force":
            p[layout.P_KEM0] = 1.0
        elif prob.drive_kind == "base_acceleration":
            p[layout.P_KEM0] = p[layout.P_MASS]
        elif p[layout.P_COUPLING] != layout.COUPLING_CONSTANT:
            p[layout.P_KEM0] = float(force_kernels.gain(0.0, initial.pack()))  # the table value at rest
        p[layout.P_COUPLING] = layout.COUPLING_CONSTANT
        return p
    return _p_of(prob, est[0], prob.fixed_mass_kg)


def _baseline_starts(prob: _Problem, q0: np.ndarray, n_p: int, n_fit: int) -> list[np.ndarray]:
    """Starts of the linear baseline: q0, the record's other linear estimates (same held mass and
    initial state) and the equation-error start where it applies; the fit begins from the one of
    lowest cost (see _fit_staged)."""
    starts = [q0]
    try:
        est = _physical_estimates(prob)
    except InputError:
        est = []
    for e in est[1:]:
        q = q0.copy()
        q[:layout.P_FIXED_SIZE] = _p_of(prob, e, q0[layout.P_MASS] if prob.drive_kind != "force" else None)
        starts.append(q)
    return _with_equation_error(prob, q0, n_p, (), n_fit, starts)


def _table_p(p_lin: np.ndarray, table, rest_offset_m: float) -> np.ndarray:
    kem = np.ascontiguousarray(table.kem_N_per_A, dtype=np.float64)
    dkem = np.ascontiguousarray(table.dkem_dz_N_per_A_m, dtype=np.float64)
    n = kem.shape[0]
    p = np.zeros(layout.P_FIXED_SIZE + 2 * n)
    p[:layout.P_FIXED_SIZE] = p_lin[:layout.P_FIXED_SIZE]
    p[layout.P_COUPLING] = layout.COUPLING_TABLE
    p[layout.P_ZREST] = rest_offset_m
    p[layout.P_TAB_N] = float(n)
    p[layout.P_TAB_Z0] = float(table.z0_m)
    p[layout.P_TAB_DZ] = float(table.dz_m)
    p[layout.P_TAB:layout.P_TAB + n] = kem
    p[layout.P_TAB + n:layout.P_TAB + 2 * n] = dkem
    return p


# ------------------------------------------------------------------------------------------------
# the output-error fit
@dataclass
class _Free:
    name: str
    direction: np.ndarray     # change of q per unit of the scaled variable
    lower: float              # bound on the scaled variable
    scale: float              # SI value of one scaled unit (for the uncertainty)


def _free_parameters(prob: _Problem, q: np.ndarray, n_p: int, effects: tuple[str, ...]) -> list[_Free]:
    p = q[:n_p]
    m, k, r = p[layout.P_MASS], p[layout.P_K], p[layout.P_DAMP]
    amp = prob.amp_m
    w_band = 2.0 * math.pi * max(prob.f0_Hz, prob.f_drive_max_Hz)
    k_scale = max(abs(k), STIFFNESS_SCALE_FLOOR * m * w_band ** 2)
    w0 = math.sqrt(k_scale / m) if m > 0 else 2.0 * math.pi * max(prob.f0_Hz, 1.0)
    r_scale = max(abs(r), 1e-3 * math.sqrt(k_scale * m))
    v_amp = w0 * amp
    free: list[_Free] = []

    def add(name, index, scale, lower_value=-np.inf):
        d = np.zeros(q.shape[0])
        d[index] = scale
        lower = -np.inf if not np.isfinite(lower_value) else (lower_value - q[index]) / scale
        free.append(_Free(name, d, lower, scale))

    if prob.drive_kind == "force":
        add("mass_kg", layout.P_MASS, m, 1e-3 * m)
    elif prob.drive_kind == "current" and "coupling_variation" not in effects:
        g = p[layout.P_KEM0]
        add(_GAIN_NAMES["current"], layout.P_KEM0, abs(g) if g != 0 else 1.0)
    add("stiffness_N_per_m", layout.P_K, k_scale, 0.0)
    add("damping_N_s_per_m", layout.P_DAMP, r_scale, 0.0)
    if prob.trend is None:
        # (an absolute record's unknown mean position is degenerate with F0 once k2 ≠ 0: shifting
        # x by x̄ turns k into k + 2·k2·x̄. F0 is held at 0 there: x is measured from the
        # equilibrium under the measured acceleration, which includes gravity for a proper-
        # acceleration sensor)
        add("force_offset_N", n_p + ts_kernels.X_F0, k_scale * amp)
    add("initial_displacement_m", n_p + ts_kernels.X_Z0, amp)
    add("initial_velocity_m_per_s", n_p + ts_kernels.X_V0, v_amp)
    for e in effects:
        if e == "cubic_stiffness":
            add("cubic_stiffness_N_per_m3", layout.P_KNL, abs(k) / amp ** 2)
        elif e == "quadratic_stiffness":
            add("quadratic_stiffness_N_per_m2", layout.P_K2, abs(k) / amp)
        elif e == "quadratic_damping":
            add("quadratic_damping_N_s2_per_m2", layout.P_C2, r_scale / v_amp, 0.0)
        elif e == "coulomb_friction":
            add("coulomb_force_N", layout.P_FC, r_scale * v_amp, 0.0)
        elif e == "coupling_variation":
            n = int(p[layout.P_TAB_N])
            span = n * p[layout.P_TAB_DZ]
            add("rest_offset_m", layout.P_ZREST, 0.05 * span)
            d = np.zeros(q.shape[0])
            d[layout.P_TAB:layout.P_TAB + 2 * n] = q[layout.P_TAB:layout.P_TAB + 2 * n]
            free.append(_Free("coupling_scale", d, -0.999, 1.0))
    return free


def _simulate_q(prob: _Problem, q: np.ndarray, n_p: int, n: int) -> tuple[np.ndarray, int]:
    out = np.empty(n)
    st = ts_kernels.simulate_sampled(prob.u3, q, n_p, prob.n_sub, prob.dt, prob.z_limit, out)
    return out, int(st)


def _params_dict(prob: _Problem, q: np.ndarray, n_p: int, effects, free, sigma) -> tuple[dict, dict]:
    p = q[:n_p]
    params = {
        "mass_kg": float(p[layout.P_MASS]),
        "stiffness_N_per_m": float(p[layout.P_K]),
        "damping_N_s_per_m": float(p[layout.P_DAMP]),
    }
    if p[layout.P_COUPLING] == layout.COUPLING_CONSTANT:
        params[_GAIN_NAMES[prob.drive_kind]] = float(p[layout.P_KEM0])
    for e in effects:
        if e == "cubic_stiffness":
            params["cubic_stiffness_N_per_m3"] = float(p[layout.P_KNL])
        elif e == "quadratic_stiffness":
            params["quadratic_stiffness_N_per_m2"] = float(p[layout.P_K2])
        elif e == "quadratic_damping":
            params["quadratic_damping_N_s2_per_m2"] = float(p[layout.P_C2])
        elif e == "coulomb_friction":
            params["coulomb_force_N"] = float(p[layout.P_FC])
            params["coulomb_smoothing_m_per_s"] = float(p[layout.P_VSMOOTH])
        elif e == "coupling_variation":
            params["rest_offset_m"] = float(p[layout.P_ZREST])
    params["force_offset_N"] = float(q[n_p + ts_kernels.X_F0])
    params["initial_displacement_m"] = float(q[n_p + ts_kernels.X_Z0])
    params["initial_velocity_m_per_s"] = float(q[n_p + ts_kernels.X_V0])
    unc = {name: 0.0 for name in params}
    for f, s in zip(free, sigma):
        if f.name == "coupling_scale":
            params["coupling_scale"] = float(_coupling_scale(prob, q, n_p))
            unc["coupling_scale"] = float(s * params["coupling_scale"])
        else:
            unc[f.name] = float(s * f.scale)
    if prob.drive_kind == "base_acceleration":
        params[_GAIN_NAMES["base_acceleration"]] = float(p[layout.P_KEM0])
        unc[_GAIN_NAMES["base_acceleration"]] = unc["mass_kg"]
    if prob.drive_kind != "force" and prob.fixed_mass_kg is None:
        # held at an arbitrary value, not at a known one: no uncertainty can be given
        unc["mass_kg"] = math.nan
        if prob.drive_kind == "base_acceleration":
            unc[_GAIN_NAMES["base_acceleration"]] = math.nan
    # the non-linear stiffness per unit of the linear one: what a record identifies without the mass
    k, sk = params["stiffness_N_per_m"], unc["stiffness_N_per_m"]
    for name, ratio in (("cubic_stiffness_N_per_m3", "cubic_over_linear_stiffness_per_m2"),
                        ("quadratic_stiffness_N_per_m2", "quadratic_over_linear_stiffness_per_m")):
        if name in params and k > 0.0:
            v, sv = params[name], unc[name]
            params[ratio] = v / k
            unc[ratio] = math.hypot(sv / k, v * sk / k ** 2)  # correlation neglected
    return params, unc


def _coupling_scale(prob: _Problem, q: np.ndarray, n_p: int) -> float:
    n = int(q[layout.P_TAB_N])
    ref = np.asarray(prob.table.kem_N_per_A, dtype=np.float64)
    cur = q[layout.P_TAB:layout.P_TAB + n]
    return float(np.dot(cur, ref) / np.dot(ref, ref))


def _run_fit(prob: _Problem, q0: np.ndarray, n_p: int, effects: tuple[str, ...], n_fit: int,
             max_nfev: int = MAX_NFEV) -> TimeSeriesFit:
    """Output-error least squares on samples [0, n_fit); held-out score on the rest."""
    free = _free_parameters(prob, q0, n_p, effects)
    D = np.array([f.direction for f in free])
    lower = np.array([f.lower for f in free])
    y_fit = prob.y[:n_fit]
    cache: dict[str, Any] = {"x": None}

    bounded = np.isfinite(lower)
    lo = np.where(bounded, lower, 0.0)

    # Lower bounds by reflection (value = lower + |x − lower|), so that MINPACK's Levenberg-Marquardt
    # (own QR, no threaded LAPACK: fast on a busy machine) can be used without box constraints.
    def x_eff(x):
        return np.where(bounded, lo + np.abs(x - lo), x)

    def q_of(x):
        return q0 + x_eff(x) @ D

    def sim(x):
        if cache["x"] is None or not np.array_equal(cache["x"], x):
            out, st = _simulate_q(prob, q_of(x), n_p, n_fit)
            cache.update(x=x.copy(), out=out, st=st)
        return cache["out"]

    w_fit = None if prob.weight is None else prob.weight[:n_fit]

    def fun(x):
        r = _detrended(prob, sim(x) - y_fit, n_fit)
        return r if w_fit is None else r * w_fit

    def jac(x):
        base = sim(x)
        J = np.empty((n_fit, len(free)))
        ts_kernels.jacobian_fd(prob.u3, q_of(x), n_p, FD_STEP * D, prob.n_sub, prob.dt, prob.z_limit, base, J)
        sign = np.where(bounded & (x < lo), -1.0, 1.0)
        J = _detrended(prob, J * (sign / FD_STEP), n_fit)
        return J if w_fit is None else J * w_fit[:, None]

    x0 = np.zeros(len(free))
    res = least_squares(fun, x0, jac=jac, method="lm", max_nfev=max_nfev, xtol=LSQ_TOL, ftol=LSQ_TOL)
    x = x_eff(res.x)
    q = q0 + x @ D
    full, st = _simulate_q(prob, q, n_p, prob.y.shape[0])
    resid = _record_residual(prob, full - prob.y, n_fit)
    if prob.weight is not None:
        resid = resid * prob.weight       # a filled sample is no measurement: no residual
    n_meas = n_fit if w_fit is None else int(np.sum(w_fit))
    rms = _measured_rms(prob, resid, 0, n_fit)
    held = _measured_rms(prob, resid, n_fit, prob.y.shape[0]) if n_fit < prob.y.shape[0] else None
    J = res.jac  # (already with the reflection signs) at the solution
    dof = max(n_meas - len(free), 1)
    s2 = float(np.sum(resid[:n_fit] ** 2)) / dof
    jtj = J.T @ J
    ev = np.linalg.eigvalsh(jtj)
    cond = math.sqrt(ev[-1] / ev[0]) if ev[0] > 0.0 else np.inf
    cov = np.linalg.pinv(jtj) * s2
    sigma = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    params, unc = _params_dict(prob, q, n_p, effects, free, sigma)
    labels = tuple(effect_label(e, params) for e in effects)
    mse = max(rms ** 2, 1e-300)
    bic = float(n_meas * math.log(mse) + len(free) * math.log(max(n_meas, 2)))
    if st != ts_kernels.STATUS_OK:
        status, msg = "diverged", "the simulation of the fitted model diverged"
    elif not res.success or res.status == 0:
        status, msg = "max_iterations", f"least squares stopped after {res.nfev} evaluations"
    elif not np.isfinite(cond) or cond > 1e12:
        status, msg = "ill_conditioned", ("the parameters are not all identifiable from this record "
                                          f"(Jacobian condition number {cond:.1e})")
    else:
        status, msg = "ok", f"converged in {res.nfev} evaluations"
    what = "linear model" if not effects else "linear model + " + " + ".join(labels)
    msg = f"{what}: {msg}; rms error {rms:.4g} m on {n_meas} samples" + (
        f", held-out {held:.4g} m" if held is not None else "")
    if prob.drive_kind != "force" and prob.fixed_mass_kg is None:
        msg += (f"; the mass is not identifiable from a {prob.drive_kind}-driven record without a "
                f"device model: it is held at {q[layout.P_MASS]:.4g} kg and the other parameters scale with it")
    return TimeSeriesFit(
        effects=tuple(effects), labels=labels, drive_kind=prob.drive_kind, params=params,
        uncertainty=unc, p=q[:n_p].copy(), force_offset_N=float(q[n_p + ts_kernels.X_F0]),
        initial_state=(float(q[n_p + ts_kernels.X_Z0]), float(q[n_p + ts_kernels.X_V0])),
        input_interpolation=prob.interpolation, substeps=prob.n_sub, sample_interval_s=prob.dt,
        n_fit_samples=int(n_fit), rms_error_m=rms, heldout_rms_error_m=held, simulated_m=full,
        residual_m=resid, n_parameters=len(free), bic=bic, nfev=int(res.nfev), status=status,
        message=msg)


def _q_from_fit(fit: TimeSeriesFit) -> tuple[np.ndarray, int]:
    n_p = fit.p.shape[0]
    q = np.zeros(n_p + ts_kernels.X_SIZE)
    q[:n_p] = fit.p
    q[n_p + ts_kernels.X_F0] = fit.force_offset_N
    q[n_p + ts_kernels.X_Z0], q[n_p + ts_kernels.X_V0] = fit.initial_state
    return q, n_p


def _start_q(prob: _Problem, base_fit: TimeSeriesFit | None, effects, p_lin,
             initial) -> tuple[np.ndarray, int]:
    """q to start an extended fit from: the refined linear model with the new terms at zero."""
    if base_fit is not None:
        q_lin, _ = _q_from_fit(base_fit)
        p = q_lin[:layout.P_FIXED_SIZE].copy()
        x = q_lin[layout.P_FIXED_SIZE:]
    else:
        p = p_lin[:layout.P_FIXED_SIZE].copy()
        y0 = prob.y[0]
        x = np.array([p[layout.P_K] * float(np.mean(prob.y)) - p[layout.P_KEM0] * float(np.mean(prob.u))
                      if prob.trend is None else 0.0, y0, (prob.y[1] - prob.y[0]) / prob.dt])
    if "coulomb_friction" in effects:
        p[layout.P_VSMOOTH] = prob.friction_smoothing_m_per_s
    if "coupling_variation" in effects:
        rest = float(initial.rest_offset_m) if initial is not None else 0.0
        p = _table_p(p, prob.table, rest)
        # the table fixes the gain magnitude; start it at the baseline's gain at rest
        g_tab = float(force_kernels.gain(0.0, p))
        if g_tab != 0.0:
            scale = p[layout.P_KEM0] / g_tab
            n = int(p[layout.P_TAB_N])
            p[layout.P_TAB:layout.P_TAB + 2 * n] *= scale
    n_p = p.shape[0]
    q = np.concatenate([p, x])
    return q, n_p


def _smooth_derivatives(y: np.ndarray, dt: float, f_cut_Hz: float):
    """y, y', y'' band-limited to f_cut (FFT on the even reflection, so the ends do not ring)."""
    n = y.shape[0]
    ye = np.concatenate([y, y[-2:0:-1]])
    spec = np.fft.rfft(ye)
    w = 2.0 * np.pi * np.fft.rfftfreq(ye.shape[0], dt)
    spec[w > 2.0 * np.pi * f_cut_Hz] = 0.0
    ys = np.fft.irfft(spec, ye.shape[0])[:n]
    yd = np.fft.irfft(1j * w * spec, ye.shape[0])[:n]
    ydd = np.fft.irfft(-(w ** 2) * spec, ye.shape[0])[:n]
    return ys, yd, ydd


_EE_NAMES = {layout.P_MASS: "mass_kg", layout.P_KEM0: "gain", layout.P_DAMP: "damping_N_s_per_m",
             layout.P_K: "stiffness_N_per_m", layout.P_KNL: "cubic_stiffness", layout.P_K2: "quadratic_stiffness",
             layout.P_C2: "quadratic_damping", layout.P_FC: "coulomb_friction"}


def _inverse_fit(prob: _Problem, q_template: np.ndarray, n_p: int, effects: tuple[str, ...], n_fit: int):
    """Equation error g·u + F0 − m·ÿ = internal_force(y, ẏ) on the fitted part: (InverseFit with
    columns named by _EE_NAMES and 'force_offset_N', the parameter indices, ys, yd) or None.

    Savitzky–Golay derivatives where the record can be differentiated (the Coulomb regressor then
    smoothed at a few velocity-noise deviations), else Fourier band-limited ones."""
    y = prob.y[:n_fit]
    u = prob.u[:n_fit]
    d = _derivatives(prob, n_fit)
    p = q_template[:n_p].copy()
    if d is not None:
        ys, yd, ydd = d.displacement_m, d.velocity_m_per_s, d.acceleration_m_per_s2
        vs = inverse.regressor_smoothing(d)
    else:
        ys, yd, ydd = _smooth_derivatives(y, prob.dt, _ee_cut_Hz(prob))
        vs = p[layout.P_VSMOOTH]
    phis = {"cubic_stiffness": (layout.P_KNL, ys ** 3), "quadratic_stiffness": (layout.P_K2, ys ** 2),
            "quadratic_damping": (layout.P_C2, yd * np.abs(yd)),
            "coulomb_friction": (layout.P_FC, np.tanh(yd / vs) if vs > 0 else np.sign(yd))}
    # unknowns: internal-force coefficients (R, k, effects) and F0, plus m (force) or g (current)
    idx = [layout.P_DAMP, layout.P_K] + [phis[e][0] for e in effects]
    cols = [yd, ys] + [phis[e][1] for e in effects] + [-np.ones_like(ys)]
    m = p[layout.P_MASS]
    if prob.drive_kind == "force":
        cols.insert(0, ydd)
        idx.insert(0, layout.P_MASS)
        rhs = u.copy()
    elif prob.drive_kind == "current":
        cols.insert(0, -u)
        idx.insert(0, layout.P_KEM0)
        rhs = -m * ydd
    else:
        rhs = m * (u - ydd)
    trim = slice(n_fit // 20, n_fit - n_fit // 20)  # the FFT derivative is worst at the ends
    res = inverse.solve([_EE_NAMES[i] for i in idx] + ["force_offset_N"], [c[trim] for c in cols], rhs[trim])
    return None if res is None else (res, idx, ys, yd)


def _equation_error_q(prob: _Problem, q_template: np.ndarray, n_p: int, effects: tuple[str, ...],
                      n_fit: int) -> np.ndarray | None:
    """Start values by equation error (:func:`_inverse_fit`), linear least squares.

    Every coefficient (k, R, k_nl, k2, c2, Fc, F0 and m or the gain) enters linearly, so one
    lstsq on band-limited derivatives of the measured displacement gives a start near the
    output-error optimum even where the linear model's start sits in another valley (output-error
    costs of lightly damped resonances have several). None when it does not apply (table coupling)
    or gives a non-physical mass.
    """
    if "coupling_variation" in effects:
        return None
    fitted = _inverse_fit(prob, q_template, n_p, effects, n_fit)
    if fitted is None:
        return None
    res, idx, ys, yd = fitted
    sol = res.coef
    q = q_template.copy()
    for i, v in zip(idx, sol[:-1]):
        q[i] = v
    q[n_p + ts_kernels.X_F0] = sol[-1]
    if prob.drive_kind == "base_acceleration":
        q[layout.P_KEM0] = q[layout.P_MASS]
    if not (q[layout.P_MASS] > 0.0 and np.all(np.isfinite(q))):
        return None
    for i in (layout.P_K, layout.P_DAMP, layout.P_C2, layout.P_FC):
        q[i] = max(q[i], 0.0)
    q[n_p + ts_kernels.X_Z0] = ys[0]
    q[n_p + ts_kernels.X_V0] = yd[0]
    if prob.trend is not None:
        q[n_p + ts_kernels.X_F0] = 0.0
    return q


def _with_equation_error(prob: _Problem, q: np.ndarray, n_p: int, effects, n_fit: int,
                         starts: list[np.ndarray] | None = None) -> list[np.ndarray]:
    """The starts (default [q]) plus the equation-error start when it applies (for the linear
    baseline only where the record can be differentiated: a free mass has no closed-form start)."""
    out = list(starts) if starts is not None else [q]
    if not effects and _derivatives(prob, n_fit) is None:
        return out
    q_ee = _equation_error_q(prob, q, n_p, effects, n_fit)
    if q_ee is not None:
        out.append(q_ee)
    return out


def _fit_staged(prob: _Problem, starts: list[np.ndarray], n_p: int, effects: tuple[str, ...],
                n_fit: int, max_nfev: int = MAX_NFEV) -> TimeSeriesFit:
    """Output error from several starts, with a growing-horizon second attempt.

    The output-error cost of a lightly damped resonance has several valleys: a few per cent of
    error in the stiffness accumulates into a phase slip over a long record. First attempt: from
    the start with the lowest cost on the whole fitted part. Unless that already reaches the noise
    floor of the record (or the floor cannot be measured), a second attempt ranks the starts on the
    first SHORT_HORIZON_FRACTION of the part (where the cost is nearly convex), refines the best
    there, then on the whole part. The better of the two fits is returned.
    """
    def rank(n):
        best, best_cost = starts[0], np.inf
        for q in starts:
            out, st = _simulate_q(prob, q, n_p, n)
            cost = float(np.sum(_detrended(prob, out - prob.y[:n], n) ** 2)) if st == ts_kernels.STATUS_OK else np.inf
            if cost < best_cost:
                best, best_cost = q, cost
        return best

    direct = _run_fit(prob, rank(n_fit), n_p, effects, n_fit, max_nfev)
    if prob.noise_floor_m is None or (direct.status != "diverged"
                                      and direct.rms_error_m <= NOISE_FLOOR_MARGIN * prob.noise_floor_m):
        # at the noise floor nothing is left to gain; without a measurable floor (the motion fills
        # the band up to Nyquist, e.g. Silverbox) the second attempt would double every fit
        return direct
    n_short = min(n_fit, max(MIN_SAMPLES, int(SHORT_HORIZON_FRACTION * n_fit)))
    if n_short >= n_fit:
        return direct
    q1, _ = _q_from_fit(_run_fit(prob, rank(n_short), n_p, effects, n_short, max_nfev))
    staged = _run_fit(prob, q1, n_p, effects, n_fit, max_nfev)
    if staged.status == "diverged" or (direct.status != "diverged"
                                       and direct.rms_error_m <= staged.rms_error_m):
        return direct
    return staged


def _noise_floor(y: np.ndarray, dt: float, f_band_Hz: float) -> float | None:
    """RMS of white measurement noise from the spectrum above the motion's band (None: no room)."""
    f_nyq = 0.5 / dt
    f_lo = NOISE_BAND_FACTOR * f_band_Hz
    if f_lo > 0.8 * f_nyq:
        return None
    spec = np.abs(np.fft.rfft((y - np.mean(y)) * np.hanning(y.shape[0]))) ** 2
    f = np.fft.rfftfreq(y.shape[0], dt)
    sel = f > f_lo
    # Hann window: sum of w² = 3n/8; a white sequence of variance σ² has E|Y|² = σ²·Σw²
    return float(math.sqrt(np.mean(spec[sel]) / (0.375 * y.shape[0])))


# ------------------------------------------------------------------------------------------------
# public API
def _fill_gaps(t: np.ndarray, u: np.ndarray, y: np.ndarray):
    """Put a record with left-out samples (dropouts) back on its uniform grid.

    When every time step is a whole multiple (at most MAX_GAP_SAMPLES) of the typical one, the
    missing samples are filled by linear interpolation of drive and displacement and marked (the
    returned ``filled``, True at them): the simulation needs the drive on the grid, but a filled
    displacement is no measurement, and the fits leave it out (_Problem.weight); otherwise the
    record is returned unchanged (and :func:`_sample_interval` judges it).
    """
    none = np.zeros(t.shape[0], dtype=bool)
    d = np.diff(t)
    if d.size == 0 or np.any(d <= 0.0):
        return t, u, y, none
    step = float(np.median(d))
    k = d / step
    kr = np.rint(k)
    if np.all(kr == 1.0) or np.max(np.abs(k - kr)) > UNIFORM_TOLERANCE or kr.max() > MAX_GAP_SAMPLES:
        return t, u, y, none
    n = int(kr.sum()) + 1
    tg = t[0] + step * np.arange(n)
    filled = np.ones(n, dtype=bool)
    filled[np.concatenate([[0], np.cumsum(kr).astype(np.int64)])] = False
    return tg, _fill_drive(tg, np.interp(tg, t, u), filled), np.interp(tg, t, y), filled


def _tone_columns(t: np.ndarray, f_Hz: np.ndarray) -> np.ndarray:
    w = 2.0 * math.pi * (t - t[0])
    return np.column_stack([np.ones_like(t)] + [g(w * f) for f in f_Hz for g in (np.cos, np.sin)])


def _fill_drive(t: np.ndarray, u: np.ndarray, filled: np.ndarray) -> np.ndarray:
    """The drive in the gaps (``u`` linearly filled there): from the least-squares fit of its tones
    (frequencies from the windowed spectrum's peaks, refined on the measured samples) when they
    explain the measured drive to TONE_FIT_RTOL of its rms; the linear fill otherwise (a noise or
    chirp drive has no few tones). Half a period of a sine bridged by a line would drive the
    simulation wrong in every gap, and its error would spill onto the measured samples after it."""
    k = ~filled
    n = u.shape[0]
    dt = float(t[1] - t[0])
    spec = np.abs(np.fft.rfft((u - u.mean()) * np.hanning(n)))
    peak = np.flatnonzero((spec[1:-1] > spec[:-2]) & (spec[1:-1] >= spec[2:])
                          & (spec[1:-1] > TONE_PEAK_FRACTION * spec.max())) + 1
    if peak.size == 0 or peak.size > MAX_DRIVE_TONES:
        return u
    # parabolic interpolation of the log spectrum around each peak bin
    a, b, c = (np.log(spec[peak + j] + 1e-300) for j in (-1, 0, 1))
    den = a - 2.0 * b + c
    shift = np.where(den != 0.0, 0.5 * (a - c) / np.where(den != 0.0, den, 1.0), 0.0)
    f_start = (peak + np.clip(shift, -0.5, 0.5)) / (n * dt)
    tk, uk = t[k], u[k]

    def resid(f):
        X = _tone_columns(tk, f)
        coef, *_ = np.linalg.lstsq(X, uk, rcond=None)
        return X @ coef - uk

    sol = least_squares(resid, f_start, x_scale=1.0 / (n * dt), max_nfev=50 * (f_start.size + 1))
    scale = float(np.std(uk))
    if not scale > 0 or float(np.sqrt(np.mean(sol.fun ** 2))) > TONE_FIT_RTOL * scale:
        return u
    X = _tone_columns(tk, sol.x)
    coef, *_ = np.linalg.lstsq(X, uk, rcond=None)
    out = u.copy()
    out[filled] = (_tone_columns(t, sol.x) @ coef)[filled]
    return out


def _base_displacement(a: np.ndarray, dt: float) -> np.ndarray:
    """Double integral of a sampled base acceleration from rest at the first sample, m.

    The fits' band-limited reconstruction of the samples (BASE_INTEGRATION_SUBSTEPS points per
    sample), integrated by the RK4 step of y'' = a(t): v += h/6·(a0 + 4·am + a1),
    y += h·v + h²/6·(a0 + 2·am)."""
    n_sub = BASE_INTEGRATION_SUBSTEPS
    a3 = _band_limited_u3(a, n_sub, 0.0)
    h = dt / n_sub
    v = np.concatenate([[0.0], np.cumsum(h / 6.0 * (a3[:, 0] + 4.0 * a3[:, 1] + a3[:, 2]))])
    y = np.concatenate([[0.0], np.cumsum(h * v[:-1] + h * h / 6.0 * (a3[:, 0] + 2.0 * a3[:, 1]))])
    return y[::n_sub]


def _relative_position(t: np.ndarray, a_base: np.ndarray, y_abs: np.ndarray) -> np.ndarray:
    """The position relative to the base, up to a trend, from an absolute (room-frame) position.

    y_abs = x + y_base, y_base = ∬a_base + c0 + c1·t + c2·t²: the base's start position and speed
    and the accelerometer's offset (its double integral is a parabola) are not in the record. The
    trend is removed here for the start values, and from every residual of the fits (_Problem.trend)."""
    r = y_abs - _base_displacement(a_base, (t[-1] - t[0]) / (t.shape[0] - 1))
    return _minus_trend(_trend_basis(t.shape[0]), r, t.shape[0])


def kernel_input(drive: np.ndarray, drive_kind: str) -> np.ndarray:
    """The drive as the kernel's input u of m z'' = g·u − internal_force.

    A base-excited record is fitted in the magnet's position x relative to the base, along the
    axis of the base acceleration: m·x'' + internal_force = −m·a_base. So the kernel input is
    −a_base, with g = m (``base_gain_kg``); every other drive is used as it is.
    """
    return -drive if drive_kind == "base_acceleration" else drive


def _prepare(time_s, drive, displacement_m, drive_kind, initial, input_interpolation, substeps,
             input_delay_s, allow_auto=False, position="relative"):
    t = _as_series("time_s", time_s)
    u = _as_series("drive", drive, t.shape[0])
    y = _as_series("displacement_m", displacement_m, t.shape[0])
    t, u, y, filled = _fill_gaps(t, u, y)
    dt = _sample_interval(t)
    _check_choice("drive_kind", drive_kind, DRIVE_KINDS)
    _check_choice("position", position, POSITIONS)
    if position == "absolute":
        if drive_kind != "base_acceleration":
            raise InputError(f"position: 'absolute' needs a base-acceleration drive (the base's displacement is "
                             f"its double integral); got drive_kind {drive_kind!r}")
        y = _relative_position(t, u, y)
    u = kernel_input(u, drive_kind)
    _check_choice("input_interpolation", input_interpolation,
                  INTERPOLATIONS + (("auto",) if allow_auto else ()))
    if not np.any(u != u[0]):
        raise InputError("drive: the drive is constant, nothing excites the resonator")
    if not np.any(y != y[0]):
        raise InputError("displacement_m: the displacement is constant, nothing to fit")
    if not (isinstance(input_delay_s, (int, float)) and math.isfinite(input_delay_s)):
        raise InputError(f"input_delay_s: expected a finite number of seconds, got {input_delay_s!r}")
    table = getattr(initial, "table", None) if initial is not None else None
    fixed_mass = float(initial.mass_kg) if initial is not None else None
    return t, dt, u, y, table, fixed_mass, filled


def _position_note(drive_kind: str, position: str) -> str:
    if drive_kind != "base_acceleration":
        return ""
    if position == "absolute":
        return ("; the displacement is absolute: the base's displacement (the double integral of its acceleration) is "
                "subtracted; its start position and speed and the accelerometer's offset (a parabola in time) are not "
                "in the record and are fitted away in each part, so the residuals are relative to that parabola, and "
                "the force offset is held at 0 (x from the equilibrium under the measured acceleration)")
    return "; the displacement is relative to the base (m·x'' + internal force = −m·a_base)"


def gap_spans(t: np.ndarray, filled: np.ndarray) -> tuple[tuple[float, float], ...]:
    """(first, last) time of each run of filled samples: the gaps of the record, s."""
    edges = np.diff(np.concatenate([[0], filled.astype(np.int8), [0]]))
    return tuple((float(t[a]), float(t[b - 1])) for a, b in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)))


def _filled_note(t: np.ndarray, filled: np.ndarray) -> str:
    n = int(np.count_nonzero(filled))
    if not n:
        return ""
    spans = gap_spans(t, filled)
    return (f"; {n} of {filled.size} samples ({n / filled.size:.1%}) are missing in {len(spans)} gap(s) of time_s "
            f"(the first at {spans[0][0]:.6g} s): the fits, the noise and the held-out scores use the measured "
            f"samples only (the simulation runs through the gaps, with the drive filled in)")


def _linear_f0(dt, u, y, initial) -> float:
    """Resonance frequency for the sub-step choice: from the data's first linear estimate, else the
    model's."""
    try:
        k_g, m_g, _ = _linear_estimates(dt, u, y)[0]
    except InputError:
        if initial is None:
            raise
        return float(initial.natural_frequency_Hz)
    return math.sqrt(k_g / m_g) / (2.0 * math.pi)


def _n_fit(n: int, holdout_fraction: float) -> int:
    if not (isinstance(holdout_fraction, (int, float)) and 0.0 <= holdout_fraction < 0.9):
        raise InputError(f"holdout_fraction: expected a number in [0, 0.9), got {holdout_fraction!r}")
    n_fit = int(round(n * (1.0 - holdout_fraction)))
    if n_fit < MIN_SAMPLES:
        raise InputError(f"holdout_fraction={holdout_fraction}: leaves only {n_fit} samples to fit "
                         f"(need {MIN_SAMPLES})")
    return n_fit


def fit_timeseries(time_s, drive, displacement_m, effects: Sequence[str] = (), initial=None, *,
                   drive_kind: str = "force", input_interpolation: str = "band_limited",
                   substeps: int | None = None, input_delay_s: float = 0.0,
                   holdout_fraction: float = 0.0, max_nfev: int = MAX_NFEV,
                   position: str = "relative") -> TimeSeriesFit:
    """Fit the resonator (linear + ``effects``) to a driven time series by output-error least squares.

    Parameters
    ----------
    time_s : array_like
        Uniformly spaced sample times, s.
    drive : array_like
        Drive at the sample times: force in N, current in A or base acceleration in m/s²
        (``drive_kind``).
    displacement_m : array_like
        Measured displacement at the sample times, m.
    effects : sequence of str
        Extensions from :data:`EFFECTS` ('cubic_stiffness', 'quadratic_stiffness',
        'quadratic_damping', 'coulomb_friction', 'coupling_variation'); empty for the linear model.
    initial : resonator.model.Model or None
        Starting values; for current and base-acceleration drive its mass_kg is held fixed (the mass
        is not identifiable from such a record). Required with a table for 'coupling_variation'.
    drive_kind : {'force', 'current', 'base_acceleration'}
        Physical meaning of ``drive``.
    input_interpolation : {'band_limited', 'cubic', 'linear', 'zoh'}
        Reconstruction of the drive between samples.
    substeps : int or None
        RK4 sub-steps per sample (None: SUBSTEPS_PER_PERIOD per resonance period).
    input_delay_s : float
        Delay of the drive relative to the displacement samples, s (fractional samples allowed).
    holdout_fraction : float
        Last fraction of the record not used for fitting (scored as ``heldout_rms_error_m``).
    max_nfev : int
        Maximum least-squares evaluations.
    position : {'relative', 'absolute'}
        For 'base_acceleration' drive: what the displacement holds (see
        :func:`~resonator.diagnosis.timeseries.diagnose_timeseries`); the fit is of the position
        relative to the base, m·x'' + internal_force = −m·a_base.

    Returns
    -------
    TimeSeriesFit
    """
    t, dt, u, y, table, fixed_mass, filled = _prepare(time_s, drive, displacement_m, drive_kind,
                                                      initial, input_interpolation, substeps,
                                                      input_delay_s, position=position)
    effects = _check_effects(effects, drive_kind, table)
    n_fit = _n_fit(t.shape[0], holdout_fraction)
    f0 = _linear_f0(dt, u, y, initial)
    prob = _make_problem(dt, u, y, drive_kind, input_interpolation, f0, substeps, table, fixed_mass,
                         float(input_delay_s), position, filled)
    p_lin = _start_p(prob, initial)
    q0, n_p = _start_q(prob, None, (), p_lin, initial)
    base = _fit_staged(prob, _baseline_starts(prob, q0, n_p, n_fit), n_p, (), n_fit, max_nfev)
    if effects:
        pe = problem_for(prob, effects, n_fit)
        q1, n_p1 = _start_q(pe, base, effects, p_lin, initial)
        base = _fit_staged(pe, _with_equation_error(pe, q1, n_p1, effects, n_fit), n_p1,
                           effects, n_fit, max_nfev)
    return replace(base, message=base.message + _filled_note(t, filled)) if filled.any() else base


def simulate_timeseries(fit: TimeSeriesFit, time_s, drive, *, initial_state=None,
                        measured_m=None, n_initial: int = DEFAULT_INITIAL_SAMPLES,
                        input_interpolation: str | None = None) -> TimeSeriesSimulation:
    """Free-run simulation of a fitted model driven by a new sampled input.

    Parameters
    ----------
    fit : TimeSeriesFit
        The model (parameters, force offset, interpolation, sub-steps).
    time_s : array_like
        Uniformly spaced sample times, s (the interval must equal the fit's).
    drive : array_like
        Drive at the sample times, in the fit's drive unit.
    initial_state : (float, float) or None
        (z0 in m, v0 in m/s) at time_s[0]. None: estimated from the first ``n_initial`` samples of
        ``measured_m`` by least squares (the model held fixed), or rest when no data is given.
    measured_m : array_like or None
        Measured displacement, m, for the initial-state estimate and the error.
    n_initial : int
        Leading measured samples used for the initial state (the error excludes them).
    input_interpolation : str or None
        Override of the fit's input reconstruction.

    Returns
    -------
    TimeSeriesSimulation
    """
    if not isinstance(fit, TimeSeriesFit):
        raise InputError(f"fit: expected a TimeSeriesFit, got {type(fit).__name__}")
    t = _as_series("time_s", time_s)
    dt = _sample_interval(t)
    if abs(dt - fit.sample_interval_s) > UNIFORM_TOLERANCE * fit.sample_interval_s:
        raise InputError(f"time_s: sample interval {dt:g} s differs from the fit's "
                         f"{fit.sample_interval_s:g} s")
    u = kernel_input(_as_series("drive", drive, t.shape[0]), fit.drive_kind)
    interp = fit.input_interpolation if input_interpolation is None else _check_choice(
        "input_interpolation", input_interpolation, INTERPOLATIONS)
    y = None if measured_m is None else _as_series("measured_m", measured_m, t.shape[0])
    if isinstance(n_initial, bool) or not isinstance(n_initial, (int, np.integer)) or not (
            2 <= n_initial < t.shape[0]):
        raise InputError(f"n_initial: expected an integer in [2, {t.shape[0]}), got {n_initial!r}")
    u3 = _input_points(u, fit.substeps, interp, 0.0)
    q, n_p = _q_from_fit(fit)
    z_limit = Z_LIMIT_FACTOR * max(float(np.max(np.abs(fit.simulated_m))), 1e-300)
    prob = _Problem(dt, u, y if y is not None else np.zeros_like(u), fit.drive_kind, interp,
                    fit.substeps, u3, z_limit, 1.0, 0.0, None, None, 0.0)
    if initial_state is not None:
        try:
            z0, v0 = (float(initial_state[0]), float(initial_state[1]))
        except (TypeError, ValueError, IndexError):
            raise InputError(f"initial_state: expected (z0_m, v0_m_per_s), got {initial_state!r}") from None
        if not (math.isfinite(z0) and math.isfinite(v0)):
            raise InputError(f"initial_state: expected finite numbers, got {initial_state!r}")
    elif y is not None:
        z0, v0 = _initial_state(prob, q, n_p, y[:n_initial], fit)
    else:
        z0, v0 = 0.0, 0.0
    q[n_p + ts_kernels.X_Z0], q[n_p + ts_kernels.X_V0] = z0, v0
    out, st = _simulate_q(prob, q, n_p, t.shape[0])
    err = None
    if y is not None:
        err = float(np.sqrt(np.mean((out - y)[n_initial:] ** 2)))
    status = "ok" if st == ts_kernels.STATUS_OK else "diverged"
    msg = ("simulated" if st == ts_kernels.STATUS_OK else "the simulation diverged") + (
        f"; rms error {err:.4g} m after the first {n_initial} samples" if err is not None else "")
    return TimeSeriesSimulation(time_s=t, displacement_m=out, initial_state=(z0, v0),
                                rms_error_m=err, status=status, message=msg)


def _initial_state(prob: _Problem, q: np.ndarray, n_p: int, y0: np.ndarray, fit) -> tuple[float, float]:
    """(z0, v0) fitting the first samples with the model held fixed (a 2-parameter output error)."""
    n0 = y0.shape[0]
    amp = max(float(np.max(np.abs(y0 - np.mean(y0)))), abs(float(y0[0])), 1e-300)
    k, m = fit.p[layout.P_K], fit.p[layout.P_MASS]
    w0 = math.sqrt(abs(k / m)) if m > 0 else 1.0
    sc = np.array([amp, amp * w0])
    qq = q.copy()

    def fun(x):
        qq[n_p + ts_kernels.X_Z0] = x[0] * sc[0]
        qq[n_p + ts_kernels.X_V0] = x[1] * sc[1]
        out, _ = _simulate_q(prob, qq, n_p, n0)
        return out - y0

    x0 = np.array([y0[0] / sc[0], (y0[1] - y0[0]) / prob.dt / sc[1]])
    res = least_squares(fun, x0, method="lm", xtol=1e-12, ftol=1e-12)
    return float(res.x[0] * sc[0]), float(res.x[1] * sc[1])
