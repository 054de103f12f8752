"""Private to :mod:`resonator.diagnosis.diagnose`: weighted robust least squares of a candidate model,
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

from resonator.diagnosis._model import PENALTY, RingDownBlock, Space, StaticBlock, SweepBlock

__all__: list[str] = []

ROBUST_SCALE = 3.0
HELDOUT_CAP = 10.0          # noise units: largest contribution of one held-out point (see robust_score)
FULL_MAX_NFEV = 10          # per free parameter (+1); the describing-function start is close already
HELDOUT_MAX_NFEV = 4
DIFF_STEP = 1e-4
# χ² needs ~0.1 absolute on a few hundred residuals: 1e-5 relative is ample
FTOL = 1e-5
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

    def n_nuisance(self) -> int:
        return len(self.ringdowns)


@dataclass
class Raw:
    """Raw residuals by block key: ('amp', i), ('off', i), ('ph', i), ('rd', j), ('st', j)."""

    blocks: dict[tuple[str, int], np.ndarray]
    predictions: dict[int, tuple] = field(default_factory=dict)   # sweep index -> (amp, off, ph, jumped)


def evaluate(space: Space, theta: np.ndarray, prob: Problem) -> Raw:
    """Predict every block at θ (+ nuisance) and return raw residuals (NaN where unreachable)."""
    t0 = time.perf_counter()
    nth = len(space.names)
    p = space.pack(theta[:nth])
    out: dict[tuple[str, int], np.ndarray] = {}
    preds: dict[int, tuple] = {}
    for i, b in enumerate(prob.sweeps):
        amp, off, ph, jumped = b.predict(p)
        preds[i] = (amp, off, ph, jumped)
        out[("amp", i)] = (amp - b.amplitude_m) / b.amplitude_m
        if b.offset_m is not None:
            # offset noise scales with the waveform it is read from: relative to the amplitude
            out[("off", i)] = (off - b.offset_m) / b.amplitude_m
        if b.phase_rad is not None:
            out[("ph", i)] = np.angle(np.exp(1j * (ph - b.phase_rad)))
    for j, r in enumerate(prob.ringdowns):
        z0 = r.extrema_m[0] * math.exp(theta[nth + j])
        pred = r.predict(p, z0)
        out[("rd", j)] = (pred - r.extrema_m) / np.abs(r.extrema_m)
    for j, s in enumerate(prob.statics):
        out[("st", j)] = s.predict(p) - s.force_N
    prob.evaluations += 1
    prob.eval_seconds += time.perf_counter() - t0
    return Raw(out, preds)


def normalized(raw: Raw, prob: Problem, exclude_group: int | None = None, only_group: int | None = None,
               noise: dict[str, float] | None = None, only_level: int | None = None) -> np.ndarray:
    """Concatenated residuals in noise units for the selected rows (NaN -> PENALTY)."""
    noise = prob.noise if noise is None else noise
    parts = []
    for (kind, i), r in raw.blocks.items():
        if kind in ("amp", "off", "ph"):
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
        raw = evaluate(space, th, prob)
        cache[th.tobytes()] = raw
        return normalized(raw, prob, exclude_group=exclude_group, only_level=only_level)

    n_free = x0.size
    # max_nfev = 0: evaluate the start only (with its Jacobian, for the held-out step)
    nfev = max((max_nfev if max_nfev is not None else FULL_MAX_NFEV) * (n_free + 1), 1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", OptimizeWarning)
        res = least_squares(fun, x0, bounds=(lo, hi), method="trf", loss="soft_l1", f_scale=ROBUST_SCALE,
                            diff_step=DIFF_STEP, x_scale=1.0, max_nfev=nfev, xtol=XTOL, ftol=FTOL)
    raw = cache.get(res.x.tobytes())
    if raw is None:
        raw = evaluate(space, res.x, prob)
    del nth
    return Fit(res.x.copy(), raw, np.asarray(res.jac), res.fun.size, int(res.nfev), bool(res.status > 0))


def covariance(f: Fit, scale2: float = 1.0) -> np.ndarray:
    """Gauss-Newton covariance of θ (noise units; times ``scale2`` for a re-estimated noise)."""
    J = f.jac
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
        g = prob.sweeps[i].group if kind in ("amp", "off", "ph") else -1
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
    J = f.jac * ((1.0 + z) ** 0.75)[:, None]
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
        out[g] = evaluate(space, th, prob)
    return out
