"""Validated API, private to :mod:`resonator.diagnosis.timeseries`: inverse dynamics (equation error) of a driven
time series — Savitzky–Golay derivatives of the measured displacement and the linear least squares
of the drive against the force terms of the model.

``g·u + F0 = m·ÿ + R·ẏ + k·y + k_nl·y³ + k2·y² + c2·ẏ|ẏ| + Fc·tanh(ẏ/v_ε)`` is linear in every
coefficient, so one ``lstsq`` gives start values for the output-error fit without any start of its
own. That needs a displacement that can be differentiated twice: the motion must lie well below the
Nyquist frequency, and the record's white noise (measured model-free above the motion's band) must
be small after the filter. :func:`derivatives` says whether it can, and with which noise.

The smoothing speed v_ε of the Coulomb term is set from the velocity noise here (a noisy velocity
near zero must not flip the regressor); the output-error fit later sizes its own v_ε against the
RK4 step (see ``_ts_fit``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.signal import savgol_coeffs, savgol_filter

SG_ORDER = 4                 # polynomial order of the Savitzky–Golay filter (exact for quartics)
# ÿ must beat its own noise by this factor (rms of the filtered ÿ over the noise the filter passes)
MIN_ACCELERATION_SNR = 10.0
MAX_WINDOW_FRACTION = 0.2    # a window longer than this share of the record leaves too little to fit
MIN_WINDOW = 2 * SG_ORDER + 1
VELOCITY_NOISE_FACTOR = 3.0  # v_ε of the regressor, in velocity-noise standard deviations


@dataclass(frozen=True)
class Derivatives:
    """Savitzky–Golay estimates of a displacement record and of their noise (SI units).

    Parameters
    ----------
    displacement_m, velocity_m_per_s, acceleration_m_per_s2 : ndarray
        Filtered y, ẏ and ÿ.
    window : int
        Filter length, samples (odd).
    velocity_noise_m_per_s, acceleration_noise_m_per_s2 : float
        Standard deviation the white displacement noise leaves in ẏ and ÿ.
    """

    displacement_m: np.ndarray
    velocity_m_per_s: np.ndarray
    acceleration_m_per_s2: np.ndarray
    window: int
    velocity_noise_m_per_s: float
    acceleration_noise_m_per_s2: float


def sg_window(dt: float, f_cut_Hz: float) -> int:
    """Odd Savitzky–Golay length whose -3 dB frequency is about ``f_cut_Hz`` (Schafer 2011:
    f_c/(f_s/2) ≈ (N+1)/(3.2 M − 4.6) for length 2M+1, order N)."""
    half = ((SG_ORDER + 1) * 0.5 / (dt * f_cut_Hz) + 4.6) / 3.2
    return max(MIN_WINDOW, 2 * int(math.ceil(half)) + 1)


def derivatives(y: np.ndarray, dt: float, f_cut_Hz: float, noise_m: float | None) -> Derivatives | None:
    """y, ẏ, ÿ filtered to about ``f_cut_Hz``, or None when the record cannot be differentiated
    (no model-free noise level, a window too long for the record, or ÿ below MIN_ACCELERATION_SNR
    times the noise the filter lets through)."""
    if noise_m is None or not (f_cut_Hz > 0.0):
        return None
    w = sg_window(dt, f_cut_Hz)
    if w > MAX_WINDOW_FRACTION * y.shape[0]:
        return None
    ydd = savgol_filter(y, w, SG_ORDER, deriv=2, delta=dt, mode="interp")
    s_a = noise_m * float(np.linalg.norm(savgol_coeffs(w, SG_ORDER, deriv=2, delta=dt)))
    if not (float(np.std(ydd)) > MIN_ACCELERATION_SNR * s_a):
        return None
    ys = savgol_filter(y, w, SG_ORDER, deriv=0, mode="interp")
    yd = savgol_filter(y, w, SG_ORDER, deriv=1, delta=dt, mode="interp")
    s_v = noise_m * float(np.linalg.norm(savgol_coeffs(w, SG_ORDER, deriv=1, delta=dt)))
    return Derivatives(ys, yd, ydd, w, s_v, s_a)


def regressor_smoothing(d: Derivatives) -> float:
    """v_ε of the Coulomb regressor tanh(ẏ/v_ε): a few velocity-noise deviations, m/s."""
    return VELOCITY_NOISE_FACTOR * d.velocity_noise_m_per_s


@dataclass(frozen=True)
class InverseFit:
    """Linear least squares ``b ≈ A·x`` of the inverse dynamics.

    Parameters
    ----------
    names : tuple of str
        One name per column of A.
    coef, stderr : ndarray
        Coefficients and their standard errors (white-residual formula; the residual is coloured,
        so these are lower bounds).
    rms_residual : float
        RMS of b − A·x, in the unit of b.
    """

    names: tuple[str, ...]
    coef: np.ndarray
    stderr: np.ndarray
    rms_residual: float

    def t_value(self, name: str) -> float:
        """coef / stderr of one column (inf for an exact fit)."""
        i = self.names.index(name)
        s = self.stderr[i]
        return float(self.coef[i] / s) if s > 0.0 else math.inf


def solve(names, columns, b: np.ndarray) -> InverseFit | None:
    """Column-normalised least squares of b on the given columns (None: not finite)."""
    A = np.column_stack(columns)
    norm = np.linalg.norm(A, axis=0)
    norm[norm == 0.0] = 1.0
    An = A / norm
    sol, *_ = np.linalg.lstsq(An, b, rcond=None)
    r = b - An @ sol
    dof = max(b.shape[0] - A.shape[1], 1)
    cov = np.linalg.pinv(An.T @ An) * float(r @ r) / dof
    coef = sol / norm
    se = np.sqrt(np.clip(np.diag(cov), 0.0, None)) / norm
    if not (np.all(np.isfinite(coef)) and np.all(np.isfinite(se))):
        return None
    return InverseFit(tuple(names), coef, se, float(math.sqrt(float(r @ r) / b.shape[0])))
