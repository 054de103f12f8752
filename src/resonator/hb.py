"""Validated API: harmonic balance — response curves, folds, branch-following sweeps.

Steady periodic response of ``m z'' + internal_force(z, z') = g(z)·U·cos(ωt)`` (the model of
:mod:`resonator.layout`; ``U`` is the drive amplitude: the peak coil current in A for current
drive, where ``g = k_em(s_rest + z)`` or the constant k_em; a force in N or a base acceleration in
m/s² when the model is packed with constant coupling and ``P_KEM0 = 1`` or ``m``).

* :func:`harmonic_balance` — pseudo-arclength continuation in frequency through the folds, both
  stable and unstable branches, stability from Hill's method, fold (jump) frequencies.
* :func:`sweep_packed` — the branch a slow experimental up or down sweep follows, including its
  jumps at the folds, of a packed parameter array; fully numba inside (the diagnosis fits with it).
  A Model is swept through :func:`resonator.steady.sweep` (``method='hb'``), the one public entry.

The periodic solution is the truncated Fourier series with ``harmonics`` harmonics and the DC
term; the nonlinear forces are evaluated on ``samples`` points of the period (AFT, see
:mod:`resonator._hb`). Reported per point:

* ``amplitude_m``: half peak-to-peak of the reconstructed waveform (the measured-sweep quantity);
* ``offset_m``: the DC term (mean displacement);
* ``phase_rad``: phase φ of the fundamental against the drive, ``z₁ = A₁ cos(ωt + φ)`` for the
  drive ``cos ωt`` (equivalently ``A₁ sin(ωt + φ)`` for ``sin ωt``: the shared convention of
  docs/architecture.md): ≈ 0 far below resonance, −π/2 at the linear resonance, → −π above;
* ``harmonic_amplitude_m[:, k-1]``, ``harmonic_phase_rad[:, k-1]`` for k = 1..5 (0 when k > H),
  phases φ_k of ``z_k = A_k sin(k ω t' + φ_k)`` with the drive ``sin ω t'`` (shared convention).

Internally the drive is ``U cos τ`` (τ = ωt) and the Fourier coefficients ``coefficients_m`` are
``[a0, a1, b1, ..., aH, bH]`` of ``z = a0 + Σ a_k cos kτ + b_k sin kτ``.

Divergence never produces NaN: a softening spring past its escape amplitude ends the result with
``status='escaped'``, motion outside the k_em table with ``status='out_of_table'``; the arrays
then hold the points solved before it and ``message`` says where and why.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from functools import cached_property, lru_cache

import numpy as np

from emfield.errors import InputError
from resonator.results import ResultProtocol, result_repr
from resonator._checks import finite_number
from resonator.csvwriter import SWEEP_COLUMNS, atomic_write_text, csv_text

from resonator import _hb
from resonator import layout
from resonator import force_kernels

__all__ = [
    "HBResult", "HBSweep", "Fold", "harmonic_balance", "sweep_packed", "pack_model",
    "DEFAULT_HARMONICS", "REPORTED_HARMONICS", "default_samples",
]

DEFAULT_HARMONICS = 5
REPORTED_HARMONICS = 5          # harmonic columns in every result (zero beyond H)
MAX_HARMONICS = 60
DEFAULT_TOL = 1e-9              # Newton step (or predicted next step) / |x|∞
NEWTON_MAXIT = 12               # per sweep point (predictor is close)
MAX_REL_CHANGE = 0.25           # larger change from the predictor = suspected branch switch
TD_STEPS_PER_PERIOD = 64        # RK4 steps per drive period (at least) in the jump integration
TD_MAX_CYCLES = 4000            # cap of the jump integration, drive periods
# Escape: |z| beyond this multiple of the barrier (where the static restoring force vanishes on a
# softening side) means the motion left the well; a bounded orbit may overshoot the hilltop a bit.
ESCAPE_FACTOR = 1.5
# Continuation (scaled unknowns: x / (peak amplitude), ω / (ω range)).
CONT_DS0 = 2e-3
CONT_DS_MAX = 1e-2
CONT_DS_MIN = 1e-9
CONT_MAXIT = 10
CONT_MAX_POINTS = 20000
COARSE_POINTS = 64              # pre-sweep that sets the amplitude scale of the continuation
MAX_FOLDS = 64
FRICTION_SAMPLES = 128
QUAD_DAMPING_SAMPLES = 96



def default_samples(harmonics: int, friction: bool = False, quadratic_damping: bool = False) -> int:
    """AFT samples per period for H harmonics: max(32, 6H + 2). Polynomial forces up to cubic are
    projected without aliasing for N > 4H; the margin covers the smooth k_em(z) table.

    Non-smooth terms need finer grids against amplitude aliasing: quadratic damping c2·v|v| (kink
    in the 2nd derivative) at least QUAD_DAMPING_SAMPLES; Coulomb friction at least
    FRICTION_SAMPLES — its tanh is integrated exactly while v_s < 0.05·max|v| (see
    resonator._hb) but sampled when the motion is slower, where the step needs the finer
    grid."""
    n = max(32, 6 * int(harmonics) + 2)
    if quadratic_damping:
        n = max(n, QUAD_DAMPING_SAMPLES)
    if friction:
        n = max(n, FRICTION_SAMPLES)
    return n


@lru_cache(maxsize=32)
def _tables(n_samples: int, harmonics: int):
    # up to 2H for the Jacobian, and H+2 for the truncation estimate when H = 1
    ct, st = _hb.trig_tables(n_samples, max(2 * harmonics, harmonics + 2))
    ct.setflags(write=False)
    st.setflags(write=False)
    return ct, st


# ----------------------------------------------------------------------------------------------
# input validation
# ----------------------------------------------------------------------------------------------
def pack_model(model_or_p) -> np.ndarray:
    """The packed parameter array of a :class:`resonator.model.Model` (or a checked copy of ``p``)."""
    if hasattr(model_or_p, "pack"):
        p = model_or_p.pack()
    else:
        try:
            p = np.array(model_or_p, dtype=np.float64)
        except (TypeError, ValueError):
            raise InputError(f"model: expected a resonator.Model or a packed float64 parameter array, "
                             f"got {type(model_or_p).__name__}") from None
    if p.ndim != 1 or p.shape[0] < layout.P_FIXED_SIZE:
        raise InputError(f"model: packed parameter array must be 1-D with >= {layout.P_FIXED_SIZE} "
                         f"entries, got shape {p.shape}")
    if not np.isfinite(p).all():
        bad = int(np.flatnonzero(~np.isfinite(p))[0])
        raise InputError(f"model: packed parameter p[{bad}] is not finite")
    q = p[:layout.P_FIXED_SIZE].tolist()       # Python floats: cheaper to compare than numpy scalars
    n = int(q[layout.P_TAB_N])
    if q[layout.P_COUPLING] not in (layout.COUPLING_CONSTANT, layout.COUPLING_TABLE):
        raise InputError(f"model: p[P_COUPLING] must be 0 (constant) or 1 (table), got {q[layout.P_COUPLING]:g}")
    if q[layout.P_COUPLING] == layout.COUPLING_TABLE and (n < 2 or p.shape[0] != layout.P_FIXED_SIZE + 2 * n
                                                 or q[layout.P_TAB_DZ] <= 0.0):
        raise InputError(f"model: table coupling needs p[P_TAB_N] >= 2, p[P_TAB_DZ] > 0 and "
                         f"{layout.P_FIXED_SIZE} + 2n entries; got n = {n}, {p.shape[0]} entries")
    if q[layout.P_MASS] <= 0.0 or q[layout.P_K] <= 0.0:
        raise InputError(f"model: mass and stiffness must be > 0, got m = {q[layout.P_MASS]:g} kg, "
                         f"k = {q[layout.P_K]:g} N/m")
    if q[layout.P_DAMP] < 0.0 or q[layout.P_C2] < 0.0 or q[layout.P_FC] < 0.0:
        raise InputError("model: damping R_eq, quadratic damping c2 and Coulomb force Fc must be >= 0")
    if q[layout.P_DAMP] + q[layout.P_C2] + q[layout.P_FC] <= 0.0:
        raise InputError("model: harmonic balance needs some damping (R_eq, c2 or Fc > 0): the "
                         "undamped forced response is unbounded at resonance")
    if q[layout.P_FC] > 0.0 and q[layout.P_VSMOOTH] <= 0.0:
        raise InputError(f"model: Coulomb friction needs a smoothing speed v_s > 0, got {q[layout.P_VSMOOTH]:g}")
    return np.ascontiguousarray(p)


def _escape_bounds(p: np.ndarray) -> tuple[float, float]:
    """(z_lo, z_hi) beyond which the motion has escaped; ±inf on a side whose spring restores.

    The static restoring force k z + k2 z² + k_nl z³ of a side that does not restore at large |z|
    vanishes at a barrier z_b; the bound is ESCAPE_FACTOR·z_b.
    """
    return _escape_bounds_of(float(p[layout.P_K]), float(p[layout.P_K2]), float(p[layout.P_KNL]))


@lru_cache(maxsize=64)
def _escape_bounds_of(k: float, k2: float, knl: float) -> tuple[float, float]:
    # memoised: the companion-matrix roots cost more than the wrapper of a short sweep
    roots = np.roots([knl, k2, k]) if (knl != 0.0 or k2 != 0.0) else np.array([])
    real = [float(r.real) for r in np.atleast_1d(roots) if abs(r.imag) <= 1e-12 * abs(r)]
    # force/z at +inf and -inf: sign of knl (if nonzero) else ±k2 else k
    restores_hi = knl > 0.0 or (knl == 0.0 and k2 >= 0.0)
    restores_lo = knl > 0.0 or (knl == 0.0 and k2 <= 0.0)
    hi = math.inf
    lo = -math.inf
    pos = [r for r in real if r > 0.0]
    neg = [r for r in real if r < 0.0]
    if not restores_hi and pos:
        hi = ESCAPE_FACTOR * min(pos)
    if not restores_lo and neg:
        lo = ESCAPE_FACTOR * max(neg)
    return lo, hi


def _check_harmonics(harmonics, samples, p) -> tuple[int, int]:
    if isinstance(harmonics, bool) or not isinstance(harmonics, (int, np.integer)) \
            or not 1 <= int(harmonics) <= MAX_HARMONICS:
        raise InputError(f"harmonics: expected an integer in [1, {MAX_HARMONICS}], got {harmonics!r}")
    H = int(harmonics)
    if samples is None:
        N = default_samples(H, friction=bool(p[layout.P_FC] > 0.0), quadratic_damping=bool(p[layout.P_C2] > 0.0))
    else:
        if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) \
                or int(samples) < 2 * H + 2:
            raise InputError(f"samples: expected an integer >= 2·harmonics + 2 = {2 * H + 2}, got {samples!r}")
        N = int(samples)
    return H, N


def _xfloor(p: np.ndarray, U: float) -> float:
    """Absolute scale of the unknowns: static deflection of the drive (m), tiny floor for U = 0."""
    return max(abs(force_kernels.gain(0.0, p) * U) / p[layout.P_K], 1e-300) * 1e-3


# ----------------------------------------------------------------------------------------------
# per-point measures
# ----------------------------------------------------------------------------------------------
def _harmonics(coeffs: np.ndarray, H: int, k_max: int = REPORTED_HARMONICS, amplitudes: bool = True):
    """(amplitudes or None, phases) of harmonics 1..k_max of the Fourier rows ``coeffs``, (rows, k_max),
    0 beyond H; phases in the shared convention."""
    kr = min(H, k_max)
    # (a_k, b_k) as two contiguous (rows, kr) blocks: the ufuncs below run faster than on strided columns
    a, b = np.ascontiguousarray(coeffs[:, 1:2 * kr + 1].reshape(-1, kr, 2).transpose(2, 0, 1))
    hamp = None
    if amplitudes:
        hamp = np.zeros((coeffs.shape[0], k_max))
        hamp[:, :kr] = np.hypot(a, b)
    # z_k = A_k cos(kωt + ψ) with ψ = atan2(−b, a) against the drive cos ωt; in the shared
    # convention (drive sin ωt', z_k = A_k sin(kωt' + φ_k), docs/architecture.md)
    # φ_k = ψ − (k−1)π/2, identical for the fundamental; wrapped into (−π, π] as angle(exp(iφ))
    e = np.zeros(a.shape, dtype=np.complex128)
    np.subtract(np.arctan2(-b, a), _PHASE_SHIFTS[:kr], out=e.imag)
    e.imag += 0.0           # iφ as the product 1j·φ has it: imaginary part 0 + φ (a phase −0 becomes +0)
    np.exp(e, out=e)
    hph = np.zeros((coeffs.shape[0], k_max))
    hph[:, :kr] = np.arctan2(e.imag, e.real)
    return hamp, hph


def _fundamental_phase(coeffs: np.ndarray) -> np.ndarray:
    """Phase φ_1 of each row, rad: column 0 of the phases of :func:`_harmonics`, bit for bit."""
    return np.angle(np.exp(1j * np.arctan2(-coeffs[:, 2], coeffs[:, 1])))


def _measures(coeffs: np.ndarray, H: int, zmax: np.ndarray, zmin: np.ndarray):
    amp = 0.5 * (zmax - zmin)
    hamp, hph = _harmonics(coeffs, H)
    return amp, coeffs[:, 0].copy(), hph[:, 0].copy(), hamp, hph


_PHASE_SHIFTS = np.arange(REPORTED_HARMONICS) * 0.5 * np.pi     # (k−1)π/2


def _table_csv(path, header, columns) -> str:
    """CSV text of equal-length columns (floats as repr, the shortest exact text); also written to ``path``."""
    text = csv_text(dict(zip(header, columns)))
    if path is not None:
        atomic_write_text(path, text)
    return text


# ----------------------------------------------------------------------------------------------
# branch-following sweep
# ----------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class HBSweep:
    """Steady response along a slow frequency sweep (harmonic balance, jumps included).

    Rows are in sweep order (``sweep`` = 'up' rows ascending, 'down' rows descending).
    ``jumped[i]`` is True where the state jumped onto another branch between row i-1 and i
    (the previous branch ended at a fold). ``coefficients_m`` holds the Fourier series
    ``[a0, a1, b1, ..., aH, bH]`` of ``z(t) = a0 + Σ a_k cos kωt + b_k sin kωt``.
    ``truncation_m[i]`` estimates the amplitude of the first harmonics left out (H+1, H+2), m: the
    truncation error of the row (:attr:`truncation_rel` relative to its amplitude).
    ``kernel_stats`` counts how the points were solved (chord, a Jacobian fresh at the predictor,
    full Newton, refreshes of the Jacobian and stability, arclength landings, jumps, time-domain
    fallbacks), summed over directions.
    """

    frequency_Hz: np.ndarray
    amplitude_m: np.ndarray
    offset_m: np.ndarray
    phase_rad: np.ndarray
    jumped: np.ndarray
    sweep: np.ndarray
    coefficients_m: np.ndarray
    current_peak_A: float
    harmonics: int
    samples: int
    status: str
    message: str
    truncation_m: np.ndarray | None = None
    kernel_stats: dict = field(default_factory=dict)

    # Evaluated from coefficients_m on first access: the fits read only amplitude, offset and phase.
    @cached_property
    def harmonic_amplitude_m(self) -> np.ndarray:
        """Amplitudes A_k of harmonics k = 1..REPORTED_HARMONICS, (rows, 5), m; 0 beyond H."""
        return _harmonics(self.coefficients_m, self.harmonics)[0]

    @cached_property
    def harmonic_phase_rad(self) -> np.ndarray:
        """Phases φ_k of ``z_k = A_k sin(kωt' + φ_k)`` (shared convention), (rows, 5), rad; 0 beyond H."""
        return _harmonics(self.coefficients_m, self.harmonics, amplitudes=False)[1]

    @property
    def jump_frequencies_Hz(self) -> np.ndarray:
        """Frequencies of the first rows after each jump, Hz."""
        return self.frequency_Hz[self.jumped]

    @property
    def truncation_rel(self) -> np.ndarray:
        """Estimated truncation error of each row relative to its amplitude."""
        return self.truncation_m / np.maximum(self.amplitude_m, 1e-300)

    def to_csv(self, path=None, current_rms_A: float | None = None, extended: bool = False) -> str:
        """CSV in the measured-sweep schema of :mod:`resonator.diagnosis.measured` (``frequency_Hz,
        current_rms_A, amplitude_m, sweep, phase_rad, offset_m``), so simulated and measured sweeps
        are read by the same code; ``extended=True`` appends ``harmonic_k_m`` and ``jumped``
        (not readable as measured data). Returns the text, also writes ``path`` if given.
        ``current_rms_A`` defaults to current_peak_A/√2 (current drive)."""
        irms = self.current_peak_A / math.sqrt(2.0) if current_rms_A is None else float(current_rms_A)
        header = [c for c in SWEEP_COLUMNS if c != "converged"]   # every row of it is a converged point
        if extended:
            header += [f"harmonic_{k}_m" for k in range(1, REPORTED_HARMONICS + 1)] + ["jumped"]
        cols = [self.frequency_Hz, np.full(self.frequency_Hz.shape, irms), self.amplitude_m, self.sweep,
                self.phase_rad, self.offset_m]
        if extended:
            cols += [self.harmonic_amplitude_m[:, k] for k in range(REPORTED_HARMONICS)]
            cols += [self.jumped.astype(int)]
        return _table_csv(path, header, cols)

    def plot(self, path=None, ax=None):
        """Amplitude vs frequency (up and down marked).

        Returns the matplotlib Figure (of ``ax`` when given one); it is written to ``path`` only when one is given.
        """
        from resonator.plotting import figure_to, figure_axes

        fig, ax = figure_axes(ax)
        for d, style in (("up", "-"), ("down", "--")):
            sel = self.sweep == d
            if np.any(sel):
                ax.plot(self.frequency_Hz[sel], self.amplitude_m[sel] * 1e6, style, label=f"HB sweep {d}")
        ax.set_xlabel("frequency [Hz]")
        ax.set_ylabel("amplitude [µm]")
        ax.legend()
        return figure_to(fig, path)


def _sweep_opts(p, U, N, tol):
    """The :data:`resonator._hb.SweepOpts` of a sweep (the same for both directions)."""
    tab_lo, tab_hi = force_kernels.table_range(p)
    esc_lo, esc_hi = _escape_bounds(p)
    return _hb.SweepOpts(float(tol), float(_xfloor(p, U)), NEWTON_MAXIT, MAX_REL_CHANGE,
                        max(1, -(-TD_STEPS_PER_PERIOD // N)), TD_MAX_CYCLES,
                        float(tab_lo), float(tab_hi), float(esc_lo), float(esc_hi))


def _sweep_out(n: int, H: int):
    """Zeroed output arrays of :func:`resonator._hb.hb_sweep` for n frequencies."""
    return _hb.SweepOut(np.zeros((n, 2 * H + 1)), np.zeros(n), np.zeros(n), np.zeros(n, dtype=np.bool_),
                       np.zeros(n), np.zeros(_hb.N_STATS, dtype=np.int64))


def _run_sweep(p, U, omegas, H, ct, st, opts, out):
    """:func:`resonator._hb.hb_sweep` with its time-domain fallback run from here when the kernel
    asks for it (``NEED_TD``), so that a sweep that never needs it never compiles it.
    Returns (points done, status)."""
    state = _hb.new_state(H)
    while True:
        done, status = _hb.hb_sweep(p, U, omegas, H, ct, st, opts, out, state)
        if status != _hb.NEED_TD:
            return done, status
        status = _hb.td_attractor(out.x[done], omegas[done], U, p, H, ct, st, opts.tol, opts.xfloor, 4 * opts.maxit,
                                  _hb.new_work(H, ct.shape[1]), opts.steps_per_sample, opts.max_cycles,
                                  opts.esc_lo, opts.esc_hi)
        if status != layout.ST_OK:
            return done, status


def _sweep_one(p, U, f_sorted, H, N, tol, opts=None, out=None):
    """One branch-following sweep in the given order: (coefficients, zmax, zmin, jumped, status,
    points done, truncation estimate in m, kernel stage counters); into ``out`` if given."""
    ct, st = _tables(N, H)
    omegas = 2.0 * np.pi * f_sorted
    if out is None:
        out = _sweep_out(omegas.shape[0], H)
    if opts is None:
        opts = _sweep_opts(p, U, N, tol)
    done, status = _run_sweep(p, float(U), omegas, H, ct, st, opts, out)
    return (out.x[:done], out.zmax[:done], out.zmin[:done], out.jump[:done], int(status), int(done),
            out.trunc_m[:done], out.stats)


_DIVERGED = (layout.ST_ESCAPED, layout.ST_LEFT_TABLE)


def _level_failure(codes) -> int:
    """The status of a level from those of its directions: an escape or a table exit wherever it
    happened (the motion diverged, as in the time engine), else the last failure, else ST_OK."""
    failed = [int(c) for c in codes if c != layout.ST_OK]
    diverged = [c for c in failed if c in _DIVERGED]
    return diverged[0] if diverged else (failed[-1] if failed else layout.ST_OK)


@dataclass(frozen=True, eq=False)
class _LevelSweeps:
    """Branch-following sweeps of several drive levels in one or two directions, solved into one
    buffer: arrays indexed [level, direction, row in sweep order]; rows at or past ``done`` are
    not solved (zeros)."""

    f_up_Hz: np.ndarray       # the frequencies, ascending (stable sort of the input)
    directions: tuple
    coefficients_m: np.ndarray  # (na, nd, n, 2H+1)
    zmax_m: np.ndarray
    zmin_m: np.ndarray
    jumped: np.ndarray
    truncation_m: np.ndarray
    stats: np.ndarray         # (na, nd, N_STATS)
    done: np.ndarray          # (na, nd) rows solved
    status: np.ndarray        # (na, nd) kernel status codes

    def level_status(self, a: int) -> int:
        """The status of level ``a`` (:func:`_level_failure` of its directions)."""
        return _level_failure(self.status[a])

    def sweep_Hz(self, d: int) -> np.ndarray:
        """The frequencies of direction ``d`` in sweep order, Hz."""
        return self.f_up_Hz if self.directions[d] == "up" else self.f_up_Hz[::-1]

    def failure_messages(self, a: int, p) -> list[str]:
        """The failure of each direction of level ``a`` that did not complete, in words."""
        n = self.f_up_Hz.shape[0]
        return [_failure_message(int(self.status[a, d]), float(self.sweep_Hz(d)[min(int(self.done[a, d]), n - 1)]),
                                 f"{name} sweep", p)
                for d, name in enumerate(self.directions) if self.status[a, d] != layout.ST_OK]


def _sweep_levels(p, peaks_A, f, direction, H, N, tol, stop_on_divergence=False) -> _LevelSweeps:
    """Branch-following sweeps of every drive peak in ``peaks_A`` (validated: p packed, H and N
    from :func:`_check_harmonics`, tol > 0), each in the direction(s) asked for; with
    ``stop_on_divergence`` the levels after one whose status (:meth:`_LevelSweeps.level_status`)
    is an escape or a table exit are left unsolved."""
    f_up = np.sort(f, kind="stable")      # repeated frequencies allowed (re-measured points)
    dirs = ("up", "down") if direction == "both" else (direction,)
    ct, st = _tables(N, H)
    na, nd, n = len(peaks_A), len(dirs), f_up.shape[0]
    w_up = 2.0 * np.pi * f_up
    omegas = {"up": w_up, "down": np.ascontiguousarray(w_up[::-1])}   # the kernel's type: C-contiguous
    x = np.zeros((na, nd, n, 2 * H + 1))
    zmax, zmin, trunc = np.zeros((na, nd, n)), np.zeros((na, nd, n)), np.zeros((na, nd, n))
    jump = np.zeros((na, nd, n), dtype=np.bool_)
    stats = np.zeros((na, nd, _hb.N_STATS), dtype=np.int64)
    done = np.zeros((na, nd), dtype=np.int64)
    status = np.full((na, nd), layout.ST_OK, dtype=np.int64)
    for a, U in enumerate(peaks_A):
        U = float(U)
        opts = _sweep_opts(p, U, N, tol)
        for d, name in enumerate(dirs):
            out = _hb.SweepOut(x[a, d], zmax[a, d], zmin[a, d], jump[a, d], trunc[a, d], stats[a, d])
            done[a, d], status[a, d] = _run_sweep(p, U, omegas[name], H, ct, st, opts, out)
        if stop_on_divergence and _level_failure(status[a]) in _DIVERGED:
            break
    return _LevelSweeps(f_up, dirs, x, zmax, zmin, jump, trunc, stats, done, status)


def _failure_message(status: int, f_Hz: float, what: str, p) -> str:
    if status == layout.ST_ESCAPED:
        lo, hi = _escape_bounds(p)
        return (f"{what}: the motion escaped from the potential well at {f_Hz:.6g} Hz "
                f"(softening spring past its escape amplitude; |z| beyond {min(-lo, hi):.3g} m)")
    if status == layout.ST_LEFT_TABLE:
        lo, hi = force_kernels.table_range(p)
        return (f"{what}: the motion left the k_em table range [{lo:.3g}, {hi:.3g}] m "
                f"(displacement from rest) at {f_Hz:.6g} Hz; build a wider table")
    if status == layout.ST_UNSTABLE:
        return (f"{what}: the time-domain fallback at {f_Hz:.6g} Hz blew up numerically (its fixed-step RK4 "
                f"state went non-finite with no escape barrier crossed: the spring is too stiff at this "
                f"amplitude for the step, k_nl = {p[layout.P_KNL]:g} N/m^3, k2 = {p[layout.P_K2]:g} N/m^2); check the "
                f"units of the non-linear stiffness, or try more harmonics or a finer grid")
    if what == "continuation":
        return (f"continuation: the corrector failed beyond {f_Hz:.6g} Hz down to the smallest arclength "
                f"step (a branch point or a non-smooth force; try more harmonics or samples)")
    return (f"{what}: no stable periodic solution at the drive period found at {f_Hz:.6g} Hz "
            f"(Newton failed and a {TD_MAX_CYCLES}-period time-domain run did not settle: the motion may "
            f"be period-doubled or chaotic, e.g. near escape; or try more harmonics / a finer grid)")


def sweep_packed(p, drive_peak, frequencies_Hz, direction: str = "up",
                 harmonics: int = DEFAULT_HARMONICS, samples: int | None = None,
                 tol: float = DEFAULT_TOL, truncation_tol: float | None = None) -> HBSweep:
    """Steady response a slow frequency sweep follows, by harmonic balance (jumps modelled), of a
    packed parameter array.

    The engine on the packed array, for callers that work in its terms (the diagnosis fits, the
    synthetic data sets, the kernel benchmarks): the drive is a peak in the model's drive unit.
    A :class:`resonator.model.Model` is swept by :func:`resonator.steady.sweep` (``method='hb'``,
    rms current), the one public sweep entry.

    Parameters
    ----------
    p : numpy.ndarray
        The packed parameter array (``Model.pack()``, layout :mod:`resonator.layout`).
    drive_peak : float
        Drive amplitude U (peak): coil current in A (current drive, i = U cos ωt multiplies
        g(z) = k_em); force in N or base acceleration in m/s² for a model packed with constant
        coupling and P_KEM0 = 1 or m. >= 0.
    frequencies_Hz : array_like
        Drive frequencies, Hz (> 0; repeats allowed). Swept sorted: ascending for 'up', descending
        for 'down' — the rows come back in that order (the measurement order of a monotonic sweep).
    direction : {'up', 'down', 'both'}
        Sweep direction; 'both' returns the up rows followed by the down rows.
    harmonics : int
        Number of harmonics H of the Fourier series (plus the DC term); with ``truncation_tol``
        the first H tried.
    samples : int or None
        AFT time samples per period (default :func:`default_samples` of each H tried).
    tol : float
        Newton tolerance on the step relative to the largest coefficient.
    truncation_tol : float or None
        Adaptive H: raise H (by 2, up to MAX_HARMONICS) until every row's estimated truncation
        error relative to its amplitude (:attr:`HBSweep.truncation_rel`) is at most this (> 0).

    Returns
    -------
    HBSweep
        ``status`` 'ok', or 'escaped' / 'out_of_table' / 'not_converged' with the rows solved
        before the failure and a ``message`` naming the frequency; 'not_converged' also when
        ``truncation_tol`` was not reached at MAX_HARMONICS.
    """
    if hasattr(p, "pack"):
        raise InputError("sweep_packed: expected a packed parameter array (Model.pack()); sweep a Model with "
                         "resonator.steady.sweep(model, frequency_Hz, current_rms_A, method='hb')")
    p = pack_model(p)
    U = finite_number("sweep_packed", "drive_peak", drive_peak, nonneg=True)
    H, N = _check_harmonics(harmonics, samples, p)
    tol = finite_number("sweep_packed", "tol", tol, positive=True)
    if truncation_tol is not None:
        truncation_tol = finite_number("sweep_packed", "truncation_tol", truncation_tol, positive=True)
    f = np.asarray(frequencies_Hz, dtype=np.float64).ravel()
    if f.shape[0] < 1 or not np.isfinite(f).all() or (f <= 0.0).any():
        raise InputError("frequencies_Hz: expected one or more finite frequencies > 0 Hz")
    if direction not in ("up", "down", "both"):
        raise InputError(f"direction: expected 'up', 'down' or 'both', got {direction!r}")
    while True:
        res = _sweep_fixed_h(p, U, f, direction, H, N, tol)
        if truncation_tol is None or res.status != "ok":
            return res
        worst = float(np.max(res.truncation_rel)) if res.frequency_Hz.size else 0.0
        if worst <= truncation_tol:
            return res
        if H >= MAX_HARMONICS:
            return replace(res, status="not_converged",
                           message=f"truncation error estimate {worst:.2e} above truncation_tol = "
                                   f"{truncation_tol:.2e} at H = {MAX_HARMONICS} harmonics; {res.message}")
        H, N = _check_harmonics(min(H + 2, MAX_HARMONICS), samples if samples is None or
                                samples >= 2 * min(H + 2, MAX_HARMONICS) + 2 else None, p)


def _sweep_fixed_h(p, U, f, direction, H, N, tol) -> HBSweep:
    lv = _sweep_levels(p, (U,), f, direction, H, N, tol)
    dirs, n = lv.directions, lv.f_up_Hz.shape[0]
    done = [int(k) for k in lv.done[0]]
    if all(k == n for k in done[:-1]):   # every direction but the last completed: a prefix of the buffer
        k = n * (len(dirs) - 1) + done[-1]
        freq = np.concatenate([lv.sweep_Hz(d) for d in range(len(dirs))])[:k]
        coeffs, zmax, zmin, jumped, trunc = (v[0].reshape((-1,) + v.shape[3:])[:k] for v in
                                             (lv.coefficients_m, lv.zmax_m, lv.zmin_m, lv.jumped, lv.truncation_m))
    else:
        freq = np.concatenate([lv.sweep_Hz(d)[:k] for d, k in enumerate(done)])
        coeffs, zmax, zmin, jumped, trunc = (np.concatenate([v[0, d, :k] for d, k in enumerate(done)]) for v in
                                             (lv.coefficients_m, lv.zmax_m, lv.zmin_m, lv.jumped, lv.truncation_m))
    # the direction of each row, as text of the longest name swept ('up' only: <U2)
    sweep = np.empty(freq.shape[0], dtype=f"<U{max(len(d) for d in dirs)}")
    start = 0
    for d, k in zip(dirs, done):
        sweep[start:start + k] = d
        start += k
    ph = _fundamental_phase(coeffs)
    messages = lv.failure_messages(0, p)
    status_txt = layout.STATUS_NAMES[lv.level_status(0)]
    message = "; ".join(messages) if messages else f"{freq.shape[0]} points, {int(np.count_nonzero(jumped))} jump(s)"
    return HBSweep(frequency_Hz=freq, amplitude_m=0.5 * (zmax - zmin), offset_m=coeffs[:, 0].copy(), phase_rad=ph,
                   jumped=jumped, sweep=sweep,
                   coefficients_m=coeffs, current_peak_A=U, harmonics=H, samples=N, status=status_txt,
                   message=message, truncation_m=trunc,
                   kernel_stats=dict(zip(_STAT_NAMES, lv.stats[0].sum(axis=0)[_STAT_INDEX].tolist())))


_STAT_NAMES = ("chord_points", "chord_iters", "newton_points", "refreshes", "arc_points", "jumps",
               "td_fallbacks", "backtracks", "fresh_points")
_STAT_INDEX = np.array([getattr(_hb, "STAT_" + name.upper()) for name in _STAT_NAMES])


# ----------------------------------------------------------------------------------------------
# continuation
# ----------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Fold:
    """A fold (saddle-node turning point) of the response curve.

    ``jump_sweep`` is the sweep direction that jumps here: 'up' when the stable branch reaching
    the fold comes from lower frequencies, 'down' when from higher ones.
    """

    frequency_Hz: float
    amplitude_m: float
    jump_sweep: str


@dataclass(frozen=True)
class HBResult(ResultProtocol):
    """Response curve from pseudo-arclength continuation (stable and unstable branches).

    Rows follow the curve (the frequency is not monotonic across folds). ``stable`` comes from
    Hill's method: the Floquet exponent with the smallest imaginary part, completed by
    Liouville's formula (one degree of freedom) for the second one;
    ``floquet_max_real_1_per_s`` is the larger real part (< 0 stable).
    """

    frequency_Hz: np.ndarray
    amplitude_m: np.ndarray
    offset_m: np.ndarray
    phase_rad: np.ndarray
    harmonic_amplitude_m: np.ndarray
    harmonic_phase_rad: np.ndarray
    stable: np.ndarray
    floquet_max_real_1_per_s: np.ndarray
    coefficients_m: np.ndarray
    folds: tuple = field(default_factory=tuple)
    current_peak_A: float = 0.0
    harmonics: int = DEFAULT_HARMONICS
    samples: int = 0
    status: str = "ok"
    message: str = ""

    def __repr__(self) -> str:
        f, a = self.frequency_Hz, self.amplitude_m
        return result_repr(self, points=int(f.size), f_min_Hz=float(np.min(f)) if f.size else 0.0,
                           f_max_Hz=float(np.max(f)) if f.size else 0.0,
                           peak_amplitude_m=float(np.nanmax(a)) if np.any(np.isfinite(a)) else float("nan"),
                           folds=len(self.folds), harmonics=int(self.harmonics))

    @property
    def fold_frequencies_Hz(self) -> np.ndarray:
        return np.array([f.frequency_Hz for f in self.folds])

    def to_csv(self, path=None) -> str:
        """CSV: ``frequency_Hz, amplitude_m, offset_m, phase_rad, stable, harmonic_k_m``."""
        header = ["frequency_Hz", "amplitude_m", "offset_m", "phase_rad", "stable"]
        header += [f"harmonic_{k}_m" for k in range(1, REPORTED_HARMONICS + 1)]
        cols = [self.frequency_Hz, self.amplitude_m, self.offset_m, self.phase_rad, self.stable.astype(int)]
        cols += [self.harmonic_amplitude_m[:, k] for k in range(REPORTED_HARMONICS)]
        return _table_csv(path, header, cols)

    def plot(self, path=None, ax=None):
        """Amplitude vs frequency, stable solid, unstable dashed, folds marked.

        Returns the matplotlib Figure (of ``ax`` when given one); it is written to ``path`` only when one is given.
        """
        from resonator.plotting import figure_to, figure_axes

        fig, ax = figure_axes(ax)
        f = self.frequency_Hz
        a = self.amplitude_m * 1e6
        s = self.stable
        ax.plot(np.where(s, f, np.nan), np.where(s, a, np.nan), "-", color="C0", label="stable")
        ax.plot(np.where(~s, f, np.nan), np.where(~s, a, np.nan), "--", color="C3", label="unstable")
        if self.folds:
            ax.plot([q.frequency_Hz for q in self.folds], [q.amplitude_m * 1e6 for q in self.folds],
                    "ko", ms=4, label="folds")
        ax.set_xlabel("frequency [Hz]")
        ax.set_ylabel("amplitude [µm]")
        ax.legend()
        return figure_to(fig, path)


def _hill_exponents(x, omega, U, p, H, ct, st) -> np.ndarray:
    """The two Floquet exponents (1/s) from Hill's method.

    Sorting Hill eigenvalues by |imaginary part| is ambiguous when the exponents sit at ±iω/2
    (multipliers near −1, period doubling), so only the best-resolved eigenvalue λ_a (smallest
    |Im|) is taken from Hill; the second follows from Liouville's formula for one degree of
    freedom, λ_a + λ_b ≡ −<∂f/∂v>/m (mod iω), with <∂f/∂v> = B[0, 0] the mean tangent damping.
    """
    J, B = _hb.hill_matrices(x, omega, U, p, H, ct, st)
    n = J.shape[0]
    m = p[layout.P_MASS]
    A = np.zeros((2 * n, 2 * n))
    A[:n, n:] = np.eye(n)
    A[n:, :n] = -J / m
    A[n:, n:] = -B / m
    lam = np.linalg.eigvals(A)
    lam_a = lam[int(np.argmin(np.abs(lam.imag)))]
    lam_b = -B[0, 0] / m - lam_a
    # imaginary part into the fundamental strip (−ω/2, ω/2]
    lam_b = complex(lam_b.real, lam_b.imag - omega * np.round(lam_b.imag / omega))
    return np.array([lam_a, lam_b])


def harmonic_balance(model, current_peak_A, f_start_Hz, f_stop_Hz,
                     harmonics: int = DEFAULT_HARMONICS, samples: int | None = None,
                     tol: float = DEFAULT_TOL, max_points: int = CONT_MAX_POINTS,
                     max_step: float = CONT_DS_MAX) -> HBResult:
    """Response curve by harmonic balance and pseudo-arclength continuation in frequency.

    Parameters
    ----------
    model : resonator.Model or numpy.ndarray
        The model or its packed parameter array.
    current_peak_A : float
        Drive amplitude U (peak): A for current drive (see :func:`sweep_packed`), N or m/s² otherwise.
    f_start_Hz, f_stop_Hz : float
        Start and end frequency of the continuation, Hz (> 0, distinct; either order).
    harmonics : int
        Number of harmonics H (plus DC).
    samples : int or None
        AFT samples per period (default :func:`default_samples`).
    tol : float
        Newton tolerance (relative step).
    max_points : int
        Budget of continuation points (status 'max_points' when reached).
    max_step : float
        Largest arclength step, dimensionless (scaled units: frequency range = 1, peak amplitude = 1).

    Returns
    -------
    HBResult
        All points along the curve, stability flags, folds; ``status`` and ``message``.
    """
    p = pack_model(model)
    U = finite_number("harmonic_balance", "current_peak_A", current_peak_A, nonneg=True)
    f0 = finite_number("harmonic_balance", "f_start_Hz", f_start_Hz, positive=True)
    f1 = finite_number("harmonic_balance", "f_stop_Hz", f_stop_Hz, positive=True)
    if f0 == f1:
        raise InputError("f_start_Hz and f_stop_Hz must differ")
    H, N = _check_harmonics(harmonics, samples, p)
    tol = finite_number("harmonic_balance", "tol", tol, positive=True)
    max_step = finite_number("harmonic_balance", "max_step", max_step, positive=True)
    if isinstance(max_points, bool) or not isinstance(max_points, (int, np.integer)) or max_points < 2:
        raise InputError(f"max_points: expected an integer >= 2, got {max_points!r}")
    ct, st = _tables(N, H)
    tab_lo, tab_hi = force_kernels.table_range(p)
    esc_lo, esc_hi = _escape_bounds(p)
    # Coarse sweeps both ways: the start solution (on the branch a sweep from f_start is on) and
    # the amplitude scale of the curve (up reaches the hardening peak, down the softening one).
    fc = np.linspace(min(f0, f1), max(f0, f1), COARSE_POINTS)
    first = "up" if f1 > f0 else "down"
    xs, _, _, _, status, done, _, _ = _sweep_one(p, U, fc if first == "up" else fc[::-1].copy(), H, N, tol)
    if done == 0:
        return _empty_result(p, U, H, N, status, f0)
    other = _sweep_one(p, U, fc[::-1].copy() if first == "up" else fc, H, N, tol)
    lz = max(float(np.max(np.abs(xs))), float(np.max(np.abs(other[0]))) if other[5] else 0.0)
    lz = max(lz, _xfloor(p, U) * 1e3, 1e-300)
    ws = 2.0 * np.pi * abs(f1 - f0)
    n = 2 * H + 1
    out_x = np.zeros((max_points, n))
    out_w = np.zeros(max_points)
    out_sign = np.zeros(max_points)
    fold_x = np.zeros((MAX_FOLDS, n))
    fold_w = np.zeros(MAX_FOLDS)
    npts, nfold, cstatus = _hb.hb_continuation(
        xs[0].copy(), 2.0 * np.pi * f0, 2.0 * np.pi * f1, U, p, H, ct, st, lz, ws,
        CONT_DS0, CONT_DS_MIN, max_step, tol, CONT_MAXIT, int(max_points),
        tab_lo, tab_hi, esc_lo, esc_hi, out_x, out_w, out_sign, fold_x, fold_w)
    coeffs = out_x[:npts].copy()
    omega = out_w[:npts].copy()
    cstatus = int(cstatus)
    # a point outside the bounds was stored to report where; it is not a valid solution
    if cstatus in (layout.ST_ESCAPED, layout.ST_LEFT_TABLE) and npts > 0:
        bad_f = omega[-1] / (2.0 * np.pi)
        coeffs = coeffs[:-1]
        omega = omega[:-1]
    else:
        bad_f = omega[-1] / (2.0 * np.pi) if npts else f0
    m = coeffs.shape[0]
    zmax = np.empty(m)
    zmin = np.empty(m)
    stable = np.zeros(m, dtype=bool)
    fmax = np.zeros(m)
    for i in range(m):
        zmax[i], zmin[i] = _hb.waveform_extrema(coeffs[i], H, ct, st)
        lam = _hill_exponents(coeffs[i], omega[i], U, p, H, ct, st)
        fmax[i] = float(np.max(lam.real))
        stable[i] = fmax[i] < 0.0
    amp, off, ph, hamp, hph = _measures(coeffs, H, zmax, zmin)
    freq = omega / (2.0 * np.pi)
    folds = []
    for j in range(int(nfold)):
        ffold = fold_w[j] / (2.0 * np.pi)
        zx, zn = _hb.waveform_extrema(fold_x[j], H, ct, st)
        folds.append(Fold(frequency_Hz=float(ffold), amplitude_m=float(0.5 * (zx - zn)),
                          jump_sweep=_jump_sweep(freq, amp, stable, ffold, 0.5 * (zx - zn))))
    folds.sort(key=lambda q: q.frequency_Hz)
    if cstatus == layout.ST_OK:
        message = (f"{m} points from {f0:g} to {f1:g} Hz, {len(folds)} fold(s)"
                   + (": " + ", ".join(f"{q.frequency_Hz:.6g} Hz ({q.jump_sweep} sweep jumps)"
                                       for q in folds) if folds else ""))
    elif cstatus == layout.ST_MAX_POINTS:
        message = f"stopped after {m} points (max_points) at {bad_f:.6g} Hz before reaching {f1:g} Hz"
    else:
        message = _failure_message(cstatus, bad_f, "continuation", p)
    return HBResult(frequency_Hz=freq, amplitude_m=amp, offset_m=off, phase_rad=ph,
                    harmonic_amplitude_m=hamp, harmonic_phase_rad=hph, stable=stable,
                    floquet_max_real_1_per_s=fmax, coefficients_m=coeffs, folds=tuple(folds),
                    current_peak_A=U, harmonics=H, samples=N, status=layout.STATUS_NAMES[cstatus], message=message)


def _jump_sweep(freq, amp, stable, ffold, afold) -> str:
    """Direction of the sweep that jumps at this fold: that of the stable point nearest to it."""
    if freq.shape[0] == 0:
        return "up"
    d = np.hypot((freq - ffold) / max(np.ptp(freq), 1e-300), (amp - afold) / max(np.ptp(amp), 1e-300))
    d = np.where(stable, d, np.inf)
    i = int(np.argmin(d))
    return "up" if freq[i] < ffold else "down"


def _empty_result(p, U, H, N, status, f0) -> HBResult:
    z = np.zeros(0)
    return HBResult(frequency_Hz=z, amplitude_m=z, offset_m=z, phase_rad=z,
                    harmonic_amplitude_m=np.zeros((0, REPORTED_HARMONICS)),
                    harmonic_phase_rad=np.zeros((0, REPORTED_HARMONICS)),
                    stable=np.zeros(0, dtype=bool), floquet_max_real_1_per_s=z,
                    coefficients_m=np.zeros((0, 2 * H + 1)), folds=(), current_peak_A=U,
                    harmonics=H, samples=N, status=layout.STATUS_NAMES[int(status)],
                    message="no start solution: " + _failure_message(int(status), f0, "start sweep", p))
