"""Validated API, private to :mod:`resonator.diagnosis.diagnose`: what the baseline gets wrong, as measured features.

Every feature is a dict ``{feature, value, unit, significant, text, sigma}``: a number, its
size against the noise (``sigma`` = value / its standard error) and one plain sentence with
numbers. Significant means beyond ``SIGNIFICANCE`` standard errors.
"""

from __future__ import annotations

import math

import numpy as np

from emfield.units import format_number, format_sigma
from resonator.diagnosis.common._noise import resolution_sd

__all__: list[str] = []

SIGNIFICANCE = 4.0
# a model-free backbone at least this many standard errors from flat decides the family's sign: a fit
# that contradicts it has failed, whatever its χ²
BACKBONE_DECISIVE = 10.0


def feature(name: str, value: float, unit: str, sigma: float, text: str) -> dict:
    sig = bool(np.isfinite(sigma) and abs(sigma) >= SIGNIFICANCE)
    return {"feature": name, "value": float(value), "unit": unit, "significant": sig,
            "sigma": float(sigma) if np.isfinite(sigma) else 0.0, "text": text}


def peak_of(f: np.ndarray, a: np.ndarray, rel_noise: float) -> tuple[float, float, float, float]:
    """Peak frequency (Hz) by a parabola through log A at the maximum, its standard error (Hz),
    the peak amplitude (m) and its relative standard error."""
    good = np.isfinite(a) & (a > 0)
    f, a = f[good], a[good]
    order = np.argsort(f)
    f, a = f[order], a[order]
    i = int(np.argmax(a))
    if i == 0 or i == f.size - 1:
        return float(f[i]), float("inf"), float(a[i]), rel_noise
    x = f[i - 1:i + 2]
    y = np.log(a[i - 1:i + 2])
    h1, h2 = x[1] - x[0], x[2] - x[1]
    # divided differences of the parabola through 3 (possibly uneven) points
    d1 = (y[1] - y[0]) / h1
    d2 = (y[2] - y[1]) / h2
    c = (d2 - d1) / (x[2] - x[0])
    if c >= 0:
        return float(x[1]), float("inf"), float(a[i]), rel_noise
    b = d1 - c * (x[0] + x[1])
    fv = -b / (2 * c)
    fv = float(np.clip(fv, x[0], x[2]))
    yv = float(np.log(a[i]) + b * (fv - x[1]) + c * (fv * fv - x[1] * x[1]))
    # propagated error of the vertex for independent log-noise on the three points
    grads = []
    for j in range(3):
        yy = y.copy()
        eps = 1e-6
        yy[j] += eps
        dd1 = (yy[1] - yy[0]) / h1
        dd2 = (yy[2] - yy[1]) / h2
        cc = (dd2 - dd1) / (x[2] - x[0])
        bb = dd1 - cc * (x[0] + x[1])
        grads.append(((-bb / (2 * cc)) - (-b / (2 * c))) / eps if cc < 0 else 0.0)
    sf = rel_noise * math.sqrt(sum(g * g for g in grads))
    return fv, max(sf, 1e-9), float(math.exp(yv)), rel_noise


def _fmt_drive(label: str) -> str:
    """A level label without its 'peak'/'rms' qualifier ("80 mA peak" -> "80 mA"; "2 V" stays)."""
    head, _, tail = label.rpartition(" ")
    return head if tail in ("peak", "rms") else label


def _micro(x: float, unit: str = "m") -> str:
    """A response length in millionths of its unit: µm, or µ of a declared sensor unit (µstrain)."""
    return f"{x * 1e6:.3g} µ{unit}"


def backbone(levels, noise_amp: float, unit: str = "m") -> list[dict]:
    """levels: list of (drive label, f, a_meas, a_base) per level (all rows of one sweep)."""
    rows = []
    for label, f, am, ab in levels:
        fm, sm, pm, _ = peak_of(f, am, noise_amp)
        fb, _, _, _ = peak_of(f, ab, 0.0)
        if not (np.isfinite(sm) and np.isfinite(fb)):
            continue
        rows.append((label, fm - fb, sm, pm, fb))
    if not rows:
        return []
    out = []
    law = ""
    df = np.array([r[1] for r in rows])
    s = np.array([r[2] for r in rows])
    A = np.array([r[3] for r in rows])
    k = int(np.argmax(np.abs(df) / s))
    label, d, sd, amp, fb_top = rows[int(np.argmax(A))]
    direction = "low" if d > 0 else "high"
    text = (f"the linear model places the resonance at {_fmt_drive(label)} {abs(d):.3g} Hz too {direction} "
            f"(peak amplitude {_micro(amp, unit)}; {format_sigma(abs(d) / sd)} σ)")
    if len(rows) >= 2:
        w = 1.0 / s ** 2
        a2 = A ** 2
        slope = float(np.sum(w * df * a2) / np.sum(w * a2 * a2))
        sslope = float(1.0 / math.sqrt(np.sum(w * a2 * a2)))
        law = ""
        big = np.abs(df) > 3 * s
        if big.sum() >= 3 and np.ptp(np.log(A[big])) > 0.2:
            expo = float(np.polyfit(np.log(A[big]), np.log(np.abs(df[big])), 1)[0])
            law = f"; the error grows with amplitude to the power {expo:.1f}" + (" (a cubic spring gives exponent 2)"
                                                                                   if 1.5 <= expo <= 2.5 else "")
        elif abs(slope) > SIGNIFICANCE * sslope:
            law = "; the error grows with amplitude squared"
        # per mm² in SI (a readable size), per unit² of a declared sensor unit (strain has no mm)
        scale, per = (1e-6, "Hz/mm²") if unit == "m" else (1.0, f"Hz/{unit}²")
        btext = (f"the resonance shift of the linear model grows with the peak amplitude over {len(rows)} levels"
                 + (law.replace("; the error grows with", ", as") if law else "")
                 + f" (Δf/A² = {format_number(slope * scale)} ± {format_sigma(sslope * scale)} {per}, "
                   f"{format_sigma(abs(slope) / sslope)} σ)")
        out.append(feature("backbone_shift_per_amplitude_squared", slope * scale, per, slope / sslope, btext))
    top = feature("resonance_shift_largest_level", d, "Hz", d / sd, text + law)
    top["peak_amplitude_m"] = float(amp)
    top["baseline_peak_Hz"] = float(fb_top)
    out.insert(0, top)
    del k
    return out


def linearity(levels, noise_amp: float) -> list[dict]:
    """levels: (drive label, drive value, f, a_meas) per level; exponent of peak amplitude vs drive."""
    pts = []
    for label, u, f, am in levels:
        _, _, pk, _ = peak_of(f, am, noise_amp)
        pts.append((label, u, pk))
    if len(pts) < 2:
        return []
    u = np.array([p[1] for p in pts])
    a = np.array([p[2] for p in pts])
    if np.ptp(np.log(u)) <= 0:
        return []
    X = np.vstack([np.log(u), np.ones_like(u)]).T
    coef, *_ = np.linalg.lstsq(X, np.log(a), rcond=None)
    cov = noise_amp ** 2 * np.linalg.pinv(X.T @ X)
    expo = float(coef[0])
    se = float(math.sqrt(max(cov[0, 0], 1e-30)))
    kind = "sub-linearly" if expo < 1 else "super-linearly"
    text = (f"the peak amplitude grows {kind} with the drive, as drive to the power {expo:.3f} from {_fmt_drive(pts[0][0])} "
            f"to {_fmt_drive(pts[-1][0])} (a linear model gives exactly 1; {format_sigma(abs(expo - 1) / se)} σ)")
    return [feature("peak_amplitude_drive_exponent", expo, "1", (expo - 1.0) / se, text)]


def hysteresis(pairs, noise_amp: float) -> list[dict]:
    """pairs: (drive label, f_up, a_up, f_down, a_down) for levels with both directions."""
    best = None
    for label, fu, au, fd, ad in pairs:
        lo, hi = max(fu.min(), fd.min()), min(fu.max(), fd.max())
        if hi <= lo:
            continue
        grid = np.union1d(fu[(fu >= lo) & (fu <= hi)], fd[(fd >= lo) & (fd <= hi)])
        ou, od = np.argsort(fu), np.argsort(fd)
        lu = np.interp(grid, fu[ou], np.log(au[ou]))
        ld = np.interp(grid, fd[od], np.log(ad[od]))
        d = np.abs(lu - ld)
        j = int(np.argmax(d))
        z = d[j] / (noise_amp * math.sqrt(2))
        if best is None or z > best[0]:
            best = (z, label, float(grid[j]), float(math.expm1(d[j])), grid[d > 4 * noise_amp * math.sqrt(2)])
    if best is None:
        return []
    z, label, fj, rel, wide = best
    if wide.size >= 1:
        text = (f"the up and down sweeps at {_fmt_drive(label)} differ by {rel * 100:.3g} % at {fj:.4g} Hz, "
                f"over {wide.min():.4g}–{wide.max():.4g} Hz (hysteresis; the linear model has none; {format_sigma(z)} σ)")
    else:
        text = (f"the up and down sweeps at {_fmt_drive(label)} differ by at most {rel * 100:.3g} % "
                f"(at {fj:.4g} Hz; {format_sigma(z)} σ)")
    return [feature("up_down_hysteresis", rel * 100, "%", z, text)]


def jumps(sweeps, noise_amp: float) -> list[dict]:
    """sweeps: (label, f, a_meas, a_base) in measurement order: largest step beyond the baseline's."""
    best = None
    for label, f, am, ab in sweeps:
        ok = np.isfinite(am) & np.isfinite(ab) & (am > 0) & (ab > 0)
        f, am, ab = f[ok], am[ok], ab[ok]
        if f.size < 3:
            continue
        sm = np.diff(np.log(am))
        sb = np.diff(np.log(ab))
        # a jump: a step larger than the baseline's and than both neighbouring measured steps
        nb = np.maximum(np.r_[0.0, np.abs(sm[:-1])], np.r_[np.abs(sm[1:]), 0.0])
        ex = np.abs(sm) - np.maximum(np.abs(sb), nb)
        j = int(np.argmax(ex))
        z = ex[j] / (noise_amp * math.sqrt(2))
        if best is None or z > best[0]:
            best = (z, label, f[j], f[j + 1], math.expm1(sm[j]), math.expm1(sb[j]))
    if best is None:
        return []
    z, label, f1, f2, rm, rb = best
    verb = "drops" if rm < 0 else "rises"
    text = (f"the {label} sweep {verb} {abs(rm) * 100:.3g} % between {f1:.4g} and {f2:.4g} Hz, the linear model "
            f"{abs(rb) * 100:.3g} % ({format_sigma(z)} σ): a jump")
    if z < SIGNIFICANCE:
        text = f"no jump beyond the noise: the largest excess step is in the {label} sweep ({format_sigma(z)} σ)"
    return [feature("largest_jump", abs(rm) * 100, "%", z, text)]


def offsets(points, noise_off_rel: float, unit: str = "m") -> list[dict]:
    """points: (amplitude, offset) arrays over all sweeps; DC offset against amplitude squared.

    The offset noise is relative to the amplitude (``noise_off_rel``), so offset/amplitude is fitted
    as a line in amplitude: offset = s·A² + c·A.
    """
    a, o = points
    if a.size < 5 or noise_off_rel <= 0:
        return []
    y = o / a
    X = np.vstack([a, np.ones_like(a)]).T
    coef, *_ = np.linalg.lstsq(X, y, rcond=None)
    cov = noise_off_rel ** 2 * np.linalg.pinv(X.T @ X)
    se = math.sqrt(max(cov[0, 0], 1e-300))
    slope = float(coef[0])
    at = float(np.max(a))
    text = (f"the measured DC offset moves by {_micro(slope * at * at, unit)} at {_micro(at, unit)} amplitude "
            f"(∝ amplitude²; the linear model has no offset; {format_sigma(abs(slope) / se)} σ)"
            + (": an asymmetric spring" if abs(slope) / se >= SIGNIFICANCE else ""))
    return [feature("dc_offset_per_amplitude_squared", slope, "1/m", slope / se, text)]


def ringdown(t: np.ndarray, e: np.ndarray, noise_rel: float) -> list[dict]:
    """Curvature of the log envelope of the free decay (0 for viscous damping).

    ``noise_rel``: σ of every extremum relative to the first (the sensor's noise, the same in
    metres throughout), so log |e_i| has σ_i = noise_rel·|e_0|/|e_i|: weighted least squares. With
    one relative σ the sinking tail would count as sure as the start and its noise as curvature."""
    if t.size < 5:
        return []
    tt = t - t[0]
    sd = noise_rel * abs(e[0]) / np.abs(e)
    w = 1.0 / sd
    X = np.vstack([tt ** 2, tt, np.ones_like(tt)]).T
    y = np.log(np.abs(e))
    coef, *_ = np.linalg.lstsq(X * w[:, None], y * w, rcond=None)
    Xw = X * w[:, None]
    cov = np.linalg.pinv(Xw.T @ Xw)
    se = math.sqrt(max(cov[0, 0], 1e-300))
    c = float(coef[0])
    T = float(tt[-1])
    # change of the decay rate across the record, relative to its mean
    rate0, rate1 = -(coef[1]), -(coef[1] + 2 * c * T)
    how = ("faster at large amplitude than an exponential (as quadratic damping, or a hardening spring "
           "through its higher frequency, make it)" if c > 0 else
           "faster at small amplitude than an exponential (as Coulomb friction makes it)")
    text = (f"the ring-down decays {how}: the decay rate changes from {rate0:.4g} to {rate1:.4g} 1/s over "
            f"{T * 1e3:.3g} ms ({format_sigma(abs(c) / se)} σ; viscous damping keeps it constant)")
    return [feature("ringdown_log_envelope_curvature", c, "1/s²", c / se, text)]


def static(z: np.ndarray, f: np.ndarray) -> list[dict]:
    """Asymmetry (z² term) and curvature (z³ term) of the static force-displacement curve."""
    if z.size < 6:
        return []
    zmax = float(np.max(np.abs(z)))
    # in u = z/zmax the columns are O(1): micrometre displacements cubed would make XᵀX singular to
    # the pseudo-inverse, and its covariance zero
    u = z / zmax
    X = np.vstack([u ** 3, u ** 2, u, np.ones_like(u)]).T
    coef, *_ = np.linalg.lstsq(X, f, rcond=None)
    r = f - X @ coef
    # the residual variance, never below the rounding of the forces (an exact curve is not infinitely sure)
    s2 = max(float(np.sum(r * r) / max(z.size - 4, 1)), resolution_sd(f) ** 2)
    cov = s2 * np.linalg.inv(X.T @ X)
    scale = np.array([zmax ** 3, zmax ** 2, zmax])
    k3, k2, k1 = (float(c) for c in coef[:3] / scale)
    s3, s2_ = (math.sqrt(max(float(cov[i, i]), 0.0)) / scale[i] for i in range(2))
    out = []
    text = (f"the static force–displacement curve is asymmetric: k2 = {k2:.3g} N/m², i.e. {k2 * zmax / k1 * 100:.3g} % "
            f"of the linear stiffness at {zmax * 1e6:.3g} µm ({format_sigma(abs(k2) / s2_)} σ)")
    out.append(feature("static_asymmetry_k2", k2, "N/m²", k2 / s2_, text))
    kind = "stiffens" if k3 > 0 else "softens"
    text = (f"the static curve {kind} with displacement: k3 = {k3:.3g} N/m³, {k3 * zmax ** 2 / k1 * 100:.3g} % "
            f"of the linear stiffness at {zmax * 1e6:.3g} µm ({format_sigma(abs(k3) / s3)} σ)")
    out.append(feature("static_curvature_k3", k3, "N/m³", k3 / s3, text))
    return out


def misfit(rms_base_m: float, chi2: float, n: int, unit: str = "m") -> dict:
    """Baseline residual against the noise: sqrt(χ²/n) and its z-score (χ² − n)/sqrt(2n)."""
    ratio = math.sqrt(max(chi2, 0.0) / max(n, 1))
    text = (f"the linear model misses the data by {_micro(rms_base_m, unit)} rms on the sweeps, {ratio:.2g} times "
            f"the data's own (model-free) noise")
    return feature("baseline_misfit_vs_noise", ratio, "1", (chi2 - n) / math.sqrt(2.0 * max(n, 1)), text)


def model_free_backbone(levels) -> dict | None:
    """The measured backbone, without a model: peak frequency against peak amplitude over the levels.

    ``levels``: (drive label, f (Hz), A) of the sweep with the largest peak of each level. The peak
    is the largest measured point; its frequency is known to the grid: the larger of the parabola's
    standard error and a step over √12 (at a jump the fold lies within the next step). A weighted
    line f_pk = f0 + b·A_pk² gives b and its standard error (scaled up by the misfit with three
    levels or more). Returns the feature (``direction`` 'hardening', 'softening' or 'flat'), or None
    with fewer than two levels of distinct peak amplitude."""
    rows = []
    for label, f, a in levels:
        good = np.isfinite(a) & (a > 0)
        f, a = np.asarray(f)[good], np.asarray(a)[good]
        if a.size < 3:
            continue
        order = np.argsort(f)
        f, a = f[order], a[order]
        i = int(np.argmax(a))
        step = float(np.median(np.diff(f))) if f.size > 1 else 0.0
        fv, sf, _, _ = peak_of(f, a, 0.0)
        fv = float(f[i]) if not np.isfinite(sf) else fv
        se = max(step / math.sqrt(12.0), 0.0)
        rows.append((label, fv, se if se > 0 else 1e-12 * fv, float(a[i])))
    if len(rows) < 2:
        return None
    fp = np.array([r[1] for r in rows])
    sf = np.array([r[2] for r in rows])
    a2 = np.array([r[3] for r in rows]) ** 2
    if np.ptp(a2) <= 0:
        return None
    w = 1.0 / sf ** 2
    X = np.vstack([np.ones_like(a2), a2]).T
    cov = np.linalg.inv(X.T @ (w[:, None] * X))
    coef = cov @ (X.T @ (w * fp))
    dof = len(rows) - 2
    scale = 1.0
    if dof > 0:
        chi2 = float(np.sum(w * (fp - X @ coef) ** 2))
        scale = max(1.0, math.sqrt(chi2 / dof))
    b = float(coef[1])
    sb = float(math.sqrt(cov[1, 1])) * scale
    sigma = b / sb if sb > 0 else float("inf")
    direction = "flat" if abs(sigma) < SIGNIFICANCE else ("hardening" if b > 0 else "softening")
    lo, hi = rows[int(np.argmin(a2))], rows[int(np.argmax(a2))]
    text = (f"the measured peak moves from {lo[1]:.6g} Hz to {hi[1]:.6g} Hz as its amplitude grows over "
            f"{len(rows)} levels: a {direction} backbone" if direction != "flat" else
            f"the measured peak frequency does not move with the amplitude over {len(rows)} levels beyond "
            f"its resolution")
    out = feature("backbone_model_free", b, "Hz per amplitude squared", sigma,
                  text + f" ({format_sigma(abs(sigma))} σ, model-free)")
    out["direction"] = direction
    out["decisive"] = bool(abs(sigma) >= BACKBONE_DECISIVE)
    out["peaks"] = [{"level": r[0], "frequency_Hz": r[1], "frequency_se_Hz": r[2], "amplitude": r[3]} for r in rows]
    return out


TAIL_BELOW_PEAK = 0.5       # the off-resonance tail: below the lowest level's peak, under this fraction of its amplitude
TAIL_MIN_POINTS = 3


def drive_tail(levels, noise_amp: float) -> list[dict]:
    """The off-resonance tail per unit drive across the levels, against the model's.

    ``levels``: (drive label, declared drive, f, a_meas, a_model) per level, ascending drive. Below
    resonance, where the lowest level is under TAIL_BELOW_PEAK of its peak, the response is close to
    linear in the excitation, so the measured ratio A/U at the shared tail frequencies, from the
    lowest level to each other one, shows how the excitation scales with the declared drive; the
    model's own ratio at the same points (what its spring makes of the larger drive) is subtracted.
    Significant at the top level: the drive is not proportional to the declared level."""
    if len(levels) < 2:
        return []
    rows = []
    for label, u, f, am, ap in levels:
        ok = np.isfinite(am) & (am > 0) & np.isfinite(ap) & (ap > 0)
        order = np.argsort(f[ok])
        rows.append((label, float(u), f[ok][order], am[ok][order], ap[ok][order]))
    base = rows[0]
    i_pk = int(np.argmax(base[3]))
    f_pk = float(base[2][i_pk])
    grid = base[2][:i_pk][base[3][:i_pk] <= TAIL_BELOW_PEAK * base[3][i_pk]]
    lo = max(float(r[2].min()) for r in rows)
    grid = grid[grid >= lo]
    if grid.size < TAIL_MIN_POINTS:
        return []

    def ratio(r, k):
        return np.log(np.interp(grid, r[2], r[k]) / r[1])

    per = []
    for r in rows[1:]:
        dm = float(np.mean(ratio(r, 3) - ratio(base, 3)))
        dp = float(np.mean(ratio(r, 4) - ratio(base, 4)))
        per.append((r[0], dm, dp))
    se = noise_amp * math.sqrt(2.0 / grid.size)
    label, dm, dp = per[-1]
    z = (dm - dp) / se
    verb = "falls" if dm < 0 else "rises"
    text = (f"the off-resonance tail per unit drive {verb} {abs(math.expm1(dm)) * 100:.3g} % from "
            f"{_fmt_drive(base[0])} to {_fmt_drive(label)} (at {grid.size} frequencies below "
            f"{grid.max():.4g} Hz, under the {f_pk:.4g} Hz peak), where the linear model gives {math.expm1(dp) * 100:+.2g} %: "
            f"the excitation is not proportional to the declared drive ({format_sigma(abs(z))} σ)")
    out = feature("tail_per_drive", math.expm1(dm - dp) * 100, "%", z, text)
    out["per_level"] = [{"level": lab, "measured_change": math.expm1(a), "model_change": math.expm1(b)}
                        for lab, a, b in per]
    return [out]
