"""Validated API, private to :mod:`resonator.diagnosis.diagnose`: weighted robust least squares of a candidate model,
its parameter covariance and its held-out (leave-one-group-out) errors.

Residuals are normalized by per-kind noise levels (relative for amplitudes and ring-down extrema,
absolute for offsets, phases and static forces). The loss is soft-L1 with a scale of
``ROBUST_SCALE`` noise units, so a single point predicted on the wrong side of a jump (a fold a
grid step away) pulls like a point at a few sigma, not like a quadratic outlier.
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import OptimizeWarning, least_squares

from resonator import layout

from resonator.diagnosis.sweeps._model import PENALTY, RingDownBlock, Space, StaticBlock, SweepBlock, branch_predictions

__all__: list[str] = []

ROBUST_SCALE = 3.0
HELDOUT_CAP = 10.0          # noise units: largest contribution of one held-out point (see robust_score)
FULL_MAX_NFEV = 10          # per free parameter (+1); the describing-function start is close already
# held-out refits: Gauss-Newton iterations with the full-data Jacobian (each one model evaluation of
# the remaining sweeps), step halvings when the robust score does not fall
HELDOUT_REFIT_ITERATIONS = 6
HELDOUT_REFIT_HALVINGS = 3
_SWEEP_KINDS = ("amp", "off", "ph")
_ORDER = {"amp": 0, "off": 1, "ph": 2, "rd": 3, "st": 4}      # block order of a full evaluation
DIFF_STEP = 1e-4
# The two sides of a finite difference of the covariance's Jacobian: within this fraction of the
# larger one they are one smooth derivative; one this many times the other has crossed a jump
SIDE_AGREE = 0.5
JUMP_SIDE_RATIO = 10.0
_SQRT_EPS = float(np.finfo(np.float64).eps) ** 0.5
# χ² needs ~0.1 absolute on a few hundred residuals: 1e-5 relative is ample
FTOL = 1e-5
# ...and never finer than this absolute χ² drop per step (noise units): the selection margins are 10,
# so a fit whose steps gain less has converged for every decision made with it
CHI2_TOL = 0.5
XTOL = 1e-6


@dataclass
class Problem:
    """All residual blocks of one diagnosis plus their noise levels."""

    sweeps: list[SweepBlock]
    ringdowns: list[RingDownBlock]
    statics: list[StaticBlock]
    noise: dict[str, float]            # 'amp' (relative), 'off' (m), 'ph' (rad), 'rd' (relative), 'st' (N)
    groups: list[int]                  # held-out group ids present
    evaluations: int = 0
    eval_seconds: float = 0.0
    sweeps_solved: int = 0             # harmonic-balance sweeps run by the evaluations
    # (σ_f, σ_a): sweeps are scored by their distance to the model's stable response branches in
    # (ln ω/σ_f, ln A/σ_a); None: on the branch-following sweep (a position-dependent coupling)
    branch_scales: tuple[float, float] | None = None

    def counters(self) -> tuple[int, float, int]:
        return self.evaluations, self.eval_seconds, self.sweeps_solved

    def spent_since(self, start: tuple[int, float, int]) -> tuple[int, float, int]:
        """The counters' growth since ``start``, which are then reset to it: a worker reports what it
        spent and the parent adds it (:meth:`add`), so one process and several count alike."""
        now = self.counters()
        self.evaluations, self.eval_seconds, self.sweeps_solved = start
        return now[0] - start[0], now[1] - start[1], now[2] - start[2]

    def add(self, spent: tuple[int, float, int]) -> None:
        self.evaluations += spent[0]
        self.eval_seconds += spent[1]
        self.sweeps_solved += spent[2]

    def n_nuisance(self) -> int:
        return len(self.ringdowns)


@dataclass
class Raw:
    """Raw residuals by block key: ('amp', i), ('off', i), ('ph', i), ('rd', j), ('st', j)."""

    blocks: dict[tuple[str, int], np.ndarray]
    predictions: dict[int, tuple] = field(default_factory=dict)   # sweep index -> (amp, off, ph, jumped)


def evaluate(space: Space, theta: np.ndarray, prob: Problem, exclude_group: int | None = None,
             only_group: int | None = None, only_level: int | None = None) -> Raw:
    """Predict every block at θ (+ nuisance) and return raw residuals (NaN where unreachable).

    ``exclude_group`` leaves the sweeps of that held-out group out (a fit without them need not
    predict them); ``only_group`` predicts that group's sweeps alone (its held-out prediction). The
    blocks keep the order of the full evaluation, so the rows of :func:`normalized` line up."""
    t0 = time.perf_counter()
    nth = len(space.names)
    p = space.pack(theta[:nth])
    out: dict[tuple[str, int], np.ndarray] = {}
    preds: dict[int, tuple] = {}
    todo = [i for i, b in enumerate(prob.sweeps)
            if not ((exclude_group is not None and b.group == exclude_group)
                    or (only_group is not None and b.group != only_group)
                    or (only_level is not None and b.level != only_level))]
    scores = _branch_scores(space, theta, p, prob, todo) if prob.branch_scales is not None else {}
    for i in todo:
        b = prob.sweeps[i]
        if i in scores:
            rel, amp, off, ph = scores[i]
            preds[i] = (amp, off, ph, None)
            out[("amp", i)] = rel
        else:
            amp, off, ph, jumped = b.predict(p, space.drive(theta, b.drive_peak))
            prob.sweeps_solved += 1
            preds[i] = (amp, off, ph, jumped)
            out[("amp", i)] = (amp - b.amplitude_m) / b.amplitude_m
        if b.offset_m is not None:
            # offset noise scales with the waveform it is read from: relative to the amplitude
            out[("off", i)] = (off - b.offset_m) / b.amplitude_m
        if b.phase_rad is not None:
            out[("ph", i)] = np.angle(np.exp(1j * (ph - b.phase_rad)))
    alone = only_group is not None or only_level is not None
    for j, r in enumerate(prob.ringdowns if not alone else ()):
        z0 = r.extrema_m[0] * math.exp(theta[nth + j])
        pred = r.predict(p, z0)
        out[("rd", j)] = (pred - r.extrema_m) / np.abs(r.extrema_m)
    for j, s in enumerate(prob.statics if not alone else ()):
        out[("st", j)] = s.predict(p) - s.force_N
    prob.evaluations += 1
    prob.eval_seconds += time.perf_counter() - t0
    return Raw(out, preds)


def _branch_scores(space: Space, theta: np.ndarray, p: np.ndarray, prob: Problem, todo: list[int]) -> dict:
    """Branch scores of the sweeps ``todo``: one response curve per drive level, shared by its sweeps."""
    sig_f, sig_a = prob.branch_scales
    by_level: dict[int, list[int]] = {}
    for i in todo:
        by_level.setdefault(prob.sweeps[i].level, []).append(i)
    out = {}
    for idx in by_level.values():
        blocks = [prob.sweeps[i] for i in idx]
        force = p[layout.P_KEM0] * float(space.drive(theta, blocks[0].drive_peak))
        for i, sc in zip(idx, branch_predictions(p, force, blocks, sig_f, sig_a)):
            out[i] = sc
        prob.sweeps_solved += 1
    return out


def normalized(raw: Raw, prob: Problem, exclude_group: int | None = None, only_group: int | None = None,
               noise: dict[str, float] | None = None, only_level: int | None = None) -> np.ndarray:
    """Concatenated residuals in noise units for the selected rows (NaN -> PENALTY)."""
    noise = prob.noise if noise is None else noise
    parts = []
    for (kind, i), r in raw.blocks.items():
        if kind in _SWEEP_KINDS:
            g = prob.sweeps[i].group
            if exclude_group is not None and g == exclude_group:
                continue
            if only_group is not None and g != only_group:
                continue
            if only_level is not None and prob.sweeps[i].level != only_level:
                continue
        elif only_group is not None or only_level is not None:
            continue
        x = r / noise[kind]
        parts.append(np.where(np.isfinite(x), x, PENALTY))
    return np.concatenate(parts) if parts else np.zeros(0)


def robust_score(x: np.ndarray, cap: float | None = None) -> float:
    """Σ ρ(x) with the soft-L1 ρ(x) = 2c²(√(1 + (x/c)²) − 1) (≈ x² for |x| << c): a robust χ².

    ``cap`` (noise units) bounds each point's contribution at ρ(cap): used for held-out scores,
    where one point predicted on the wrong side of a jump must count as an outlier, not decide."""
    c = ROBUST_SCALE
    rho = 2.0 * c * c * (np.sqrt(1.0 + (x / c) ** 2) - 1.0)
    if cap is not None:
        rho = np.minimum(rho, 2.0 * c * c * (math.sqrt(1.0 + (cap / c) ** 2) - 1.0))
    return float(np.sum(rho))


@dataclass
class Fit:
    """A fitted candidate (or a held-out fold fit)."""

    theta: np.ndarray
    raw: Raw
    jac: np.ndarray
    n_used: int
    nfev: int
    success: bool


def fit(space: Space, prob: Problem, theta0: np.ndarray, exclude_group: int | None = None,
        max_nfev: int | None = None, only_level: int | None = None) -> Fit:
    """Robust weighted least squares from θ0 (θ of the space + ring-down nuisances)."""
    nth = len(space.names)
    lo = np.concatenate([space.lower, np.full(prob.n_nuisance(), -1.0)])
    hi = np.concatenate([space.upper, np.full(prob.n_nuisance(), 1.0)])
    x0 = np.clip(theta0, lo + 1e-12, hi - 1e-12)
    cache: dict[bytes, Raw] = {}

    def fun(th):
        raw = cache.get(th.tobytes())
        if raw is None:
            raw = evaluate(space, th, prob, exclude_group=exclude_group, only_level=only_level)
            cache[th.tobytes()] = raw
        return normalized(raw, prob, exclude_group=exclude_group, only_level=only_level)

    n_free = x0.size
    # max_nfev = 0: evaluate the start only (with its Jacobian, for the held-out step)
    nfev = max((max_nfev if max_nfev is not None else FULL_MAX_NFEV) * (n_free + 1), 1)
    # scipy's cost is half the robust χ²: stop once a step gains less than CHI2_TOL of it
    start_chi2 = robust_score(fun(x0))
    ftol = max(FTOL, 0.5 * CHI2_TOL / max(0.5 * start_chi2, 1e-300))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", OptimizeWarning)
        res = least_squares(fun, x0, bounds=(lo, hi), method="trf", loss="soft_l1", f_scale=ROBUST_SCALE,
                            diff_step=DIFF_STEP, x_scale=1.0, max_nfev=nfev, xtol=XTOL, ftol=min(ftol, 0.1))
    raw = cache.get(res.x.tobytes())
    if raw is None:
        raw = evaluate(space, res.x, prob, exclude_group=exclude_group, only_level=only_level)
    if exclude_group is not None:
        # the fit never predicted the held-out group: its prediction at the fitted θ completes the result
        raw = merged(raw, evaluate(space, res.x, prob, only_group=exclude_group))
    del nth
    return Fit(res.x.copy(), raw, np.asarray(res.jac), res.fun.size, int(res.nfev), bool(res.status > 0))


def scipy_forward_steps(theta: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """The steps of the forward differences of :func:`fit`'s Jacobian: scipy's 2-point scheme with
    ``rel_step = DIFF_STEP`` (``scipy.optimize._numdiff``: DIFF_STEP·|θ| signed like θ, √eps·max(1, |θ|)
    where that step vanishes, reversed or shortened where it would leave the bounds).
    ``tests/resonator/diagnosis/test_uncertainty.py`` checks them against a fit's own Jacobian."""
    sign = np.where(theta >= 0.0, 1.0, -1.0)
    h = DIFF_STEP * sign * np.abs(theta)
    h = np.where((theta + h) - theta == 0.0, _SQRT_EPS * sign * np.maximum(1.0, np.abs(theta)), h)
    below, above = theta - lower, upper - theta
    leaves = ((theta + h) < lower) | ((theta + h) > upper)
    fits = np.abs(h) <= np.maximum(below, above)
    h = np.where(leaves & fits, -h, h)
    h = np.where(~fits & (above >= below), above, h)
    return np.where(~fits & (above < below), -below, h)


def jump_robust_jacobian(space: Space, prob: Problem, f: Fit) -> np.ndarray:
    """The Jacobian of a full-data fit for its covariance, without the jumps of its prediction.

    scipy's Jacobian (``f.jac``) is a forward difference (:func:`scipy_forward_steps`). A data point
    next to a jump of a predicted sweep (a fold) has a residual that is discontinuous in θ: where
    the step moves the jump past it, its entry is the jump over the step, set by the step size and
    not by the data, and it shrinks the covariance by orders of magnitude. So every column is also
    differenced over the same step on the other side (one model evaluation each): rows whose two
    sides agree to SIDE_AGREE keep scipy's entry; where they disagree, a side JUMP_SIDE_RATIO times
    the other has crossed a jump and the other side is kept; else (curvature, a derivative near
    zero) the central difference. Rows are scaled as scipy scales them for the soft-L1 loss.
    """
    th = f.theta
    r0 = normalized(f.raw, prob)
    J = _unscaled_jacobian(f, r0)
    lo = np.concatenate([space.lower, np.full(prob.n_nuisance(), -1.0)])
    hi = np.concatenate([space.upper, np.full(prob.n_nuisance(), 1.0)])
    steps = scipy_forward_steps(th, lo, hi)
    for j in range(th.size):
        other = th.copy()
        other[j] = th[j] - steps[j]
        if not lo[j] <= other[j] <= hi[j] or other[j] == th[j]:
            continue                               # one side only: scipy's entry stays
        r_other = normalized(evaluate(space, other, prob), prob)
        if r_other.shape != r0.shape or not np.isfinite(r_other).all():
            continue
        d_fwd = J[:, j]
        d_other = (r0 - r_other) / (th[j] - other[j])
        a, b = np.abs(d_fwd), np.abs(d_other)
        big = np.maximum(a, b)
        split = np.abs(d_fwd - d_other) > SIDE_AGREE * big
        jump = split & (big > JUMP_SIDE_RATIO * np.minimum(a, b))
        J[:, j] = np.where(jump, np.where(a < b, d_fwd, d_other),
                           np.where(split, 0.5 * (d_fwd + d_other), d_fwd))
    z = (r0 / ROBUST_SCALE) ** 2
    return J * ((1.0 + z) ** -0.75)[:, None]


def covariance(f: Fit, scale2: float = 1.0, jac: np.ndarray | None = None) -> np.ndarray:
    """Gauss-Newton covariance of θ (noise units; times ``scale2`` for a re-estimated noise), from
    ``jac`` (e.g. :func:`jump_robust_jacobian`) or the fit's own Jacobian."""
    J = f.jac if jac is None else jac
    JTJ = J.T @ J
    try:
        cov = np.linalg.pinv(JTJ, rcond=1e-12)
    except np.linalg.LinAlgError:
        cov = np.full(JTJ.shape, np.inf)
    return cov * scale2


def row_groups(raw: Raw, prob: Problem) -> np.ndarray:
    """Held-out group of every row of :func:`normalized` (no exclusion); -1 for non-sweep blocks."""
    parts = []
    for (kind, i), r in raw.blocks.items():
        g = prob.sweeps[i].group if kind in _SWEEP_KINDS else -1
        parts.append(np.full(r.size, g))
    return np.concatenate(parts) if parts else np.zeros(0, dtype=int)


def one_step_heldout(space: Space, prob: Problem, f: Fit) -> dict:
    """Held-out predictions of every group from one Gauss-Newton step of the robust fit without it.

    Dropping group g moves θ by the Gauss-Newton step of the remaining rows,
    δ_g = −H_{-g}^{-1} Σ_{i∉g} ρ'_i r_i ∇r_i with the IRLS Hessian H_{-g} = Σ_{i∉g} ρ'_i ∇r_i ∇r_iᵀ
    (exact for a model linear in θ; at the full-data optimum the sum equals −Σ_{i∈g}); the held-out
    group is then predicted at θ + δ_g by the full model (one evaluation), so jumps and the
    non-linearity of the prediction are kept.
    """
    r = normalized(f.raw, prob)
    groups = row_groups(f.raw, prob)
    z = (r / ROBUST_SCALE) ** 2
    # scipy's soft-L1 'jac' rows are ∇r·sqrt(ρ' + 2ρ''z) = ∇r·(1+z)^(-3/4)
    J = _unscaled_jacobian(f, r)
    w = 1.0 / np.sqrt(1.0 + z)
    lo = np.concatenate([space.lower, np.full(prob.n_nuisance(), -1.0)])
    hi = np.concatenate([space.upper, np.full(prob.n_nuisance(), 1.0)])
    out = {}
    for g in prob.groups:
        inside = groups == g
        Jo = J[~inside]
        H = (Jo * w[~inside, None]).T @ Jo
        # −gradient of the remaining rows (equals the held-out rows' gradient at an exact optimum)
        b = -(Jo.T @ (w[~inside] * r[~inside]))
        try:
            delta = np.linalg.lstsq(H, b, rcond=1e-10)[0]
        except np.linalg.LinAlgError:
            delta = np.zeros(f.theta.size)
        th = np.clip(f.theta + delta, lo, hi)
        out[g] = evaluate(space, th, prob, only_group=g)
    return out


def _unscaled_jacobian(f: Fit, r: np.ndarray) -> np.ndarray:
    """∇r of the normalized residuals from scipy's soft-L1 'jac' rows, ∇r·(1+z)^(-3/4)."""
    z = (r / ROBUST_SCALE) ** 2
    return f.jac * ((1.0 + z) ** 0.75)[:, None]


def refit_heldout(space: Space, prob: Problem, f: Fit, g: int) -> Raw:
    """The fit without held-out group g, then its prediction of g: iteratively reweighted
    Gauss-Newton on the remaining rows from the full-data optimum, with the full-data Jacobian
    (the held-out optimum is a small step away, where ∇r barely changes; the residuals and the
    soft-L1 weights are recomputed at every iterate, the step halved while the robust score does
    not fall). Its first step is that of :func:`one_step_heldout`; each further one costs one
    evaluation of the remaining sweeps instead of a finite-difference Jacobian."""
    r_all = normalized(f.raw, prob)
    keep = row_groups(f.raw, prob) != g
    J = _unscaled_jacobian(f, r_all)[keep]
    r = r_all[keep]
    lo = np.concatenate([space.lower, np.full(prob.n_nuisance(), -1.0)])
    hi = np.concatenate([space.upper, np.full(prob.n_nuisance(), 1.0)])
    theta = f.theta.copy()
    score = robust_score(r)
    raw_rest = None
    for _ in range(HELDOUT_REFIT_ITERATIONS):
        w = 1.0 / np.sqrt(1.0 + (r / ROBUST_SCALE) ** 2)
        H = (J * w[:, None]).T @ J
        try:
            delta = np.linalg.lstsq(H, -(J.T @ (w * r)), rcond=1e-10)[0]
        except np.linalg.LinAlgError:
            break
        accepted = False
        for _ in range(HELDOUT_REFIT_HALVINGS + 1):
            th = np.clip(theta + delta, lo, hi)
            raw = evaluate(space, th, prob, exclude_group=g)
            r_new = normalized(raw, prob)
            s_new = robust_score(r_new)
            if s_new < score:
                accepted = True
                break
            delta = 0.5 * delta
        if not accepted:
            break
        done = score - s_new <= FTOL * max(score, 1.0) or np.max(np.abs(th - theta)) <= XTOL
        theta, r, score, raw_rest = th, r_new, s_new, raw
        if done:
            break
    if raw_rest is None:
        raw_rest = Raw({k: v for k, v in f.raw.blocks.items() if k[0] not in _SWEEP_KINDS
                        or prob.sweeps[k[1]].group != g}, dict(f.raw.predictions))
    return merged(raw_rest, evaluate(space, theta, prob, only_group=g))



def merged(a: Raw, b: Raw) -> Raw:
    """The blocks of two partial evaluations (b wins on a shared key) in the order of a full one."""
    blocks = {**a.blocks, **b.blocks}

    def key(k):
        kind, i = k
        return (0, i, _ORDER[kind]) if kind in _SWEEP_KINDS else (_ORDER[kind], i, 0)

    return Raw({k: blocks[k] for k in sorted(blocks, key=key)}, {**a.predictions, **b.predictions})
