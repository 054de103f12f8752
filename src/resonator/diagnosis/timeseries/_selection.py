"""Validated API, private to :mod:`resonator.diagnosis.timeseries`: the time-series diagnosis — candidates fitted on
the first part of the record, selected on the held-out rest against the noise, and the cause."""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import replace
from itertools import combinations
from typing import Sequence

import numpy as np
from emfield.errors import InputError

from resonator import layout
from resonator import force_kernels
from resonator.diagnosis.timeseries import _kernels as ts_kernels
from resonator.diagnosis.common.parameters import ADEQUACY_RATIO, EFFECT_PARAMETER, PARAMETERS
from resonator.diagnosis.timeseries._features import discrepancies_of
from resonator.diagnosis.timeseries._fit import (
    DEFAULT_HOLDOUT_FRACTION,
    INTERPOLATIONS,
    MAX_NFEV_CANDIDATE,
    MIN_DIAGNOSIS_SAMPLES,
    MIN_HELDOUT_SAMPLES,
    CandidateResult,
    TimeSeriesDiagnosis,
    TimeSeriesFit,
    _baseline_starts,
    _check_effects,
    effect_label,
    _derivatives,
    _ee_cut_Hz,
    _inverse_fit,
    _filled_note,
    gap_spans,
    _position_note,
    _fit_staged,
    _linear_f0,
    _make_problem,
    _n_fit,
    _prepare,
    _Problem,
    _q_from_fit,
    _run_fit,
    _start_p,
    _start_q,
    _with_equation_error,
    problem_for,
)
from resonator.diagnosis.common.vocabulary import (
    EFFECT_NAMES,
    EFFECTS,
    FREE_MASS_DRIFT_WORDS,
    INADEQUATE_WORDS,
    NO_SPRING_WORDS,
    SEPARATE_DEFAULT,
    VISCOUS,
    separating_measurement,
)

# Selection: a richer model wins over a simpler one when its held-out mean squared error is lower
# by more than SIG_Z standard errors of the noise (see _improvement), by at least
# MIN_NOISE_FRACTION of the noise variance (an effect whose contribution is below the noise is no
# discovery), with held-out rms gain above MIN_GAIN and a lower BIC.
SIG_Z = 4.0
MIN_NOISE_FRACTION = 1.0
MIN_GAIN = 1.2
MIN_MSE_SHARE = 0.1            # without a measurable noise floor: the least share of the MSE an effect removes
MAX_CORRELATION_LAGS = 2000
N_GAIN_SEGMENTS = 4
# Cause sentence: a selected model whose held-out error is above this multiple of the model-free
# noise floor is called inadequate; a spring force k·A below this share of the rms drive force is
# "no restoring spring".
NO_SPRING_SHARE = 0.01
# Inverse-dynamics screen: an effect whose force term removes this share of the equation error's
# rms, at this |t| (white-residual t, so a high bar), is named by the screen (a hint in the message;
# the selection stays out of sample).
INVERSE_NAME_DROP = 0.05
INVERSE_NAME_T = 20.0


# ------------------------------------------------------------------------------------------------
# diagnosis
def _effective_samples(e: np.ndarray) -> float:
    """Independent samples in a residual record: n / (1 + 2 Σ ρ_k), ρ summed to its first zero."""
    n = e.shape[0]
    x = e - e.mean()
    var = float(x @ x)
    if var <= 0.0:
        return float(n)
    spec = np.fft.rfft(x, 2 * n)
    acf = np.fft.irfft(np.abs(spec) ** 2)[:min(n, MAX_CORRELATION_LAGS)] / var
    neg = np.flatnonzero(acf[1:] <= 0.0)
    tail = acf[1:1 + (int(neg[0]) if neg.size else acf.shape[0] - 1)]
    return float(n / max(1.0 + 2.0 * float(tail.sum()), 1.0))


def _improvement(e_a: np.ndarray, e_b: np.ndarray) -> tuple[float, float]:
    """Mean of e_a² − e_b² on the held-out part and its standard error under the noise.

    With Δ = e_a − e_b (the difference of the two simulations) and e_b ≈ noise, the mean is
    mean(Δ²) + 2·mean(Δ·e_b); its noise part has standard error 2·rms(Δ)·rms(e_b)/sqrt(n_eff),
    n_eff counting the correlation of the residual.
    """
    d = e_a ** 2 - e_b ** 2
    delta = e_a - e_b
    se = 2.0 * math.sqrt(float(np.mean(delta ** 2)) * float(np.mean(e_b ** 2)) /
                         _effective_samples(e_b))
    return float(d.mean()), se


def _beats(a: TimeSeriesFit, b: TimeSeriesFit, n_fit: int, noise2: float | None,
           min_gain: float = MIN_GAIN) -> bool:
    """Whether the richer fit b beats a on the held-out part beyond noise and parameters.

    ``noise2`` is the variance of the measurement noise, not of a fit's residual: on a long record
    the held-out test (SIG_Z standard errors, correlation counted) resolves an effect smaller than
    the remaining lack of fit, and demanding that it explain more than that misfit rejects a real
    second effect. ``min_gain`` applies to the first effect over the baseline (a second effect
    over a selected one needs only the test, the noise and the BIC)."""
    if b.status == "diverged" or b.heldout_rms_error_m is None or a.heldout_rms_error_m is None:
        return False
    mean, se = _improvement(a.residual_m[n_fit:], b.residual_m[n_fit:])
    gain = a.heldout_rms_error_m / max(b.heldout_rms_error_m, 1e-300)
    # no model-free noise (the motion fills the band up to Nyquist): a practical size instead, a
    # share of the simpler model's held-out mean squared error
    size = MIN_NOISE_FRACTION * noise2 if noise2 is not None else MIN_MSE_SHARE * a.heldout_rms_error_m ** 2
    return bool(mean > SIG_Z * se and mean > size and gain > min_gain and b.bic < a.bic)


def _same_quality(a: TimeSeriesFit, b: TimeSeriesFit, n_fit: int, noise2: float | None) -> bool:
    """Whether neither fit beats the other on the held-out part beyond the noise."""
    ea, eb = a.residual_m[n_fit:], b.residual_m[n_fit:]
    if np.mean(ea ** 2) < np.mean(eb ** 2):
        ea, eb = eb, ea  # eb: the better of the two, whose residual is closest to the noise
    mean, se = _improvement(ea, eb)
    size = MIN_NOISE_FRACTION * noise2 if noise2 is not None else MIN_MSE_SHARE * float(np.mean(ea ** 2))
    return bool(mean <= max(SIG_Z * se, size))


def _default_candidates(drive_kind: str, table) -> tuple[tuple[str, ...], ...]:
    singles = [e for e in EFFECTS if e != "coupling_variation"
               or (drive_kind == "current" and table is not None)]
    return tuple((e,) for e in singles) + tuple(combinations(singles, 2))


def diagnose_timeseries(time_s, drive, displacement_m, drive_kind: str = "force",
                        candidates: Sequence[Sequence[str]] | None = None, initial=None, *,
                        holdout_fraction: float = DEFAULT_HOLDOUT_FRACTION,
                        input_interpolation: str = "auto", substeps: int | None = None,
                        input_delay_s: float = 0.0, position: str = "relative") -> TimeSeriesDiagnosis:
    """Time-series diagnosis: linear baseline, candidate extensions, held-out selection and gain.

    Parameters
    ----------
    time_s, drive, displacement_m : array_like
        Uniform sample times (s), drive (N, A or m/s² per ``drive_kind``), displacement (m); at
        least MIN_DIAGNOSIS_SAMPLES samples.
    drive_kind : {'force', 'current', 'base_acceleration'}
        Physical meaning of ``drive``. With 'base_acceleration' the displacement is the magnet's
        position along the axis of the base acceleration, and the fitted coordinate is the one
        relative to the base: m·x'' + internal_force = −m·a_base.
    candidates : sequence of sequences of str or None
        Candidate effect sets; None: every single effect of :data:`EFFECTS` that applies
        ('coupling_variation' only for current drive with a table in ``initial``) and every pair.
    initial : resonator.model.Model or None
        Device model for starting values, the fixed mass (current / base acceleration) and the table.
    holdout_fraction : float
        Last fraction of the record held out for selection.
    input_interpolation : {'auto', 'band_limited', 'cubic', 'linear', 'zoh'}
        Input reconstruction; 'auto' picks the lowest held-out error of the baseline and of the best
        single candidate.
    substeps : int or None
        RK4 sub-steps per sample (None: automatic).
    input_delay_s : float
        Drive delay relative to the displacement samples, s.
    position : {'relative', 'absolute'}
        What the displacement of a 'base_acceleration' record holds: the position relative to the
        base, or in the room ('absolute': the base's displacement is integrated from its
        acceleration and subtracted; its start position and speed and the accelerometer's offset,
        a parabola in time, are fitted away from the fitted and the held-out part separately, and
        the force offset is held at 0; see docs/diagnosis.md section 6).

    Returns
    -------
    TimeSeriesDiagnosis
    """
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    t, dt, u, y, table, fixed_mass, filled = _prepare(time_s, drive, displacement_m, drive_kind,
                                                      initial, input_interpolation, substeps,
                                                      input_delay_s, allow_auto=True, position=position)
    if candidates is None:
        cand_sets = _default_candidates(drive_kind, table)
    else:
        cand_sets = []
        for c in candidates:
            eff = _check_effects(c, drive_kind, table)
            if not eff:
                raise InputError("candidates: an empty effect set is the baseline, not a candidate")
            if eff not in cand_sets:
                cand_sets.append(eff)
        cand_sets = tuple(cand_sets)
        if not cand_sets:
            raise InputError("candidates: expected at least one effect set")
    n = t.shape[0]
    if n < MIN_DIAGNOSIS_SAMPLES:
        raise InputError(f"time_s: the diagnosis needs at least {MIN_DIAGNOSIS_SAMPLES} samples (a fitted "
                         f"part and a held-out part), got {n}")
    n_fit = _n_fit(n, holdout_fraction)
    if n - n_fit < MIN_HELDOUT_SAMPLES:
        raise InputError(f"holdout_fraction={holdout_fraction}: leaves only {n - n_fit} held-out "
                         f"samples (need {MIN_HELDOUT_SAMPLES})")
    f0 = _linear_f0(dt, u, y, initial)
    delay = float(input_delay_s)

    def problem(interp):
        return _make_problem(dt, u, y, drive_kind, interp, f0, substeps, table, fixed_mass, delay, position, filled)

    # 1.-2. baseline and candidates with band-limited input reconstruction (or the one asked for)
    first = INTERPOLATIONS[0] if input_interpolation == "auto" else input_interpolation
    prob, p_lin, base_split, fits = _fit_all(problem(first), cand_sets, n_fit, initial)
    timings["fits_s"] = time.perf_counter() - t0
    scores: dict[str, tuple] = {}
    interp = first
    if input_interpolation == "auto":
        # The reconstruction is judged with the best-fitting structure (a wrong structure's error
        # hides it): refit that structure with every other reconstruction; switch, and refit all,
        # only when one beats band-limited on the held-out part beyond the noise.
        t_i = time.perf_counter()
        best_eff = min(fits, key=lambda e: fits[e].heldout_rms_error_m)
        ref = fits[best_eff]
        scores[first] = (ref.heldout_rms_error_m, None)
        noise2_ref = min([base_split.heldout_rms_error_m]
                         + [f.heldout_rms_error_m for f in fits.values()]) ** 2
        if prob.noise_floor_m is not None:
            # the model-free floor where it can be measured, as in the selection below
            noise2_ref = min(noise2_ref, prob.noise_floor_m ** 2)
        winner, winner_fit = first, ref
        for other in INTERPOLATIONS[1:]:
            pr = problem(other)
            q_r, n_pr = _q_from_fit(ref)
            f_o = _fit_staged(problem_for(pr, best_eff, n_fit), [q_r], n_pr, best_eff, n_fit,
                              MAX_NFEV_CANDIDATE)
            scores[other] = (f_o.heldout_rms_error_m, pr)
            if (f_o.heldout_rms_error_m < winner_fit.heldout_rms_error_m
                    and _beats(ref, f_o, n_fit, noise2_ref)):
                winner, winner_fit = other, f_o
        timings["interpolation_s"] = time.perf_counter() - t_i
        if winner != first:
            interp = winner
            prob, p_lin, base_split, fits = _fit_all(scores[winner][1], cand_sets, n_fit, initial)
    timings["per_candidate_s"] = timings["fits_s"] / max(len(fits) + 1, 1)

    screen = _inverse_screen(prob, base_split, cand_sets, n_fit)

    # 3. selection
    t3 = time.perf_counter()
    # noise level: the smallest in-sample rms error of all fits (the held-out errors also contain
    # the extrapolation error of the best model, which would make the threshold too strict)
    noise = float(min([base_split.rms_error_m] + [f.rms_error_m for f in fits.values()
                                                 if f.status != "diverged"]))
    # the selection's noise: the model-free floor of the record (spectrum above the motion's band)
    # where it can be measured, else the best in-sample fit (an upper bound of the noise)
    noise2 = prob.noise_floor_m ** 2 if prob.noise_floor_m is not None and prob.noise_floor_m < noise else None
    # the same noise in the features and the cause: the model-free floor where the selection uses it
    noise = math.sqrt(noise2) if noise2 is not None else noise
    results = []
    for eff, f in fits.items():
        sig = _beats(base_split, f, n_fit, noise2)
        results.append(CandidateResult(
            effects=eff, labels=f.labels, fit=f, heldout_rms_error_m=float(f.heldout_rms_error_m),
            gain=float(base_split.heldout_rms_error_m / max(f.heldout_rms_error_m, 1e-300)),
            delta_bic=float(f.bic - base_split.bic), significant=sig))
    sig_single = [r for r in results if len(r.effects) == 1 and r.significant]
    chosen: CandidateResult | None = None
    if sig_single:
        chosen = min(sig_single, key=lambda r: r.heldout_rms_error_m)
        pairs = [r for r in results if len(r.effects) == 2 and r.significant
                 and _beats(chosen.fit, r.fit, n_fit, noise2, 1.0)
                 and all(_beats(fits[(e,)], r.fit, n_fit, noise2, 1.0) for e in r.effects if (e,) in fits)]
        if pairs:
            chosen = min(pairs, key=lambda r: r.heldout_rms_error_m)
    else:
        # a pair can matter when no single effect does (two effects masking each other)
        sig_pairs = [r for r in results if len(r.effects) == 2 and r.significant]
        if sig_pairs:
            chosen = min(sig_pairs, key=lambda r: r.heldout_rms_error_m)
    ambiguous: list[tuple[str, ...]] = []
    separating = ""
    if chosen is not None:
        for r in results:
            if (r is not chosen and len(r.effects) == len(chosen.effects) and r.significant
                    and _same_quality(chosen.fit, r.fit, n_fit, noise2)):
                ambiguous.append(r.labels)
        if ambiguous:
            texts = {separating_measurement(a, b) for other in ambiguous for a in chosen.effects
                     for b in (lbl.split(":")[0] for lbl in other) if a != b} - {None}
            separating = "; ".join(sorted(texts)) if texts else SEPARATE_DEFAULT
    timings["selection_s"] = time.perf_counter() - t3

    # 4. final fits on the whole record, gain, features
    t2 = time.perf_counter()
    q_b, n_pb = _q_from_fit(base_split)
    baseline = _run_fit(prob, q_b, n_pb, (), n)
    baseline = _with_heldout(baseline, base_split.heldout_rms_error_m)
    selected_fit = None
    if chosen is not None:
        q_s, n_ps = _q_from_fit(chosen.fit)
        selected_fit = _with_heldout(_run_fit(problem_for(prob, chosen.effects, n_fit), q_s, n_ps,
                                              chosen.effects, n),
                                     chosen.fit.heldout_rms_error_m)
        gain = chosen.gain
        seg_gain = tuple(
            float(np.sqrt(np.mean(a ** 2)) / max(np.sqrt(np.mean(b ** 2)), 1e-300))
            for a, b in zip(np.array_split(base_split.residual_m[n_fit:], N_GAIN_SEGMENTS),
                            np.array_split(chosen.fit.residual_m[n_fit:], N_GAIN_SEGMENTS)))
        selected = selected_fit.labels
    else:
        gain, seg_gain, selected = 1.0, tuple(1.0 for _ in range(N_GAIN_SEGMENTS)), ()
    features = discrepancies_of(baseline, dt, u, y, noise, prob.noise_floor_m, _ee_cut_Hz(prob))
    timings["final_s"] = time.perf_counter() - t2
    timings["total_s"] = time.perf_counter() - t0
    cause = _cause_sentence(base_split, chosen, selected_fit, gain, noise, fixed_mass is not None)
    if selected_fit is not None:
        cause += _fit_notes(selected_fit, chosen.heldout_rms_error_m, prob)
    # candidates that do not fit the data often wander to the iteration limit: only the fits the
    # answer rests on decide the status
    key_fits = [baseline, base_split] + ([selected_fit, chosen.fit] if chosen is not None else [])
    bad = [f for f in key_fits if f.status in ("diverged", "max_iterations")]
    unclean = sum(f.status != "ok" for f in fits.values())
    status = "degraded" if bad else "ok"
    fc_prob = problem_for(prob, ("coulomb_friction",), n_fit)
    n_sub_fc, v_eps_fc = fc_prob.n_sub, fc_prob.friction_smoothing_m_per_s
    message = (f"{len(fits)} candidates fitted on {n_fit} samples, scored on {n - n_fit} held-out "
               f"samples with {interp} input interpolation and {prob.n_sub} RK4 sub-steps per sample"
               + (f" ({n_sub_fc} with Coulomb friction, v_ε = {v_eps_fc:.3g} m/s)" if n_sub_fc != prob.n_sub else "")
               + (f"; {unclean} candidate fit(s) ended with a warning status" if unclean else "")
               + ("; the baseline or the selected fit did not converge cleanly" if bad else "")
               + _screen_note(screen)
               + _filled_note(t, filled) + _position_note(drive_kind, position))
    gaps = gap_spans(t, filled)
    if gaps:
        warnings.warn(_filled_note(t, filled)[2:], UserWarning, stacklevel=2)
    return TimeSeriesDiagnosis(
        baseline=baseline, baseline_split=base_split, candidates=tuple(results),
        selected=tuple(selected), selected_fit=selected_fit, gain=float(gain),
        gain_per_segment=seg_gain, ambiguous_with=tuple(ambiguous),
        separating_measurement=separating, discrepancies=tuple(features), noise_rms_m=noise,
        input_interpolation=interp,
        interpolation_heldout_m={k: float(v[0]) for k, v in scores.items()},
        holdout_start_index=int(n_fit), cause=cause, timings_s=timings,
        status=status, message=message, equation_error=screen, gaps_s=gaps)


def _inverse_screen(prob: _Problem, base: TimeSeriesFit, cand_sets, n_fit: int) -> dict:
    """Equation error of the linear model and of each single candidate effect on the fitted part
    (where it can be differentiated): the effect's coefficient, its t-value and the share of the
    equation error's rms its force term removes."""
    if _derivatives(prob, n_fit) is None:
        return {}
    q, n_p = _q_from_fit(base)
    lin = _inverse_fit(prob, q, n_p, (), n_fit)
    singles = sorted({e for c in cand_sets for e in c if e != "coupling_variation"}, key=EFFECTS.index)
    out = {}
    for e in singles:
        fitted = _inverse_fit(prob, q, n_p, (e,), n_fit)
        if lin is None or fitted is None:
            continue
        r = fitted[0]
        t = r.t_value(e)
        drop = 1.0 - r.rms_residual / max(lin[0].rms_residual, 1e-300)
        coef = float(r.coef[r.names.index(e)])
        # dissipation cannot be negative: such a coefficient fits something else (a filter's lag)
        physical = e not in ("quadratic_damping", "coulomb_friction") or coef > 0.0
        out[e] = {"coefficient": coef, "t_value": float(t), "residual_drop": float(drop),
                  "named": bool(physical and drop > INVERSE_NAME_DROP and abs(t) > INVERSE_NAME_T)}
    return out


def _screen_note(screen: dict) -> str:
    named = [(e, v) for e, v in screen.items() if v["named"]]
    if not named:
        return "; the inverse dynamics (equation error) names no effect" if screen else ""
    return "; the inverse dynamics (equation error) names " + ", ".join(
        f"{EFFECT_NAMES[effect_label(e, {'cubic_stiffness_N_per_m3': v['coefficient']})]}"
        f" (its term removes {100.0 * v['residual_drop']:.3g} % of the equation error, t = {v['t_value']:.3g})"
        for e, v in named)


def _fit_all(prob: _Problem, cand_sets, n_fit: int, initial):
    """Linear baseline and every candidate fitted on the first n_fit samples of one problem."""
    p_lin = _start_p(prob, initial)
    q0, n_p = _start_q(prob, None, (), p_lin, initial)
    base_split = _fit_staged(prob, _baseline_starts(prob, q0, n_p, n_fit), n_p, (), n_fit)
    fits: dict[tuple[str, ...], TimeSeriesFit] = {}
    for eff in sorted(cand_sets, key=len):
        pe = problem_for(prob, eff, n_fit)
        q, n_p = _start_q(pe, base_split, eff, p_lin, initial)
        starts = [q]
        if len(eff) > 1:
            # a pair also starts from its better single (same optimum when the pair is real)
            singles = [fits[(e,)] for e in eff if (e,) in fits]
            if singles:
                starts.append(_merge_start(q, n_p, min(singles, key=lambda f: f.rms_error_m)))
        starts = _with_equation_error(pe, q, n_p, eff, n_fit, starts)
        fits[eff] = _fit_staged(pe, starts, n_p, eff, n_fit, MAX_NFEV_CANDIDATE)
    return prob, p_lin, base_split, fits


def _merge_start(q: np.ndarray, n_p: int, fit: TimeSeriesFit) -> np.ndarray:
    """Copy the fitted values of a single-effect fit into the start of a pair (same layout head)."""
    q2 = q.copy()
    p = fit.p
    for idx in (layout.P_MASS, layout.P_DAMP, layout.P_K, layout.P_KNL, layout.P_K2, layout.P_C2, layout.P_FC, layout.P_KEM0):
        q2[idx] = p[idx]
    if p[layout.P_FC] != 0.0:
        q2[layout.P_VSMOOTH] = p[layout.P_VSMOOTH]
    if p[layout.P_COUPLING] == layout.COUPLING_TABLE and q2[layout.P_COUPLING] == layout.COUPLING_TABLE:
        q2[layout.P_ZREST] = p[layout.P_ZREST]
        q2[layout.P_TAB:n_p] = p[layout.P_TAB:]
    q2[n_p + ts_kernels.X_F0] = fit.force_offset_N
    q2[n_p + ts_kernels.X_Z0], q2[n_p + ts_kernels.X_V0] = fit.initial_state
    return q2


def _with_heldout(fit: TimeSeriesFit, held: float | None) -> TimeSeriesFit:
    return replace(fit, heldout_rms_error_m=held)


def _fmt_param(fit: TimeSeriesFit, name: str) -> str:
    v = fit.params.get(name, 0.0)
    s = fit.uncertainty.get(name, 0.0)
    return f"{v:.4g} ± {s:.2g}"


_EFFECT_PARAM = {e: (PARAMETERS[n].symbol, n, PARAMETERS[n].unit) for e, n in EFFECT_PARAMETER.items()
                 if e != "drive_exponent"}


def _fit_notes(fit: TimeSeriesFit, heldout_m: float, prob: _Problem) -> str:
    """What the cause must add about the selected fit: no spring, its adequacy, the look-alike."""
    notes = []
    g = abs(float(force_kernels.gain(0.0, fit.p)))
    f_rms = g * float(np.std(prob.u))
    k = fit.params["stiffness_N_per_m"]
    free = f_rms > 0.0 and abs(k) * prob.amp_m < NO_SPRING_SHARE * f_rms
    if free:
        notes.append(NO_SPRING_WORDS.format(k=_fmt_param(fit, "stiffness_N_per_m"),
                                            share=100.0 * abs(k) * prob.amp_m / f_rms))
    if prob.noise_floor_m is not None and heldout_m > ADEQUACY_RATIO * prob.noise_floor_m:
        notes.append(INADEQUATE_WORDS.format(ratio=heldout_m / prob.noise_floor_m, noise=prob.noise_floor_m)
                     + (f"; {FREE_MASS_DRIFT_WORDS}" if free and "coulomb_friction" in fit.effects else ""))
    if "coulomb_friction" in fit.effects:
        notes.append(f"told apart from viscous damping by {separating_measurement(VISCOUS, 'coulomb_friction')}")
    return "".join(f"; {n}" for n in notes)


_RATIO_PARAM = {"cubic_stiffness": ("k_nl/k", "cubic_over_linear_stiffness_per_m2", "1/m²"),
                "quadratic_stiffness": ("k2/k", "quadratic_over_linear_stiffness_per_m", "1/m")}


def _cause_sentence(base: TimeSeriesFit, chosen, final, gain: float, noise: float,
                    mass_known: bool = True) -> str:
    if chosen is None:
        held = base.heldout_rms_error_m
        if held <= 2.0 * noise:
            return (f"no extension earns its parameters: the linear model's held-out error "
                    f"{held:.3g} m is at the noise level ({noise:.3g} m)")
        return (f"no candidate extension earns its parameters, although the linear model's held-out "
                f"error {held:.3g} m is {held / noise:.3g} times the noise level ({noise:.3g} m): the "
                f"discrepancy is outside the candidate set")
    parts = []
    # current and base-acceleration records without a device model hold an arbitrary mass, and
    # every force scales with it: quote the ratio to k as well, which the record does identify
    held = final.drive_kind != "force" and not mass_known
    for e, lbl in zip(final.effects, final.labels):
        sym, name, unit = _EFFECT_PARAM[e]
        ratio = _RATIO_PARAM.get(e) if held else None
        extra = f", {ratio[0]} = {_fmt_param(final, ratio[1])} {ratio[2]}" if ratio else ""
        parts.append(f"{EFFECT_NAMES[lbl]} ({sym} = {_fmt_param(final, name)} {unit}{extra})")
    return (f"{' and '.join(parts)}: the held-out simulation error falls from "
            f"{base.heldout_rms_error_m:.3g} m (linear) to {chosen.heldout_rms_error_m:.3g} m, a gain "
            f"of {gain:.3g}x"
            + (f"; the mass is not in a {final.drive_kind.replace('_', '-')}-driven record: it is held at "
               f"{final.params['mass_kg']:.4g} kg, the forces scale with it and the ratios to k do not" if held else ""))
