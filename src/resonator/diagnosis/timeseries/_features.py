"""Validated API, private to :mod:`resonator.diagnosis.timeseries`: what a fitted time-series model gets wrong, as
measured features (backbone, harmonics, offset, gain over the record)."""

from __future__ import annotations

import math

import numpy as np
from emfield.errors import InputError

from resonator import layout
from resonator import force_kernels
from resonator.diagnosis.timeseries import _inverse as inverse
from resonator.diagnosis.timeseries._fit import TimeSeriesFit, _as_series, _sample_interval, kernel_input

# Discrepancy features: windows of at least this many resonance periods ...
FEATURE_WINDOW_PERIODS = 3.0
FEATURE_WINDOW_DECAYS = 4.0    # ... and at least this many amplitude decay times
FEATURE_T = 4.0                # |t| for a feature to be called significant
# Reversal dead-band: |ẏ| below this many velocity-noise deviations (and this share of the rms
# velocity) counts as standing still; fewer reversals than MIN_REVERSALS say nothing.
STILL_NOISE_FACTOR = 3.0
STILL_VELOCITY_SHARE = 0.02
MIN_REVERSALS = 6
DWELL_RATIO = 2.0              # measured dwell over the model's for a dead-band to be significant
REVERSAL_BAND_FACTOR = 2.0     # filter band of the dwell, over the motion's (falls back to 1)


# ------------------------------------------------------------------------------------------------
# discrepancy features of a (baseline) fit's residual
def _feature(feature: str, value: float, unit: str, significant: bool, text: str) -> dict:
    return {"feature": feature, "value": float(value), "unit": unit, "significant": bool(significant),
            "text": text}


def _windows(n: int, length: int) -> list[slice]:
    length = max(8, min(length, n // 4))
    return [slice(i, i + length) for i in range(0, n - length + 1, length)]


def _slope_fit(x: np.ndarray, y: np.ndarray) -> tuple[float, float, float]:
    """Least-squares line y = a + b x: (a, b, standard error of b)."""
    A = np.column_stack([np.ones_like(x), x])
    sol, *_ = np.linalg.lstsq(A, y, rcond=None)
    r = y - A @ sol
    dof = max(x.shape[0] - 2, 1)
    cov = np.linalg.pinv(A.T @ A) * float(r @ r) / dof
    return float(sol[0]), float(sol[1]), float(math.sqrt(max(cov[1, 1], 0.0)))


def _backbone_features(fit: TimeSeriesFit, dt: float, u: np.ndarray, y: np.ndarray,
                       win: list[slice]) -> list[dict]:
    """Effective stiffness and damping per window against amplitude (the time-series backbone).

    In each window, k_w and R_w solve g·u + F0 − m·ÿ = k_w·y + R_w·ẏ in the least-squares sense
    (ẏ, ÿ by central differences of the measured displacement; m, g, F0 from the fit). A linear
    resonator has k_w, R_w independent of the amplitude; cubic stiffness makes k_w grow (or fall)
    with amplitude², quadratic damping and friction make R_w change with amplitude.
    """
    p = fit.p
    m = p[layout.P_MASS]
    g = float(force_kernels.gain(0.0, p))
    yd = np.gradient(y, dt)
    ydd = np.gradient(yd, dt)
    f = g * u + fit.force_offset_N - m * ydd
    rows = []
    for w in win:
        yc = y[w] - np.mean(y[w])
        A = np.column_stack([y[w], yd[w], np.ones(yc.shape[0])])
        sol, *_ = np.linalg.lstsq(A, f[w], rcond=None)
        rows.append((math.sqrt(2.0) * float(np.std(yc)), float(sol[0]), float(sol[1])))
    arr = np.array(rows)
    ok = arr[:, 0] > 0.0
    if np.count_nonzero(ok) < 6:
        return []
    amp, kw, rw = arr[ok, 0], arr[ok, 1], arr[ok, 2]
    if np.ptp(amp) <= 0.1 * np.max(amp):
        return []
    a_lo, a_hi = float(np.min(amp)), float(np.max(amp))
    out = []
    k0, ck, sek = _slope_fit(amp ** 2, kw)
    dk = ck * (a_hi ** 2 - a_lo ** 2) / abs(k0) if k0 != 0 else 0.0
    se_dk = sek * (a_hi ** 2 - a_lo ** 2) / abs(k0) if k0 != 0 else 0.0
    out.append(_feature(
        "timeseries_stiffness_vs_amplitude", dk, "1", abs(ck) > FEATURE_T * sek,
        f"the effective stiffness {'rises' if dk >= 0 else 'falls'} by {100.0 * abs(dk):.3g} % "
        f"(±{100.0 * se_dk:.2g}) from {a_lo:.3g} m to {a_hi:.3g} m amplitude, in proportion to "
        f"amplitude squared: the resonance moves {'up' if dk >= 0 else 'down'} with amplitude"))
    r0, cr, ser = _slope_fit(amp, rw)
    dr = cr * (a_hi - a_lo) / abs(r0) if r0 != 0 else 0.0
    se_dr = ser * (a_hi - a_lo) / abs(r0) if r0 != 0 else 0.0
    out.append(_feature(
        "timeseries_damping_vs_amplitude", dr, "1", abs(cr) > FEATURE_T * ser,
        f"the effective damping {'rises' if dr >= 0 else 'falls'} by {100.0 * abs(dr):.3g} % "
        f"(±{100.0 * se_dr:.2g}) from {a_lo:.3g} m to {a_hi:.3g} m amplitude"))
    return out


def _dwells(v: np.ndarray, still: float) -> np.ndarray:
    """Samples spent with |v| <= still around each reversal (a sign change between two runs of
    |v| > still), one entry per reversal."""
    moving = np.flatnonzero(np.abs(v) > still)
    if moving.size < 2:
        return np.zeros(0)
    gaps = np.diff(moving)
    flips = np.sign(v[moving[1:]]) != np.sign(v[moving[:-1]])
    return (gaps[flips] - 1).astype(float)


def _reversal_feature(fit: TimeSeriesFit, dt: float, y: np.ndarray, band_Hz: float,
                      noise_floor_m: float) -> list[dict]:
    """Dead-band at velocity reversals: how long the measured body stands still where its velocity
    changes sign, against the same measure of the fit's simulation (same filter, no noise)."""
    # a short stick needs a short filter: the widest band the record can still be differentiated in
    band = REVERSAL_BAND_FACTOR * band_Hz
    d = inverse.derivatives(y, dt, band, noise_floor_m)
    if d is None:
        band = band_Hz
        d = inverse.derivatives(y, dt, band, noise_floor_m)
    if d is None:
        return []
    still = max(STILL_NOISE_FACTOR * d.velocity_noise_m_per_s,
                STILL_VELOCITY_SHARE * float(np.std(d.velocity_m_per_s)))
    meas = _dwells(d.velocity_m_per_s, still)
    sim_v = inverse.derivatives(fit.simulated_m, dt, band, noise_floor_m)
    if meas.size < MIN_REVERSALS or sim_v is None:
        return []
    model = _dwells(sim_v.velocity_m_per_s, still)
    dm = float(np.mean(meas)) * dt
    dsim = float(np.mean(model)) * dt if model.size else 0.0
    se = float(np.std(meas)) * dt / math.sqrt(meas.size)
    sig = bool(dm > DWELL_RATIO * dsim and dm - dsim > FEATURE_T * se)
    return [_feature(
        "timeseries_reversal_dwell", dm, "s", sig,
        f"at its {meas.size} velocity reversals the measured body stands still (|v| <= {still:.2g} m/s) for "
        f"{dm:.3g} s on average, the {'linear ' if not fit.effects else ''}model for {dsim:.3g} s"
        + (": a friction dead-band (the drive must exceed Fc before the body moves back)" if sig else ""))]


def timeseries_discrepancies(fit: TimeSeriesFit, time_s, drive, displacement_m,
                             noise_rms_m: float | None = None, *, noise_floor_m: float | None = None,
                             band_Hz: float | None = None) -> list[dict]:
    """What a (linear) fit gets wrong in a time series, as plain feature dicts.

    Parameters
    ----------
    fit : TimeSeriesFit
        Usually the linear baseline.
    time_s, drive, displacement_m : array_like
        The record the fit was made on (s, drive unit, m).
    noise_rms_m : float or None
        Noise level, m (None: the fit's own rms error, i.e. nothing counts as beyond it).
    noise_floor_m, band_Hz : float or None
        Model-free white-noise level of the displacement (m) and the motion's band (Hz): with both,
        and a record that can be differentiated, the dead-band at velocity reversals is measured.

    Returns
    -------
    list of dict
        ``{feature, value, unit, significant, text}`` for: the amplitude exponent of the error,
        the amplitude-dependent DC offset of the residual, the error against the noise, the
        dwell at velocity reversals (friction dead-band), and the 2nd/3rd harmonics of the residual
        when the drive is a single tone.
    """
    t = _as_series("time_s", time_s)
    dt = _sample_interval(t)
    u = kernel_input(_as_series("drive", drive, t.shape[0]), fit.drive_kind)
    y = _as_series("displacement_m", displacement_m, t.shape[0])
    if fit.residual_m.shape[0] != y.shape[0]:
        raise InputError(f"displacement_m: expected the {fit.residual_m.shape[0]} samples of the fitted "
                         f"record, got {y.shape[0]}")
    return discrepancies_of(fit, dt, u, y, noise_rms_m, noise_floor_m, band_Hz)


def discrepancies_of(fit: TimeSeriesFit, dt: float, u: np.ndarray, y: np.ndarray, noise_rms_m: float | None,
                     noise_floor_m: float | None, band_Hz: float | None) -> list[dict]:
    """:func:`timeseries_discrepancies` of a checked record whose drive ``u`` is already the
    kernel's input (:func:`~resonator.diagnosis.timeseries._fit.kernel_input`) and whose displacement is
    the fitted one (relative to the base for an absolute base-excited record)."""
    r = fit.residual_m
    noise = float(noise_rms_m) if noise_rms_m is not None else fit.rms_error_m
    out: list[dict] = []
    rms = fit.rms_error_m
    out.append(_feature(
        "timeseries_error_vs_noise", rms / max(noise, 1e-300), "1", rms > 2.0 * noise,
        f"the {'linear ' if not fit.effects else ''}model's simulation error is {rms:.3g} m rms, "
        f"{rms / max(noise, 1e-300):.3g} times the noise level ({noise:.3g} m)"))
    k, m, r_d = fit.p[layout.P_K], fit.p[layout.P_MASS], fit.p[layout.P_DAMP]
    f0 = math.sqrt(abs(k / m)) / (2.0 * math.pi) if m > 0 else 1.0 / (20.0 * dt)
    # windows long against the resonance's memory (amplitude decay time 2m/R), so that the error
    # in a window is caused by the drive in the same window
    tau = 2.0 * m / r_d if r_d > 0 else 0.0
    length_s = max(FEATURE_WINDOW_PERIODS / f0, FEATURE_WINDOW_DECAYS * tau)
    win = _windows(y.shape[0], int(round(length_s / dt)))
    yc = y - np.median(y)
    amp = np.array([np.sqrt(2.0) * np.std(yc[w]) for w in win])
    err = np.array([np.sqrt(np.mean(r[w] ** 2)) for w in win])
    mean_r = np.array([np.mean(r[w]) for w in win])
    ok = (amp > 0.0) & (err > 0.0)
    if np.count_nonzero(ok) >= 6 and np.ptp(np.log(amp[ok])) > 0.2:
        _, p_exp, se = _slope_fit(np.log(amp[ok]), np.log(err[ok]))
        big = err[ok][np.argmax(amp[ok])]
        # a linear model with wrong parameters errs in proportion to the amplitude (exponent 1);
        # a missing non-linearity makes the error grow faster
        sig = bool(p_exp - 1.0 > FEATURE_T * se and np.max(err[ok]) > 3.0 * noise)
        out.append(_feature(
            "timeseries_error_amplitude_exponent", p_exp, "1", sig,
            f"the simulation error grows with amplitude^{p_exp:.2g} (±{se:.1g}); {big:.3g} m at the "
            f"largest window amplitude {np.max(amp[ok]):.3g} m"))
        _, c2, se2 = _slope_fit(amp[ok] ** 2, mean_r[ok])
        a_max = float(np.max(amp[ok]))
        shift = c2 * a_max ** 2
        se_shift = se2 * a_max ** 2
        sig_dc = bool(abs(c2) > FEATURE_T * se2 and abs(shift) > noise / math.sqrt(len(win)))
        out.append(_feature(
            "timeseries_dc_offset_vs_amplitude", shift, "m", sig_dc,
            f"the residual's mean shifts by {shift:.3g} m (±{se_shift:.1g}) between zero and the "
            f"largest amplitude {a_max:.3g} m, growing with amplitude squared"))
    out.extend(_backbone_features(fit, dt, u, y, win))
    if noise_floor_m is not None and band_Hz is not None:
        out.extend(_reversal_feature(fit, dt, y, band_Hz, noise_floor_m))
    # harmonics of the residual for a single-tone drive
    uc = u - np.mean(u)
    U = np.abs(np.fft.rfft(uc * np.hanning(uc.shape[0])))
    freqs = np.fft.rfftfreq(uc.shape[0], dt)
    i0 = int(np.argmax(U[1:]) + 1)
    band = slice(max(i0 - 3, 1), i0 + 4)
    if float(np.sum(U[band] ** 2)) > 0.8 * float(np.sum(U[1:] ** 2)):
        f_d = float(freqs[i0])
        R = np.abs(np.fft.rfft(r * np.hanning(r.shape[0])))
        Yf = np.abs(np.fft.rfft(yc * np.hanning(yc.shape[0])))
        fund = float(np.max(Yf[band]))
        for h in (2, 3):
            ih = int(round(h * f_d / (freqs[1] - freqs[0])))
            if ih + 10 >= R.shape[0]:
                continue
            peak = float(np.max(R[ih - 2:ih + 3]))
            floor = float(np.median(np.concatenate([R[max(ih - 40, 1):ih - 5], R[ih + 6:ih + 41]])))
            ratio = peak / max(fund, 1e-300)
            out.append(_feature(
                f"timeseries_residual_harmonic_{h}", ratio, "1", peak > 10.0 * floor,
                f"the residual has a {h}{'nd' if h == 2 else 'rd'} harmonic at {h * f_d:.4g} Hz of "
                f"{100.0 * ratio:.3g} % of the measured fundamental"))
    return out
