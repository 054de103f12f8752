"""Validated API, private to :mod:`resonator.diagnosis.diagnose`: the fitted parameter space and the residual blocks.

The diagnosis never restates the physics. A candidate model is the packed parameter array ``p``
of :mod:`resonator.layout` with some entries freed (k, R_eq, gain, mass; k_nl, k2, c2, Fc; the
coupling table with its fitted rest offset); predictions come from

* frequency sweeps: :func:`resonator.hb.sweep_packed` (branch-following harmonic balance, so a
  measured jump is predicted on the branch the sweep was on);
* ring-down: a free-decay RK4 integration of the shared force kernel
  :func:`resonator.force_kernels.internal_force` (the extrema of the envelope);
* static curve: :func:`resonator.force_kernels.internal_force` at zero velocity.

Fit vector θ (dimensionless, O(1) near the answer): ``log(k/k0)``, ``log(R/R0)``, ``log(g/g0)``,
optionally ``log(m/m0)``, then one entry per effect scaled by the data (see ``_EFFECT_SCALE``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from resonator import layout
from resonator import force_kernels
from resonator.layout import ACCEL_CONST, ACCEL_CONST_FC
from resonator.hb import sweep_packed
from resonator.diagnosis.sweeps import _branch_kernels as branch_kernels

__all__: list[str] = []

FIT_HARMONICS = 3                 # DC + 3 harmonics: k2's DC/2nd-harmonic coupling is captured
FIT_SAMPLES = 32
FIT_TOL = 1e-8                    # HB Newton tolerance; far below the 1 % measurement noise
RINGDOWN_STEPS_PER_CYCLE = 64     # RK4 steps per natural period in the free decay
FRICTION_MAX = 0.7                # largest Fc over R·ω_ref·A_ref (see Space)
PENALTY = 50.0                    # normalized residual of a point the model cannot reach (escape)
BRANCH_VERTICES = 160             # vertices per flank of a traced response curve (dense near its top)
BRANCH_LOW_FACTOR = 0.3           # the curve is traced down to this fraction of the level's smallest amplitude


@njit(cache=True)
def _free_decay_kind(p, z0, t_end, dt, out_t, out_z, kind):
    """:func:`_free_decay_extrema` for the acceleration ``kind`` of the shared RK4 step."""
    z = z0
    v = 0.0
    t = 0.0
    nmax = out_t.shape[0]
    out_t[0] = 0.0
    out_z[0] = z0
    count = 1
    while t < t_end and count < nmax:
        zn, vn = force_kernels.rk4_step(z, v, dt, 0.0, 0.0, 0.0, p, kind)  # no drive: the free decay
        if not (np.isfinite(zn) and np.isfinite(vn)):
            return -1
        if v != 0.0 and vn * v < 0.0:
            # velocity reversal inside the step: cubic Hermite on z (slopes v) for the extremum
            frac = v / (v - vn)
            tz = z + frac * dt * v + 0.5 * (frac * dt) ** 2 * (vn - v) / dt
            out_t[count] = t + frac * dt
            out_z[count] = tz
            count += 1
        z = zn
        v = vn
        t += dt
    return count


@njit(cache=True)
def _free_decay_extrema(p, z0, t_end, dt, out_t, out_z):
    """RK4 free decay from (z0, 0): times and values of the successive extrema (v = 0), returns count.

    Without drive the coupling multiplies zero, so the constant-coupling kinds give the same
    acceleration without the table lookup."""
    kind = ACCEL_CONST_FC if p[layout.P_FC] != 0.0 else ACCEL_CONST
    return _free_decay_kind(p, z0, t_end, dt, out_t, out_z, kind)


@dataclass
class Scales:
    """Reference values of the data that make θ dimensionless."""

    mass_kg: float
    stiffness_N_per_m: float
    damping_N_s_per_m: float
    gain: float
    amp_ref_m: float
    omega_ref: float
    coil_scale_m: float = 1e-3
    gain_unit: str = "N/A"
    drive_ref: float = 1.0            # declared drive level at which the fitted gain holds (drive_exponent)


@dataclass
class Space:
    """Which entries of p a candidate frees, and how θ maps onto them."""

    effects: tuple[str, ...]
    scales: Scales
    template: np.ndarray                  # packed p with the fixed entries (friction smoothing, ...)
    fit_mass: bool
    table: tuple[np.ndarray, np.ndarray, float, float] | None = None   # kem, dkem, z0, dz
    names: list[str] = field(default_factory=list)
    lower: np.ndarray = field(default=None)
    upper: np.ndarray = field(default=None)

    def __post_init__(self) -> None:
        names = ["log_k", "log_R", "log_gain"] + (["log_m"] if self.fit_mass else [])
        lo = [-3.0, -5.0, -5.0] + ([-3.0] if self.fit_mass else [])
        hi = [3.0, 5.0, 5.0] + ([3.0] if self.fit_mass else [])
        for e in self.effects:
            names.append(e)
            if e == "quadratic_damping":
                lo.append(0.0)
                hi.append(50.0)
            elif e == "coulomb_friction":
                # Fc in units of the viscous force at the largest peak (≈ the drive there): a friction
                # near the drive would stop the motion that the sweeps measured
                lo.append(0.0)
                hi.append(FRICTION_MAX)
            elif e == "coupling_variation":
                lo.append(self._rest_bounds()[0])
                hi.append(self._rest_bounds()[1])
            elif e == "drive_exponent":
                # α − 1: from a drive that barely grows with the level to one growing with its cube
                lo.append(-0.9)
                hi.append(2.0)
            else:
                lo.append(-50.0)
                hi.append(50.0)
        self.names = names
        self.lower = np.asarray(lo, float)
        self.upper = np.asarray(hi, float)

    def _rest_bounds(self) -> tuple[float, float]:
        kem, _, z0, dz = self.table
        s_lo = z0 + 1.2 * self.scales.amp_ref_m
        s_hi = z0 + (kem.size - 1) * dz - 1.2 * self.scales.amp_ref_m
        return s_lo / self.scales.coil_scale_m, s_hi / self.scales.coil_scale_m

    def index(self, name: str) -> int:
        return self.names.index(name)

    def physical(self, theta: np.ndarray) -> dict[str, float]:
        """SI values of the freed quantities."""
        s = self.scales
        out = {
            "stiffness_N_per_m": s.stiffness_N_per_m * math.exp(theta[0]),
            "damping_N_s_per_m": s.damping_N_s_per_m * math.exp(theta[1]),
            "gain": s.gain * math.exp(theta[2]),
            "mass_kg": s.mass_kg * (math.exp(theta[3]) if self.fit_mass else 1.0),
        }
        k, R = out["stiffness_N_per_m"], out["damping_N_s_per_m"]
        for e in self.effects:
            t = theta[self.index(e)]
            if e == "cubic_stiffness":
                out["cubic_stiffness_N_per_m3"] = t * k / s.amp_ref_m ** 2
            elif e == "quadratic_stiffness":
                out["quadratic_stiffness_N_per_m2"] = t * k / s.amp_ref_m
            elif e == "quadratic_damping":
                out["quadratic_damping_N_s2_per_m2"] = t * R / (s.omega_ref * s.amp_ref_m)
            elif e == "coulomb_friction":
                out["coulomb_force_N"] = t * R * s.omega_ref * s.amp_ref_m
            elif e == "coupling_variation":
                out["rest_offset_m"] = t * s.coil_scale_m
            elif e == "drive_exponent":
                out["drive_exponent"] = 1.0 + t
        return out

    def drive(self, theta: np.ndarray, level):
        """The excitation a declared drive level U delivers: U_ref·(U/U_ref)^α with drive_exponent,
        else U itself (the gain turns it into a force)."""
        if "drive_exponent" not in self.effects:
            return level
        alpha = 1.0 + theta[self.index("drive_exponent")]
        ref = self.scales.drive_ref
        return ref * (np.asarray(level, dtype=float) / ref) ** alpha

    def pack(self, theta: np.ndarray) -> np.ndarray:
        v = self.physical(theta)
        p = self.template.copy()
        p[layout.P_MASS] = v["mass_kg"]
        p[layout.P_K] = v["stiffness_N_per_m"]
        p[layout.P_DAMP] = v["damping_N_s_per_m"]
        p[layout.P_KNL] = v.get("cubic_stiffness_N_per_m3", 0.0)
        p[layout.P_K2] = v.get("quadratic_stiffness_N_per_m2", 0.0)
        p[layout.P_C2] = v.get("quadratic_damping_N_s2_per_m2", 0.0)
        p[layout.P_FC] = v.get("coulomb_force_N", 0.0)
        if "rest_offset_m" in v:
            kem, dkem, z0, dz = self.table
            n = kem.size
            rest = v["rest_offset_m"]
            # the fitted gain is k_em at rest: scale the table so that kem(rest) = gain
            k_rest = _kem_at(rest, z0, dz, kem, dkem)
            scale = v["gain"] / k_rest if k_rest != 0.0 else 0.0
            p = np.concatenate([p[:layout.P_FIXED_SIZE], scale * kem, scale * dkem])
            p[layout.P_COUPLING] = layout.COUPLING_TABLE
            p[layout.P_ZREST] = rest
            p[layout.P_TAB_N] = float(n)
            p[layout.P_TAB_Z0] = z0
            p[layout.P_TAB_DZ] = dz
            p[layout.P_KEM0] = v["gain"]
        else:
            p[layout.P_COUPLING] = layout.COUPLING_CONSTANT
            p[layout.P_KEM0] = v["gain"]
        return p

    def physical_jacobian(self, theta: np.ndarray, keys: list[str]) -> np.ndarray:
        """d(physical)/dθ by central differences (for the delta-method uncertainties)."""
        J = np.zeros((len(keys), theta.size))
        for j in range(theta.size):
            h = 1e-6 * max(1.0, abs(theta[j]))
            tp = theta.copy()
            tm = theta.copy()
            tp[j] += h
            tm[j] -= h
            vp, vm = self.physical(tp), self.physical(tm)
            for i, key in enumerate(keys):
                J[i, j] = (vp[key] - vm[key]) / (2 * h)
        return J


def _kem_at(s, z0, dz, kem, dkem) -> float:
    from emfield.interp_kernels import kem_interp

    return float(kem_interp(float(s), float(z0), float(dz), kem, dkem))


# ---------------------------------------------------------------------------------------------
# residual blocks: each returns raw (un-normalized) relative or absolute residuals


@dataclass
class SweepBlock:
    """One measured sweep: residuals of amplitude (relative), offset and phase (absolute)."""

    level: int
    group: int
    direction: str
    frequency_Hz: np.ndarray          # all rows, measurement order
    drive_peak: float
    amplitude_m: np.ndarray           # valid rows only
    valid: np.ndarray
    offset_m: np.ndarray | None
    phase_rad: np.ndarray | None
    label: str

    def predict(self, p: np.ndarray, drive: float | None = None):
        """(amplitude, offset, phase) on the valid rows, or None when the model escaped; ``drive``
        is the excitation delivered (default the declared level)."""
        res = sweep_packed(p, self.drive_peak if drive is None else float(drive), self.frequency_Hz, self.direction, harmonics=FIT_HARMONICS,
                       samples=FIT_SAMPLES, tol=FIT_TOL)
        n = self.frequency_Hz.size
        amp = np.full(n, np.nan)
        off = np.full(n, np.nan)
        ph = np.full(n, np.nan)
        done = res.frequency_Hz.size
        amp[:done] = res.amplitude_m
        off[:done] = res.offset_m
        ph[:done] = res.phase_rad
        return amp[self.valid], off[self.valid], ph[self.valid], res.jumped


@dataclass
class RingDownBlock:
    """Free decay: the measured extrema (signed) from the first one, and their half-cycle numbers
    (a gap in time skips numbers); residual relative to |E|."""

    t_s: np.ndarray
    extrema_m: np.ndarray
    label: str
    index: np.ndarray | None = None     # None: consecutive half cycles

    def predict(self, p: np.ndarray, z_start: float) -> np.ndarray:
        m, k = p[layout.P_MASS], p[layout.P_K]
        period = 2 * math.pi * math.sqrt(m / k)
        dt = period / RINGDOWN_STEPS_PER_CYCLE
        t_end = (self.t_s[-1] - self.t_s[0]) * 1.3 + period
        nmax = max(int(4 * t_end / period) + 8, 0 if self.index is None else int(self.index[-1]) + 8)
        out_t = np.empty(nmax)
        out_z = np.empty(nmax)
        cnt = _free_decay_extrema(p, z_start, t_end, dt, out_t, out_z)
        pred = np.zeros(self.extrema_m.size)
        if cnt <= 0:
            return pred
        k = np.arange(pred.size) if self.index is None else self.index
        have = k < cnt
        pred[have] = out_z[k[have]]
        return pred


@dataclass
class StaticBlock:
    """Static force-displacement curve: the restoring force at zero velocity."""

    displacement_m: np.ndarray
    force_N: np.ndarray
    label: str

    def predict(self, p: np.ndarray) -> np.ndarray:
        return _static_force(p, self.displacement_m)


@njit(cache=True)
def _static_force(p, z):
    out = np.empty(z.shape[0])
    for i in range(z.shape[0]):
        out[i] = force_kernels.internal_force(z[i], 0.0, p)
    return out


def branch_predictions(p: np.ndarray, force: float, blocks: list, sigma_f: float, sigma_a: float) -> list:
    """Scores of the sweeps of one drive level on the model's stable response branches.

    For each block: (signed distance to the nearest stable steady state as a relative amplitude
    (σ_a units times σ_a; positive where the model lies above the point), the amplitude of the
    stable state at the point's frequency nearest in amplitude, the offset and the phase of the
    nearest stable state), valid rows only; NaN where the model has no stable branch."""
    x_lw = np.concatenate([np.log(2 * math.pi * b.frequency_Hz[b.valid]) for b in blocks])
    x_la = np.concatenate([np.log(b.amplitude_m) for b in blocks])
    nv = 2 * BRANCH_VERTICES + 1
    lw, la, z0, ph = (np.zeros(nv) for _ in range(4))
    ok = np.zeros(nv, dtype=np.bool_)
    stable = np.zeros(nv, dtype=np.bool_)
    n = x_lw.size
    d, near_la, near_z0, near_ph, vla = (np.full(n, np.nan) for _ in range(5))
    a_lo = BRANCH_LOW_FACTOR * float(np.exp(x_la.min()))
    count = branch_kernels.response_curve(p, float(force), a_lo, BRANCH_VERTICES, lw, la, z0, ph, ok, stable)
    if count > 0:
        branch_kernels.nearest_stable(lw, la, z0, ph, ok, stable, count, x_lw, x_la, float(sigma_f), float(sigma_a),
                          d, near_la, near_z0, near_ph, vla)
    out = []
    start = 0
    for b in blocks:
        m = b.amplitude_m.size
        sl = slice(start, start + m)
        start += m
        out.append((-d[sl] * sigma_a, np.exp(vla[sl]), near_z0[sl], near_ph[sl]))
    return out
