"""Validated API, private to :mod:`resonator.diagnosis.diagnose`: start values from the describing function.

A measured sweep point (ω, A) lies on the first-harmonic response curve of the model whatever
branch the sweep was on, so the implicit residual

    r = |P(A, ω) − m ω² A − i Q(A, ω)| / (|g| U) − 1,

with P, Q the in-phase and quadrature first-harmonic parts of the model's own internal force
(:func:`resonator.force_kernels.internal_force`, a DC offset solved so that the mean force vanishes)
measures how far the point is from the curve, in units of the drive; divided by its gradient in
noise-scaled (ln A, ln ω) it is the distance to the curve in noise units. It has no jumps, needs no
branch following and costs a few microseconds per point: the cliff of the branch-following fit
(a fold one grid step early turns every point of the upper branch into an outlier) is not there.
Fitted first, it puts the start of the harmonic-balance fit on the measured branch; the backbone
(peak frequency against peak amplitude over the levels) and the jump amplitude A ≈ F/(c·ω) give
the start of this fit itself.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
from numba import njit
from scipy.optimize import OptimizeWarning, least_squares

from resonator import layout
from resonator import force_kernels

__all__: list[str] = []

DF_SAMPLES = 24
DF_OFFSET_NEWTON = 2
DF_ROBUST_SCALE = 3.0
JUMP_DROP = 1.3           # amplitude ratio across one step that makes a drop-off jump
DF_MAX_NFEV = 10          # per free parameter (+1): a start needs to be close, not converged to 1e-8


@njit(cache=True)
def _harmonic_force(p, z0, a, w):
    """Over one cycle z = z0 + A cos θ, v = −Aω sin θ: the mean internal force, the mean tangent
    stiffness, and the first-harmonic in-phase and quadrature parts P, Q."""
    ns = DF_SAMPLES
    fm = 0.0
    dm = 0.0
    pc = 0.0
    qs = 0.0
    for j in range(ns):
        th = 2.0 * math.pi * j / ns
        z = z0 + a * math.cos(th)
        v = -a * w * math.sin(th)
        f = force_kernels.internal_force(z, v, p)
        fm += f
        dm += force_kernels.internal_force_dz(z, v, p)
        pc += f * math.cos(th)
        qs += f * math.sin(th)
    return fm / ns, dm / ns, 2.0 * pc / ns, -2.0 * qs / ns


@njit(cache=True)
def _drive_error(p, w, a, u, quadrature=False):
    """Relative drive error of one point (ω, A, U) on the first-harmonic curve of p; with
    ``quadrature`` the error of the dissipative part alone (the drive at the resonance peak)."""
    m = p[layout.P_MASS]
    g = abs(p[layout.P_KEM0])
    z0 = 0.0
    # a symmetric force (no k2) has no offset: skip the DC balance
    for _ in range(DF_OFFSET_NEWTON if p[layout.P_K2] != 0.0 else 0):
        fm, dm, _, _ = _harmonic_force(p, z0, a, w)
        if dm == 0.0:
            break
        z0 -= fm / dm
    _, _, pc, qs = _harmonic_force(p, z0, a, w)
    re = 0.0 if quadrature else pc - m * w * w * a
    den = g * u
    return math.sqrt(re * re + qs * qs) / den - 1.0 if den > 0.0 else 0.0


@njit(cache=True)
def jump_residuals(p, omega, amp, drive, sigma, out):
    """At the last point of a branch before its drop-off jump the sweep is at the fold, where the
    dissipation balances the drive (A_jump ≈ F/(c·ω_jump)): relative error of that balance over
    ``sigma`` (relative amplitude units)."""
    for i in range(omega.shape[0]):
        out[i] = _drive_error(p, omega[i], amp[i], drive[i], True) / sigma[i]


@njit(cache=True)
def implicit_residuals(p, omega, amp, drive, sigma_a, sigma_f, out):
    """Distance of each point (ω, A, U) from the first-harmonic curve of p, as a relative amplitude
    (noise units times sigma_a).

    The drive error r is divided by its gradient in (ln A / σ_a, ln ω / σ_f): the first-order
    distance to the curve in noise units, small on a steep upper branch (where r amplifies the
    amplitude noise by about Q × the backbone shift) and measured in frequency at a fold."""
    h = 1e-5
    for i in range(omega.shape[0]):
        w = omega[i]
        a = amp[i]
        r = _drive_error(p, w, a, drive[i])
        s = (_drive_error(p, w, a * (1.0 + h), drive[i]) - r) / h
        t = (_drive_error(p, w * (1.0 + h), a, drive[i]) - r) / h
        norm = math.sqrt((s * sigma_a) ** 2 + (t * sigma_f) ** 2)
        out[i] = sigma_a * r / norm if norm > 0.0 else r


class Points:
    """The valid sweep points of a problem as flat arrays (ω, A, U) with their level index."""

    def __init__(self, sweeps, max_points: int = 0, sigma_a: float = 0.01):
        self.omega = np.concatenate([2 * math.pi * b.frequency_Hz[b.valid] for b in sweeps])
        self.amp = np.concatenate([b.amplitude_m for b in sweeps])
        self.drive = np.concatenate([np.full(b.amplitude_m.size, b.drive_peak) for b in sweeps])
        self.level = np.concatenate([np.full(b.amplitude_m.size, b.level) for b in sweeps])
        self.group = np.concatenate([np.full(b.amplitude_m.size, b.group) for b in sweeps])
        self._find_jumps(sweeps, sigma_a)
        # frequency uncertainty: a quarter of the typical relative step of the grid
        steps = np.concatenate([np.abs(np.diff(np.log(b.frequency_Hz[b.valid]))) for b in sweeps
                                if np.count_nonzero(b.valid) > 1] or [np.array([1e-3])])
        self.sigma_f = float(max(0.25 * np.median(steps[steps > 0]) if np.any(steps > 0) else 1e-4, 1e-5))
        self.sigma_a = float(sigma_a)
        if max_points and self.omega.size > max_points:
            # evenly thinned: start values need the shape of every sweep, not every point
            keep = np.unique(np.linspace(0, self.omega.size - 1, max_points).round().astype(int))
            for name in ("omega", "amp", "drive", "level", "group"):
                setattr(self, name, getattr(self, name)[keep])

    def _find_jumps(self, sweeps, sigma_a: float) -> None:
        """Drop-off jumps: the sweep's largest point followed by a fall of more than JUMP_DROP."""
        w, a, u, sg, grp = [], [], [], [], []
        for b in sweeps:
            f, am = b.frequency_Hz[b.valid], b.amplitude_m
            if am.size < 3:
                continue
            i = int(np.argmax(am))
            if i + 1 < am.size and am[i] / am[i + 1] > JUMP_DROP and am[i] / am[i + 1] > math.exp(10 * sigma_a):
                step = abs(math.log(am[i] / am[i - 1])) if i > 0 else 0.0
                w.append(2 * math.pi * f[i])
                a.append(am[i])
                u.append(b.drive_peak)
                # the fold lies between this point and the next: the branch's last step bounds it.
                # It is the only point of the sweep that sees the damping (the branch itself does
                # not): weighted as the sweep's points together, so that a misfit elsewhere cannot
                # outvote it
                sg.append(max(sigma_a, step) / math.sqrt(am.size))
                grp.append(b.group)
        self.jump_omega, self.jump_amp = np.asarray(w, float), np.asarray(a, float)
        self.jump_drive, self.jump_sigma = np.asarray(u, float), np.asarray(sg, float)
        self.jump_group = np.asarray(grp, int)

    def residuals(self, p: np.ndarray, rows: np.ndarray | None = None, drive=None) -> np.ndarray:
        """Implicit residuals; ``drive(levels)`` maps declared levels to the delivered excitation."""
        sel = slice(None) if rows is None else rows
        u = self.drive[sel] if drive is None else drive(self.drive[sel])
        omega = self.omega[sel]
        out = np.empty(omega.size)
        implicit_residuals(p, omega, self.amp[sel], np.ascontiguousarray(u, dtype=float), self.sigma_a,
                           self.sigma_f, out)
        return out

    def jump_residuals(self, p: np.ndarray, rows: np.ndarray | None = None, drive=None) -> np.ndarray:
        """Fold residuals of the drop-off jumps (noise units)."""
        sel = slice(None) if rows is None else rows
        w = self.jump_omega[sel]
        out = np.empty(w.size)
        if w.size:
            u = self.jump_drive[sel] if drive is None else drive(self.jump_drive[sel])
            jump_residuals(p, w, self.jump_amp[sel], np.ascontiguousarray(u, dtype=float), self.jump_sigma[sel], out)
        return out


def fit_implicit(space, points: Points, theta0: np.ndarray, noise_rel: float,
                 rows: np.ndarray | None = None) -> tuple[np.ndarray, float]:
    """Robust least squares of the implicit residuals over θ of ``space`` (no nuisances).

    Returns θ and the robust score (soft-L1 χ² in units of ``noise_rel``)."""
    lo, hi = space.lower, space.upper
    x0 = np.clip(theta0, lo + 1e-9, hi - 1e-9)

    jrows = None if rows is None else np.isin(points.jump_group, np.unique(points.group[rows]))

    def fun(th):
        p = space.pack(th)
        drive = (lambda u: space.drive(th, u)) if "drive_exponent" in space.effects else None
        r = points.residuals(p, rows, drive) / noise_rel
        j = points.jump_residuals(p, jrows, drive)
        return np.where(np.isfinite(r), r, 1e3) if j.size == 0 else np.concatenate(
            [np.where(np.isfinite(r), r, 1e3), np.where(np.isfinite(j), j, 1e3)])

    # robustness scale: the noise, or the start's typical misfit where larger (a soft-L1 loss whose
    # scale is far below every residual is an L1 fit, slow and blind to the bulk)
    r0 = fun(x0)
    c = max(DF_ROBUST_SCALE, float(1.4826 * np.median(np.abs(r0))))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", OptimizeWarning)
        res = least_squares(fun, x0, bounds=(lo, hi), method="trf", loss="soft_l1", f_scale=c,
                            x_scale=1.0, diff_step=1e-6, max_nfev=DF_MAX_NFEV * (x0.size + 1), xtol=1e-6, ftol=1e-6)
    r = fun(res.x)
    c = DF_ROBUST_SCALE
    return res.x.copy(), float(np.sum(2.0 * c * c * (np.sqrt(1.0 + (r / c) ** 2) - 1.0)))


def backbone_start(sweeps, n_levels: int) -> tuple[float, float, list[tuple[float, float, float]]]:
    """f0 (Hz) and κ = k_nl/k (1/m²) from the backbone f_pk² = f0²(1 + ¾κA_pk²) over the levels.

    Per level the sweep with the largest peak is the one that rode the resonant branch (the up
    sweep of a hardening spring, the down sweep of a softening one): its last point before the
    jump is on the backbone. Returns κ = 0 when fewer than two levels are given. Also returns the
    per-level (U, f_pk, A_pk)."""
    peaks = []
    for lv in range(n_levels):
        bs = [b for b in sweeps if b.level == lv]
        if not bs:
            continue
        b = max(bs, key=lambda s: float(np.max(s.amplitude_m)))
        f = b.frequency_Hz[b.valid]
        i = int(np.argmax(b.amplitude_m))
        peaks.append((b.drive_peak, float(f[i]), float(b.amplitude_m[i])))
    pk = np.asarray(peaks)
    if pk.shape[0] < 2 or np.ptp(pk[:, 2]) <= 0:
        return float(pk[0, 1]), 0.0, peaks
    X = np.vstack([np.ones(pk.shape[0]), pk[:, 2] ** 2]).T
    c, *_ = np.linalg.lstsq(X, pk[:, 1] ** 2, rcond=None)
    if not c[0] > 0:
        return float(pk[np.argmin(pk[:, 2]), 1]), 0.0, peaks
    return math.sqrt(c[0]), float(c[1] / c[0] / 0.75), peaks
