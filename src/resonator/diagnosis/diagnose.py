"""Validated API: diagnosis from measured data (rules: docs/diagnosis.md).

Shows what the paper's linear model gets wrong on a measured data set, names the cause among the
effects the resonator model knows, fits the extension and measures the out-of-sample gain:

1. **Baseline**: the linear model (constant coupling) fitted to all the data (natural frequency,
   damping, force gain; the mass too when a static curve fixes the stiffness scale), robust
   weighted least squares with Gauss-Newton uncertainties.
2. **Discrepancies** of the baseline, each with its size against the noise and a sentence
   (:mod:`resonator.diagnosis.sweeps._features`): backbone, peak-vs-drive linearity, up/down hysteresis and
   jumps, DC offset, ring-down envelope shape, static asymmetry and curvature; time-series
   harmonics/offset come from :func:`resonator.diagnosis.timeseries.diagnose_timeseries`.
3. **Candidates**: every effect of :data:`EFFECTS` and every pair, each fitted with the
   branch-following harmonic balance :func:`resonator.hb.sweep_packed` (jumps modelled, not averaged)
   from describing-function start values (:mod:`resonator.diagnosis.sweeps._describing`: no branches,
   the fold balance at each drop-off jump, the backbone as start), the free-decay and static forms
   of the same parameter array for ring-down and static data.
4. **Selection out of sample**: leave-one-drive-level-out (leave-one-sweep-out, or interleaved
   folds, when there are fewer than three levels) plus BIC. A set is kept over its parent (one
   effect less) when both its full-data χ² drop beats the BIC penalty by ``IC_MARGIN`` and its
   held-out χ² drop exceeds ``HELDOUT_MARGIN``, in units of the data's model-free noise raised to
   the best candidate's lack of fit where no candidate reaches it; the smallest such set wins.
   Every candidate is screened with held-out predictions from one Gauss-Newton step; the winner,
   its parents and the baseline are then refitted without each group (reweighted Gauss-Newton
   iterations with the full-data Jacobian, :func:`resonator.diagnosis.sweeps._fit.refit_heldout`) and
   must survive. The
   selected model's held-out residual is compared with the data's own noise and called
   inadequate, with the discrepancy it leaves, above ``ADEQUACY_RATIO``.
5. **Gain**: held-out rms error of the baseline over the selected model's, overall and per level.

:func:`diagnose` returns a :class:`Diagnosis`; :meth:`Diagnosis.to_dict` is the ``--json`` document and
:meth:`Diagnosis.to_json` its text.
"""

from __future__ import annotations

import dataclasses
import itertools
import logging
import math
import multiprocessing
import os
import time
import warnings
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import numpy as np
from scipy.stats import chi2 as _chi2_dist

from emfield.device import require_device
from emfield.errors import InputError, check_type
from resonator.results import json_text, plain
from resonator.diagnosis.sweeps import _features as sweep_features
from resonator import layout
from resonator.diagnosis.sweeps._fit import (HELDOUT_CAP, ROBUST_SCALE, Fit, Problem, covariance, evaluate, fit,
                                      jump_robust_jacobian, normalized, one_step_heldout, refit_heldout, robust_score)
from resonator.diagnosis.sweeps._model import (BRANCH_LOW_FACTOR, BRANCH_VERTICES, RingDownBlock, Scales, Space, StaticBlock,
                                        SweepBlock)
from emfield.units import format_number, format_sigma
from resonator.diagnosis.common.parameters import (ADEQUACY_RATIO, EFFECT_PARAMETER, PARAMETERS, gain_per_mass_unit,
                                                in_sensor_units, per_mass, unit_of)
from resonator.diagnosis.common.vocabulary import DRIVE_EFFECTS, EFFECT_WORDS, EFFECTS, LABELS, separating_measurement
from resonator.diagnosis.measured import MeasuredSet
from resonator.diagnosis.sweeps import _describing as describing
from resonator.diagnosis.sweeps import _branch_kernels as branch_kernels
from resonator.diagnosis.sweeps._extrema import ringdown_extrema
from resonator.diagnosis.common._noise import branch_rel_noise, decay_extremum_sd, resolution_sd, third_difference_sd

__all__ = ["Diagnosis", "Candidate", "ResponseBranches", "DECISIONS", "diagnose", "EFFECTS", "LABELS", "SCHEMA_VERSION"]

log = logging.getLogger(__name__)

SCHEMA_VERSION = 1
# Selection thresholds, in χ² (noise) units.
IC_MARGIN = 10.0          # full-data χ² drop must exceed ln(n)·Δk + IC_MARGIN (BIC, "very strong")
HELDOUT_MARGIN = 10.0     # held-out χ² drop of a kept set over its parent
# Without a device file the mass is not identifiable from sweeps alone (only k/m, R/m, g/m are):
# it is fixed at this nominal value (the paper's used mass) and k, R, gain scale with it.
NOMINAL_MASS_KG = 6.78e-6
INITIAL_REL_NOISE = 0.02
RESONANCE_BAND_FACTOR = 1.5     # f0 beyond the measured band by more than this: nothing is identifiable
FLAT_SPREAD_NOISES = 3.0        # rms spread of log A within every sweep below this many noises: a flat response
# Smallest noise level the re-estimate may return (relative for amp/off/rd, rad, N).
NOISE_FLOOR = {"amp": 1e-5, "off": 1e-6, "rd": 1e-5, "ph": 1e-6, "st": 1e-12}
MIN_LEVELS_FOR_LOLO = 3
INTERLEAVED_FOLDS = 5
RINGDOWN_MIN_EXTREMA = 6
# a free decay rings within this factor of the sweeps' resonance (a hardening spring shifts it less)
RINGDOWN_FREQUENCY_FACTOR = 2.0
# damping multiples of the start (the level-0 estimate can be far off when every level is non-linear)
DF_DAMPING_STARTS = (0.3, 1.0, 3.0)
# start-fit screen: a single effect is refined when its score is within this of the best single's
SCREEN_FACTOR = 1.5
# multiples of the backbone's k_nl/k tried as cubic starts (the best for the branch-following model wins)
CUBIC_START_FACTORS = (1.0, 0.6, 1.6)
# friction smoothing speed over the peak speed of the data: sign-like at the peak, yet smooth enough
# for a 3-harmonic balance to converge in a few Newton steps
FRICTION_SMOOTHING = 0.05
SCREEN_MARGIN = 50.0
DF_MAX_POINTS = 600            # describing-function start fits use at most this many points
# fewer start-fit points than this: a start fit costs about what forking the workers does, and the
# start fits run in this process
DF_POOL_MIN_POINTS = 400
MAX_WORKERS = 2                # the candidate fits are few and heavy; more processes only add start-up
# two candidates whose held-out rms errors differ by more than this factor are told apart by the data
TIE_RMS_FACTOR = 1.5
# a fitted backbone shift below this (relative stiffness change at the largest peak) does not bend:
# rounding of a model without a stiffness non-linearity, never a contradiction
BACKBONE_SHIFT_NONE = 1e-9
# why a candidate was or was not selected (Candidate.decision["code"])
DECISIONS = ("selected", "ambiguous_with_selected", "contradicts_backbone", "below_bic_penalty",
             "below_heldout_margin", "not_better_than_parent", "outranked",
             "offered")   # fitted after the selection for a level finding (the drive law), not selected
_HELDOUT_METHOD = {False: "one Gauss-Newton step", True: "refit without each group (iterated Gauss-Newton)"}


@dataclass(frozen=True)
class Candidate:
    """One fitted effect set with its full-data and held-out scores.

    Parameters
    ----------
    effects : tuple of str
        Effect names (``()`` = the baseline).
    labels : tuple of str
        Vocabulary labels (the cubic sign from the fitted k_nl).
    params : dict
        ``{name: {"value", "uncertainty", "unit"}}`` in SI units.
    chi2 : float
        Robust χ² of the full-data fit, noise units.
    bic : float
        χ² + (number of parameters)·ln(n).
    heldout_chi2 : float
        Robust χ² of the held-out sweep predictions.
    heldout_rms_error_m : float
        RMS of the held-out amplitude errors, m.
    heldout_rms_per_level_m : tuple of float
        The same per drive level (ascending drive), m.
    rms_error_m : float
        RMS amplitude error of the full-data fit, m.
    n_params : int
        Fitted parameters (nuisances of ring-downs included).
    backbone_shift : float
        Relative first-harmonic stiffness change P(A)/(k·A) − 1 of the fit at the largest measured
        peak amplitude (> 0 hardening, < 0 softening).
    decision : dict
        Why the candidate was or was not selected: ``code`` (see :data:`DECISIONS`) with the numbers
        the rule compared.
    """

    effects: tuple[str, ...]
    labels: tuple[str, ...]
    params: dict
    chi2: float
    bic: float
    heldout_chi2: float
    heldout_rms_error_m: float
    heldout_rms_per_level_m: tuple[float, ...]
    rms_error_m: float
    n_params: int
    heldout_exact: bool = False
    backbone_shift: float = 0.0          # first-harmonic (P/(kA) − 1) of the fit at the largest measured peak
    decision: dict = field(default_factory=dict)
    fit: Any = field(repr=False, compare=False, default=None)
    heldout_predictions: Any = field(repr=False, compare=False, default=None)
    heldout_rho: Any = field(repr=False, compare=False, default=None)   # capped ρ of every held-out row


@dataclass(frozen=True)
class ResponseBranches:
    """A fitted model's first-harmonic response curve at one drive level (:meth:`Diagnosis.branches`),
    ordered along the curve: low flank up to the top, then the high flank down."""

    level: str
    drive: float                     # declared drive level
    frequency_Hz: np.ndarray
    amplitude_m: np.ndarray          # in the declared response unit when one is declared
    offset_m: np.ndarray
    stable: np.ndarray               # bool: a steady state a slow sweep can sit on


@dataclass(frozen=True)
class Diagnosis:
    """Result of :func:`diagnose` (see the module docstring); ``to_dict()`` / ``to_json()`` are the CLI output."""

    data: tuple[dict, ...]
    baseline: Candidate
    discrepancies: tuple[dict, ...]
    candidates: tuple[Candidate, ...]
    selected: tuple[str, ...]
    selected_candidate: Candidate
    gain: float
    gain_per_level: tuple[float, ...]
    levels: tuple[str, ...]
    ambiguous_with: tuple[str, ...]
    separating_measurement: str
    cause: str
    noise: dict
    warnings: tuple[str, ...]
    timings_s: dict
    status: str
    message: str
    timeseries: tuple[dict, ...] = ()
    backbone: dict | None = None          # the model-free backbone feature (``direction``, ``sigma``)
    level_findings: tuple[dict, ...] = ()  # the selected model fitted per level, compared across levels
    sweep_score: str = "branches"          # 'branches' (stable response branches), 'path' (k_em(z) drive), 'none'
    plot_data: Any = field(repr=False, compare=False, default=None)

    def branches(self, level: int, model: str = "selected") -> "ResponseBranches":
        """The first-harmonic response curve of the fitted ``model`` ('selected' or 'baseline') at
        drive level ``level`` (index into :attr:`levels`): the steady states the sweeps were scored
        on, with their stability."""
        setup, s = self._model(level, model)
        b = next(b for b in setup.prob.sweeps if b.level == level)
        theta = s.fit.theta[:len(s.space.names)]
        p = s.space.pack(theta)
        force = float(p[layout.P_KEM0] * s.space.drive(theta, b.drive_peak))
        n = 2 * BRANCH_VERTICES + 1
        lw, la, z0, ph = (np.zeros(n) for _ in range(4))
        ok, stable = np.zeros(n, np.bool_), np.zeros(n, np.bool_)
        a_lo = BRANCH_LOW_FACTOR * min(float(np.min(x.amplitude_m)) for x in setup.prob.sweeps if x.level == level)
        count = branch_kernels.response_curve(p, force, a_lo, BRANCH_VERTICES, lw, la, z0, ph, ok, stable)
        keep = ok[:count]
        return ResponseBranches(self.levels[level], float(b.drive_peak), np.exp(lw[:count][keep]) / (2 * math.pi),
                                np.exp(la[:count][keep]), z0[:count][keep], stable[:count][keep].copy())

    def predict(self, level: int, frequency_Hz, direction: str = "up", model: str = "selected") -> np.ndarray:
        """Amplitude (m, or the declared sensor unit) of the fitted ``model`` along a slow sweep of
        ``frequency_Hz`` in ``direction`` at drive level ``level``, by branch-following harmonic
        balance (the path a sweep follows, jumps included)."""
        from resonator.hb import sweep_packed

        setup, s = self._model(level, model)
        b = next(b for b in setup.prob.sweeps if b.level == level)
        theta = s.fit.theta[:len(s.space.names)]
        f = np.asarray(frequency_Hz, dtype=float)
        r = sweep_packed(s.space.pack(theta), float(s.space.drive(theta, b.drive_peak)), f, direction, harmonics=5)
        return r.amplitude_m

    def _model(self, level: int, model: str):
        if self.plot_data is None:
            raise ValueError("predict: this diagnosis holds no fitted sweep model (a time-series-only diagnosis)")
        if model not in ("selected", "baseline"):
            raise ValueError(f"predict: model must be 'selected' or 'baseline', not {model!r}")
        if not isinstance(level, (int, np.integer)) or not 0 <= level < len(self.levels):
            raise ValueError(f"predict: level must be an index 0..{len(self.levels) - 1} of Diagnosis.levels, not {level!r}")
        return self.plot_data["setup"], self.plot_data[model]

    @property
    def success(self) -> bool:
        """True when every candidate's fit converged (status "ok"), as scipy's OdeResult.success."""
        return self.status == "ok"

    @property
    def response_unit(self) -> str:
        """The declared sensor unit of the amplitudes (``# response_unit = strain``), else "m"."""
        return next(((f.get("units") or {}).get("response_unit") for f in self.data
                     if (f.get("units") or {}).get("response_unit")), "m")

    def plot(self, path=None):
        """The measured sweeps against the linear model and the selected extension, one panel per level.

        Returns the matplotlib Figure; it is written to ``path`` (.png, .svg or .pdf) only when one is given.
        """
        from resonator.diagnosis.figures import diagnosis_levels_figure
        from resonator.plotting import figure_to

        if self.plot_data is None or not self.plot_data["setup"].prob.sweeps:
            raise ValueError("plot: this diagnosis holds no fitted sweep model (a time-series-only diagnosis)")
        return figure_to(diagnosis_levels_figure(self), path)

    def __repr__(self) -> str:
        from resonator.results import result_repr

        return result_repr(self, selected="+".join(self.selected) or "linear", error_ratio=float(self.gain),
                           candidates=len(self.candidates), levels=len(self.levels))

    def summary(self) -> str:
        """A fit report in the spirit of lmfit's ``fit_report()``: the selection, the selected model's
        parameters ± 1σ with their units, their correlations (|ρ| >= CORRELATION_SHOWN) and the candidates."""
        def num(v):
            return format_number(v, 4) if math.isfinite(v) else "n/a"

        lines = ["[[Diagnosis]]", f"    status        = {self.status} ({self.message})",
                 f"    selected      = {' + '.join(self.selected) or 'nothing (the linear model)'}",
                 f"    error ratio   = {format_number(self.gain)} (held-out rms error of the linear model / the selected)"]
        lines += [f"    data          = {f['path']} ({f['kind']}, {f['rows']} rows"
                  + (", " + ", ".join(f"{k} {v}" for k, v in f["units"].items()) if f.get("units") else "") + ")"
                  for f in self.data]
        lines.append("[[Parameters]] (selected model)")
        params = self.selected_candidate.params
        width = max([len(k) for k in params] or [0])
        for k, v in params.items():
            unc = v.get("uncertainty")
            extra = (" (fixed)" if v.get("fixed") else
                     f" +/- {format_sigma(unc)}" + (f" ({100 * unc / abs(v['value']):.2g} %)" if v["value"] else "")
                     if unc is not None and math.isfinite(unc) and unc > 0 else "")
            unit = "" if v.get("unit") in (None, "", "1") else " " + v["unit"]
            lines.append(f"    {k:<{width}} = {num(v['value'])}{unit}{extra}")
        pairs = sorted({tuple(sorted((k, o))): r for k, v in params.items()
                        for o, r in v.get("correlation", {}).items()}.items(), key=lambda x: -abs(x[1]))
        if pairs:
            lines.append(f"[[Correlations]] (unreported correlations are < {CORRELATION_SHOWN:g})")
            lines += [f"    C({a}, {b}) = {r:+.3f}" for (a, b), r in pairs]
        lines.append("[[Candidates]] (held-out error ratio, decision)")
        for c in self.candidates:
            ratio = (self.baseline.heldout_rms_error_m / c.heldout_rms_error_m if c.heldout_rms_error_m > 0 else 1.0)
            mark = " *" if tuple(c.labels) == tuple(self.selected) else ""
            lines.append(f"    {' + '.join(c.labels):<40} {format_number(ratio):>8}  "
                         f"{(c.decision or {}).get('code', '')}{mark}")
        return "\n".join(lines)

    def to_json(self, indent: int | None = 2) -> str:
        """:meth:`to_dict` as JSON text (the ``fwnav diagnose --json`` document)."""
        return json_text(self.to_dict(), indent)

    def to_dict(self) -> dict:
        """The JSON-ready document (``schema_version`` 1): plain values, non-finite numbers as None."""
        return plain(self._document())

    def _document(self) -> dict:
        def cand(c: Candidate) -> dict:
            gain = self.baseline.heldout_rms_error_m / c.heldout_rms_error_m if c.heldout_rms_error_m > 0 else 1.0
            return {"effects": list(c.effects), "labels": list(c.labels), "params": c.params,
                    "decision": c.decision, "backbone_shift": c.backbone_shift,
                    "heldout_rms_error_m": c.heldout_rms_error_m, "gain": gain,
                    "rms_error_m": c.rms_error_m, "chi2": c.chi2, "bic": c.bic,
                    "heldout_chi2": c.heldout_chi2, "n_params": c.n_params,
                    "heldout_method": _HELDOUT_METHOD[c.heldout_exact],
                    "heldout_rms_per_level_m": list(c.heldout_rms_per_level_m)}

        return {
            "schema_version": SCHEMA_VERSION,
            "data": list(self.data),
            "baseline": {"params": self.baseline.params, "rms_error_m": self.baseline.rms_error_m,
                         "heldout_rms_error_m": self.baseline.heldout_rms_error_m,
                         "heldout_rms_per_level_m": list(self.baseline.heldout_rms_per_level_m),
                         "heldout_method": _HELDOUT_METHOD[self.baseline.heldout_exact]},
            "discrepancies": [{k: d.get(k) for k in ("feature", "value", "unit", "significant", "text", "sigma")}
                              for d in self.discrepancies],
            "candidates": [cand(c) for c in self.candidates],
            "selected": list(self.selected),
            "selected_params": self.selected_candidate.params,
            "gain": self.gain,
            "gain_per_level": [{"level": lv, "gain": g} for lv, g in zip(self.levels, self.gain_per_level)],
            "ambiguous_with": list(self.ambiguous_with),
            "separating_measurement": self.separating_measurement,
            "backbone": self.backbone,
            "level_findings": list(self.level_findings),
            "sweep_score": self.sweep_score,
            "cause": self.cause,
            "noise": self.noise,
            "warnings": list(self.warnings),
            "timeseries": list(self.timeseries),
            "timings_s": self.timings_s,
            "status": self.status,
            "message": self.message,
        }


# ---------------------------------------------------------------------------------------------
# data preparation


def _rough_rel_noise(values: list[np.ndarray]) -> float:
    """Relative noise of smooth positive curves from third differences of log values (median, robust)."""
    sd = third_difference_sd([np.log(a[a > 0]) for a in values])
    return INITIAL_REL_NOISE if sd is None else max(sd, 1e-4)


def _ringdown_noise(ringdowns: list[RingDownBlock]) -> float:
    """σ of the ring-down extrema relative to each decay's first, for the envelope's curvature test:
    the sensor's noise is the same in metres at every extremum (common._noise.decay_extremum_sd), so
    the sinking tail is the least sure part of the envelope."""
    if not ringdowns:
        return INITIAL_REL_NOISE
    rel = [(np.abs(r.extrema_m) / abs(r.extrema_m[0]), np.arange(r.extrema_m.size) if r.index is None else r.index)
           for r in ringdowns]
    sd = decay_extremum_sd(rel)
    return INITIAL_REL_NOISE if sd is None else max(sd, NOISE_FLOOR["rd"])


def _ringdown_notes(path: str, ex) -> list[str]:
    """The warnings a ring-down's extrema carry: flat tops left out, gaps in time bridged."""
    notes = []
    if ex.clipped_half_cycles:
        levels = " and ".join(f"{v * 1e6:.4g} µm" for v in ex.clip_levels_m)
        notes.append(f"{path}: the ring-down is clipped at {levels} (flat tops: runs of samples at the extreme "
                     f"value); its {ex.clipped_half_cycles} clipped half cycle(s) are left out of the fit")
    if ex.gaps_s:
        spans = ", ".join(f"{a:.6g} .. {b:.6g} s" for a, b in ex.gaps_s[:4]) + (
            f" and {len(ex.gaps_s) - 4} more" if len(ex.gaps_s) > 4 else "")
        notes.append(f"{path}: the ring-down has {len(ex.gaps_s)} gap(s) in time without samples ({spans}); the "
                     f"half cycles in them are counted and the decay is fitted across them")
    return notes


def _check_ringdown_frequency(ringdowns: list[RingDownBlock], f0_Hz: float, device) -> None:
    """A ring-down must ring near the resonance of the sweeps (and of the device, when given): a
    factor RINGDOWN_FREQUENCY_FACTOR apart is another unit of time_s or another device."""
    mech = getattr(device, "mechanics", None) if device is not None else None
    for r in ringdowns:
        k = np.arange(r.t_s.size) if r.index is None else r.index
        half = float(np.polyfit(k, r.t_s, 1)[0]) if r.t_s.size > 1 else 0.0
        if not half > 0:
            continue
        f_rd = 1.0 / (2.0 * half)
        refs = [("sweeps", f0_Hz)]
        if mech is not None:
            refs.append(("the device", math.sqrt(mech.stiffness_N_per_m / mech.mass_kg) / (2.0 * math.pi)))
        for what, f_ref in refs:
            ratio = f_ref / f_rd
            if 1.0 / RINGDOWN_FREQUENCY_FACTOR <= ratio <= RINGDOWN_FREQUENCY_FACTOR:
                continue
            slip = next((name for name, scale in (("milliseconds", 1e3), ("microseconds", 1e6))
                         if abs(math.log(ratio / scale)) < math.log(RINGDOWN_FREQUENCY_FACTOR)), None)
            head = f"time_s looks like {slip}" if slip else "the ring-down and the " + what.replace("the ", "") + " disagree"
            raise InputError(f"{r.label}: {head}: ring-down at {f_rd:.4g} Hz, {what} at {f_ref:.4g} Hz "
                             f"({ratio:.3g} times apart; a free decay rings within a factor "
                             f"{RINGDOWN_FREQUENCY_FACTOR:g} of the resonance)"
                             + (f"; give time_s in seconds" if slip else ""))


def _noise_estimates(sweeps) -> dict:
    """Relative amplitude noise of the sweeps, model-free (the smallest is used): local smoothness
    (third differences of log A), the up/down agreement where both sweeps of a level are far from
    any jump (drift between sweeps is noise to any steady-state model), and the scatter of repeated
    frequencies within a sweep."""
    # third differences within one branch only: never across a jump or a removed point
    sd = branch_rel_noise([s.amplitude_m for s in sweeps], [s.valid for s in sweeps])
    out = {"third_difference": INITIAL_REL_NOISE if sd is None else max(sd, 1e-4)}
    for name, v in (("up_down_agreement", _updown_rel_noise(sweeps)), ("repeated_points", _repeat_rel_noise(sweeps))):
        if v is not None:
            out[name] = v
    return out


def _updown_rel_noise(sweeps) -> float | None:
    """σ of log A from up and down sweeps of one level at shared frequencies where they agree to
    within a factor 1.5 (hysteresis excluded): half the robust spread of their log ratio, √2 apart."""
    d = []
    by_level: dict[float, dict[str, Any]] = {}
    for s in sweeps:
        by_level.setdefault(s.drive, {})[s.direction] = s
    for pair in by_level.values():
        if "up" not in pair or "down" not in pair:
            continue
        u, w = pair["up"], pair["down"]
        fu, au = u.frequency_Hz[u.valid], u.amplitude_m[u.valid]
        fd, ad = w.frequency_Hz[w.valid], w.amplitude_m[w.valid]
        common, iu, idn = np.intersect1d(np.round(fu, 9), np.round(fd, 9), return_indices=True)
        if common.size < 8:
            continue
        r = np.log(au[iu] / ad[idn])
        d.append(r[np.abs(r) < math.log(1.5)])
    if not d or sum(x.size for x in d) < 8:
        return None
    dd = np.concatenate(d)
    return float(max(1.4826 * np.median(np.abs(dd - np.median(dd))) / math.sqrt(2.0), 1e-5))


def _repeat_rel_noise(sweeps) -> float | None:
    """σ of log A from frequencies measured more than once within one sweep."""
    d = []
    for s in sweeps:
        f, a = s.frequency_Hz[s.valid], s.amplitude_m[s.valid]
        _, inv, cnt = np.unique(np.round(f, 9), return_inverse=True, return_counts=True)
        rep = cnt[inv] > 1
        if np.count_nonzero(rep) < 2:
            continue
        la = np.log(a[rep])
        mean = np.bincount(inv[rep], la) / np.maximum(np.bincount(inv[rep]), 1)
        d.append((la - mean[inv[rep]]) * np.sqrt(cnt[inv[rep]] / np.maximum(cnt[inv[rep]] - 1, 1)))
    if not d or sum(x.size for x in d) < 6:
        return None
    dd = np.concatenate(d)
    return float(max(1.4826 * np.median(np.abs(dd)), 1e-5))


def _rough_abs_noise(values: list[np.ndarray]) -> float:
    sd = third_difference_sd(values)
    return 1.0 if sd is None else max(sd, 1e-300)


def _drive_label(col: str, value: float, unit: str | None = None) -> str:
    if unit is not None:
        return f"{value:.4g} {unit}"
    if col.startswith("current"):
        return f"{value * 1e3:.4g} mA {'rms' if col.endswith('rms_A') else 'peak'}"
    if col.startswith("force"):
        return f"{value * 1e3:.4g} mN"
    return f"{value:.4g} m/s²"


@dataclass
class _Setup:
    prob: Problem
    scales: Scales
    template: np.ndarray
    fit_mass: bool
    table: tuple | None
    level_labels: list[str]
    level_drives: list[float]
    effects: tuple[str, ...]
    gain_sign: float
    data_noise: dict = field(default_factory=dict)
    noise_estimates: dict = field(default_factory=dict)
    points: Any = None
    rest_start: float = 0.0
    response_unit: str = "m"          # declared sensor unit of the amplitudes (texts print µ of it)
    backbone: dict | None = None      # the model-free backbone (sweep_features.model_free_backbone)
    ringdown_notes: tuple[str, ...] = ()   # clipped half cycles left out, gaps in time bridged


def _setup(data: MeasuredSet, device, table) -> _Setup:
    sweeps = data.sweeps
    if not sweeps:
        raise InputError("diagnose: the frequency-sweep diagnosis needs at least one frequency sweep file "
                         "(ring-down and static curves complement sweeps; time series alone go to the "
                         "time-series diagnosis)")
    col = sweeps[0].drive_column
    for s in sweeps:
        if not s.drive > 0:
            raise InputError(f"{s.path}: line {int(s.lines[0])}: the {s.direction} sweep has a drive of {s.drive:g} "
                             f"({col}); a forced response needs a drive > 0")
    levels = data.levels()
    level_labels = []
    level_drives = []
    for lv in levels:
        s = next(s for s in sweeps if data.level_index(s) == levels.index(lv))
        level_labels.append(_drive_label(col, s.drive, data.units.get("drive_unit")))
        level_drives.append(lv)
    # held-out groups
    if len(levels) >= MIN_LEVELS_FOR_LOLO:
        group = {id(s): data.level_index(s) for s in sweeps}
    elif len(sweeps) >= 2:
        group = {id(s): i for i, s in enumerate(sweeps)}
    else:
        group = None
    blocks: list[SweepBlock] = []
    for i, s in enumerate(sweeps):
        v = s.valid
        if group is None:
            # one sweep: interleaved folds are separate blocks sharing one prediction
            g = -1
        else:
            g = group[id(s)]
        blocks.append(SweepBlock(level=data.level_index(s), group=g, direction=s.direction,
                                 frequency_Hz=s.frequency_Hz, drive_peak=s.drive_peak,
                                 amplitude_m=s.amplitude_m[v], valid=v,
                                 offset_m=None if s.offset_m is None else s.offset_m[v],
                                 phase_rad=None if s.phase_rad is None else s.phase_rad[v],
                                 label=f"{level_labels[data.level_index(s)]} {s.direction}"))
    if group is None:
        blocks = _interleave(blocks[0])
    ringdowns = []
    ringdown_notes = []
    for r in data.ring_downs:
        ex = ringdown_extrema(r.time_s, r.displacement_m, r.valid)
        ringdown_notes += _ringdown_notes(r.path, ex)
        if ex.extrema_m.size < RINGDOWN_MIN_EXTREMA:
            raise InputError(f"{r.path}: the ring-down has {ex.extrema_m.size} usable half-cycle extrema above the "
                             f"noise{' (after leaving out the clipped ones)' if ex.clipped_half_cycles else ''}; "
                             f"at least {RINGDOWN_MIN_EXTREMA} are needed")
        ringdowns.append(RingDownBlock(ex.t_s - ex.t_s[0], ex.extrema_m, r.path, ex.index))
    for s in data.statics:
        z = s.displacement_m[s.valid]
        if z.size and not np.ptp(z) > 0:
            raise InputError(f"{s.path}: the static curve's displacement never changes ({z[0]:g} m on every "
                             f"row); a force–displacement curve needs displacements that differ")
    statics = [StaticBlock(s.displacement_m[s.valid], s.force_N[s.valid], s.path) for s in data.statics]
    # the data's own noise, without a model: smoothness of each sweep, up/down agreement, repeats
    estimates = _noise_estimates(sweeps)
    # every estimate is an upper bound of the white noise (curvature on a coarse grid inflates the
    # third differences, drift between sweeps the up/down spread): the smallest is the noise
    noise = {"amp": float(min(estimates.values())),
             "off": _rough_abs_noise([b.offset_m / b.amplitude_m for b in blocks if b.offset_m is not None]),
             "ph": _rough_abs_noise([b.phase_rad for b in blocks if b.phase_rad is not None]),
             "rd": _rough_rel_noise([np.abs(r.extrema_m) for r in ringdowns]) if ringdowns else INITIAL_REL_NOISE,
             "rd_envelope": _ringdown_noise(ringdowns),
             "st": 1.0}
    # the phase (rad) and the offset over the amplitude are read from the same waveform as the
    # amplitude: circular noise on the response gives them the relative amplitude noise at least.
    # Smoother-looking columns (a simulation's, a lock-in's) would let them outvote the amplitudes
    noise["off"] = max(noise["off"], noise["amp"])
    noise["ph"] = max(noise["ph"], noise["amp"])
    if statics:
        res = []
        for s in statics:
            X = np.vstack([s.displacement_m ** k for k in range(4)]).T
            coef, *_ = np.linalg.lstsq(X, s.force_N, rcond=None)
            res.append(s.force_N - X @ coef)
        rr = np.concatenate(res)
        # never below the rounding of the written forces: an exact curve has no noise to count σ in
        noise["st"] = float(max(np.sqrt(np.mean(rr ** 2)),
                                resolution_sd(np.concatenate([s.force_N for s in statics]))))
    groups = sorted({b.group for b in blocks})
    prob = Problem(blocks, ringdowns, statics, noise, groups)
    # start values from the lowest level (least non-linear)
    low = [b for b in blocks if b.level == 0]
    f_all = np.concatenate([b.frequency_Hz[b.valid] for b in low])
    a_all = np.concatenate([b.amplitude_m for b in low])
    i = int(np.argmax(a_all))
    f0 = float(f_all[i])
    a_pk = float(a_all[i])
    _check_ringdown_frequency(ringdowns, f0, device)
    for note in ringdown_notes:
        warnings.warn(note, UserWarning, stacklevel=3)
    mass = device.mechanics.mass_kg if (device is not None and device.mechanics is not None) else NOMINAL_MASS_KG
    U0 = low[0].drive_peak
    w0, rm, gm = _linear_start(2 * math.pi * f_all, a_all, U0)
    if w0 is None:
        # half-power bandwidth (Q = 10 when the peak is not resolved)
        half = f_all[a_all >= a_pk / math.sqrt(2)]
        bw = float(half.max() - half.min()) if half.size >= 2 else f0 / 10
        zeta = float(np.clip(bw / (2 * f0), 1e-3, 0.5))
        w0 = 2 * math.pi * f0
        rm = 2 * zeta * w0
        gm = a_pk * rm * w0 / U0
    k0 = mass * w0 ** 2
    R0 = mass * rm
    g0 = mass * gm
    amp_ref = float(max(np.max(b.amplitude_m) for b in blocks))
    current = col.startswith("current")
    gain_sign = 1.0
    tab = None
    effects = list(EFFECTS)
    if "drive_unit" in data.units and len(levels) >= MIN_LEVELS_FOR_LOLO:
        # a drive declared in uncalibrated units (generator volts) need not be proportional to the
        # excitation it makes; three levels or more let a held-out level test the law
        effects += list(DRIVE_EFFECTS)
    if table is not None and current:
        kem = np.ascontiguousarray(table.kem_N_per_A, dtype=float)
        dkem = np.ascontiguousarray(table.dkem_dz_N_per_A_m, dtype=float)
        tab = (kem, dkem, float(table.z0_m), float(table.dz_m))
        rest = device.mechanics.rest_offset_m if device.mechanics is not None else 0.0
        from emfield.interp_kernels import kem_interp

        gain_sign = 1.0 if kem_interp(rest, tab[2], tab[3], kem, dkem) >= 0 else -1.0
    else:
        effects.remove("coupling_variation")
    with_phase = [b for b in blocks if b.phase_rad is not None]
    if with_phase and tab is None:
        # below resonance the response is in phase with a positive gain, in antiphase with a negative one
        b = with_phase[0]
        fv = b.frequency_Hz[b.valid]
        lowf = b.phase_rad[np.argmin(fv)]
        gain_sign = 1.0 if math.cos(lowf) >= 0 else -1.0
    gain_unit = {"current_rms_A": "N/A", "current_peak_A": "N/A", "force_peak_N": "1",
                 "base_acceleration_peak_m_s2": "kg"}[col]
    scales = Scales(mass, k0, R0, g0 * gain_sign, amp_ref, w0,
                    coil_scale_m=(device.coil.height_m if device is not None and device.coil is not None else 1e-3),
                    gain_unit=gain_unit, drive_ref=float(np.exp(np.mean(np.log([b.drive_peak for b in blocks])))))
    template = np.zeros(layout.P_FIXED_SIZE)
    from resonator.model import DEFAULT_COULOMB_SMOOTHING_M_PER_S

    # friction smoothing: well below the peak speed of the data (sign-like), never below 1e-3 of it
    template[layout.P_VSMOOTH] = min(DEFAULT_COULOMB_SMOOTHING_M_PER_S, FRICTION_SMOOTHING * w0 * amp_ref)
    fit_mass = bool(statics)
    setup = _Setup(prob, scales, template, fit_mass, tab, level_labels, level_drives, tuple(effects), gain_sign,
                   data_noise=dict(noise), noise_estimates=estimates,
                   points=describing.Points(blocks, DF_MAX_POINTS, max(estimates.values())),
                   response_unit=data.units.get("response_unit", "m"), ringdown_notes=tuple(ringdown_notes))
    setup.backbone = sweep_features.model_free_backbone(_resonant_sweeps(blocks, len(levels), level_labels))
    if tab is not None:
        setup.rest_start = _rest_start(setup, device)
    else:
        # scored on the stable response branches; a k_em(z) drive has no first-harmonic curve here
        # and keeps the branch-following sweep
        prob.branch_scales = (setup.points.sigma_f, float(noise["amp"]))
    return setup


def _resonant_sweeps(blocks: list[SweepBlock], n_levels: int, labels: list[str]) -> list:
    """(label, f, A) of the sweep of each level with the largest peak: the one that rode the resonant
    branch (the up sweep of a hardening spring, the down sweep of a softening one)."""
    out = []
    for lv in range(n_levels):
        bs = [b for b in blocks if b.level == lv]
        if bs:
            b = max(bs, key=lambda x: float(np.max(x.amplitude_m)))
            out.append((labels[lv], b.frequency_Hz[b.valid], b.amplitude_m))
    return out


def _backbone_shift(space: Space, theta: np.ndarray, amp: float) -> float:
    """P(A)/(k·A) − 1 of the first-harmonic stiffness of θ at amplitude A (> 0 hardening)."""
    p = space.pack(theta[:len(space.names)])
    z0 = branch_kernels.dc_offset(p, amp)
    return float(branch_kernels.in_phase(p, z0, amp) / (p[layout.P_K] * amp) - 1.0)


def _contradicts(backbone: dict | None, shift: float) -> bool:
    """A fit whose backbone bends against a decisive model-free backbone has failed."""
    if backbone is None or not backbone["decisive"] or abs(shift) <= BACKBONE_SHIFT_NONE:
        return False
    return (shift > 0 and backbone["direction"] == "softening") or (shift < 0 and backbone["direction"] == "hardening")


def _check_resonance_in_band(setup: _Setup, space: Space, ft: Fit) -> None:
    """The sweeps must contain a resonance they can identify: an amplitude that changes over the band by
    more than its noise, and the linear fit's f0 inside the measured band (widened by a factor 1.5 each
    way); else the data identify no parameter and nothing is diagnosed."""
    f = np.concatenate([b.frequency_Hz[b.valid] for b in setup.prob.sweeps])
    # model-free first: a response that does not change over the band identifies no resonator, whatever
    # a fit makes of it
    spread = max(float(np.std(np.log(b.amplitude_m))) for b in setup.prob.sweeps)
    noise = setup.data_noise["amp"]
    if spread < FLAT_SPREAD_NOISES * noise:
        raise InputError(f"diagnose: the sweeps show no resonance the data can identify: across "
                         f"{f.min():.4g}–{f.max():.4g} Hz the amplitude varies by only {100 * spread:.2g} % rms "
                         f"within each sweep, against a noise of {100 * noise:.2g} % (a flat response); "
                         f"measure across the resonance")
    v = space.physical(ft.theta[:len(space.names)])
    f0 = math.sqrt(v["stiffness_N_per_m"] / v["mass_kg"]) / (2 * math.pi)
    lo, hi = float(f.min()), float(f.max())
    if not (lo / RESONANCE_BAND_FACTOR <= f0 <= hi * RESONANCE_BAND_FACTOR):
        hint = (" (frequencies below 5 Hz: kHz written in the frequency_Hz column?)" if hi < 5.0 else "")
        raise InputError(f"diagnose: the sweeps show no resonance the data can "
                         f"identify: the linear fit puts f0 at {f0:.4g} Hz, outside the measured band "
                         f"{lo:.4g}–{hi:.4g} Hz; measure across the resonance{hint}")


def _linear_start(w: np.ndarray, a: np.ndarray, U: float):
    """Closed-form linear fit of one level: (gU/A)² = (k − mω²)² + (Rω)² is a quadratic in ω²,
    so c0 + c1 ω² + c2 ω⁴ ≈ 1/A² is linear least squares (rows scaled by A² for relative noise).
    Returns (ω0, R/m, g/m) or (None, None, None) when the quadratic is not that of a resonator."""
    s = float(np.median(w)) ** 2
    x = w ** 2 / s
    X = np.vstack([np.ones_like(x), x, x * x]).T * (a ** 2)[:, None]
    try:
        c, *_ = np.linalg.lstsq(X, np.ones_like(x), rcond=None)
    except np.linalg.LinAlgError:
        return None, None, None
    c0, c1, c2 = c[0], c[1] / s, c[2] / s ** 2
    if not (c0 > 0 and c2 > 0):
        return None, None, None
    w0sq = math.sqrt(c0 / c2)
    rm2 = c1 / c2 + 2.0 * w0sq
    if not rm2 > 0:
        return None, None, None
    return math.sqrt(w0sq), math.sqrt(rm2), 1.0 / (U * math.sqrt(c2))


def _interleave(b: SweepBlock) -> list[SweepBlock]:
    """Split one sweep's valid points into INTERLEAVED_FOLDS groups (shared frequencies)."""
    out = []
    idx = np.nonzero(b.valid)[0]
    for g in range(INTERLEAVED_FOLDS):
        sel = idx[g::INTERLEAVED_FOLDS]
        v = np.zeros_like(b.valid)
        v[sel] = True
        pos = np.searchsorted(idx, sel)
        out.append(SweepBlock(b.level, g, b.direction, b.frequency_Hz, b.drive_peak, b.amplitude_m[pos], v,
                              None if b.offset_m is None else b.offset_m[pos],
                              None if b.phase_rad is None else b.phase_rad[pos], b.label))
    return out


# ---------------------------------------------------------------------------------------------
# fitting


def _space(setup: _Setup, effects: tuple[str, ...]) -> Space:
    return Space(effects, setup.scales, setup.template, setup.fit_mass, setup.table)


def _df_starts(setup: _Setup, allowed: tuple[str, ...], pairs: bool) -> dict[tuple[str, ...], np.ndarray]:
    """θ (without nuisances), score and the other trials' θ of the baseline and of every candidate set
    from describing-function fits.

    The backbone gives k and κ = k_nl/k, the jump amplitude the damping (the drive per unit mass
    over ω·A at each level's peak), a few damping multiples and both cubic and k2 signs are
    tried; a pair starts from the better of its two singles."""
    prob, sc = setup.prob, setup.scales
    # the start fits weigh amplitude against frequency errors with the largest model-free estimate:
    # drift between sweeps is an error a steady-state model must absorb too
    noise = max(setup.noise_estimates.values())
    f0, kappa, peaks = describing.backbone_start(prob.sweeps, len(setup.level_labels))
    w0 = 2 * math.pi * f0
    base_space = _space(setup, ())
    out: dict[tuple[str, ...], np.ndarray] = {}
    scores: dict[tuple[str, ...], float] = {}
    others: dict[tuple[str, ...], list] = {}
    best = None
    base_trials = []
    for rf in DF_DAMPING_STARTS:
        R = sc.damping_N_s_per_m * rf
        g = float(np.median([R * 2 * math.pi * f * a / u for u, f, a in peaks if u > 0]))
        base_trials.append(np.array([math.log(sc.mass_kg * w0 ** 2 / sc.stiffness_N_per_m), math.log(rf),
                                     math.log(max(g, 1e-300) / abs(sc.gain))] + ([0.0] if setup.fit_mass else [])))
    for th, score in _df_fits(setup, [(base_space, th) for th in base_trials], noise):
        if best is None or score < best[1]:
            best = (th, score)
    out[()], scores[()] = best
    kap = kappa * sc.amp_ref_m ** 2
    # both signs of the cubic: a start on one side alone can converge to the wrong sign
    theta_nl = {"cubic_stiffness": ([kap * f for f in CUBIC_START_FACTORS] + [-kap]) if abs(kap) > 1e-3
                else [0.05, -0.05],
                "quadratic_stiffness": [0.1, -0.1], "quadratic_damping": [0.1], "coulomb_friction": [0.05],
                "coupling_variation": [setup.rest_start], "drive_exponent": [0.0]}
    # the backbone's k is not the low-amplitude fit's k: restart k from f0 when the cubic is free
    k_bb = math.log(sc.mass_kg * w0 ** 2 / sc.stiffness_N_per_m)
    for size in (1, 2):
        batch = []          # the start fits of one size are independent: fitted together
        for eff in [(e,) for e in allowed] if size == 1 else (
                list(itertools.combinations(allowed, 2)) if pairs else []):
            sp = _space(setup, eff)
            if size == 1:
                parent = out[()]
                trials = []
                for v in theta_nl[eff[0]]:
                    th = np.concatenate([parent, [v]])
                    if eff[0] == "cubic_stiffness":
                        th[0] = k_bb
                    trials.append(th)
            else:
                parent_eff = min(((e,) for e in eff), key=lambda e: scores[e])
                other = next(e for e in eff if (e,) != parent_eff)
                th = np.zeros(len(sp.names))
                psp = _space(setup, parent_eff)
                for j, name in enumerate(psp.names):
                    th[sp.index(name)] = out[parent_eff][j]
                th[sp.index(other)] = out[(other,)][-1]
                trials = [th]
                best_single = min(scores[(e,)] for e in allowed)
                if all(scores[(e,)] > SCREEN_FACTOR * best_single + SCREEN_MARGIN for e in eff):
                    # neither single can win: the pair is screened out, its start is not refined
                    out[eff], scores[eff] = th, min(scores[(e,)] for e in eff)
                    continue
            batch.append((eff, sp, trials))
        results = iter(_df_fits(setup, [(sp, th) for _, sp, trials in batch for th in trials], noise))
        for eff, sp, trials in batch:
            fitted = sorted([next(results) for _ in trials], key=lambda r: r[1])
            out[eff], scores[eff] = fitted[0]
            others[eff] = [th for th, _ in fitted[1:]]
    return {e: (out[e], scores[e], others.get(e, [])) for e in out}


def _df_fits(setup: _Setup, items: list, noise: float) -> list:
    """Describing-function fits of (space, θ0) items: (θ, score) each, in the worker pool when the
    start fits are long enough to pay for forking it."""
    jobs = [("df", sp, setup.points, th, noise) for sp, th in items]
    if setup.points.omega.size < DF_POOL_MIN_POINTS:
        return [_run_job(setup.prob, job) for job in jobs]
    return _run_fits(setup.prob, jobs)


def _screen(setup: _Setup, starts: dict, sets: list) -> set:
    """Sets scored at their start only, without the costly branch-following refinement (start-fit
    scores, noise units): a single effect far behind the best single (it can neither win nor be a
    look-alike of the winner), and a pair that does not contain a refined single or does not beat
    each of its singles by the BIC penalty plus IC_MARGIN. Only amplitude-only sweep data are
    screened (the start fits see nothing else)."""
    prob = setup.prob
    # the start fits see the sweep amplitudes only: with offsets, phases, ring-downs or static curves
    # (or the coupling table, which they leave out) they cannot judge a set, and nothing is screened
    if (prob.ringdowns or prob.statics or any(b.offset_m is not None or b.phase_rad is not None
                                              for b in prob.sweeps)):
        return set()
    sets = [e for e in sets if "coupling_variation" not in e]
    n = max(setup.points.amp.size, 2)
    singles = [e for e in sets if len(e) == 1]
    best = min((starts[e][1] for e in singles), default=0.0)
    out = {e for e in singles if starts[e][1] > SCREEN_FACTOR * best + SCREEN_MARGIN}
    for eff in (e for e in sets if len(e) == 2):
        parents = [(e,) for e in eff]
        if all(p in out for p in parents) or any(starts[eff][1] > starts[p][1] - (math.log(n) + IC_MARGIN)
                                                 for p in parents):
            out.add(eff)
    return out


def _rest_start(setup: _Setup, device) -> float:
    rest = device.mechanics.rest_offset_m if (device is not None and device.mechanics is not None) else 0.0
    lo, hi = _space(setup, ("coupling_variation",))._rest_bounds()
    return float(np.clip(rest / setup.scales.coil_scale_m, lo, hi))


@dataclass
class _Scored:
    effects: tuple[str, ...]
    space: Space
    fit: Fit
    heldout: dict            # group -> Raw of the held-out fold prediction
    n_params: int
    cov_jac: np.ndarray | None = None   # jump_robust_jacobian of the fit (for the uncertainties)


def _heldout(space: Space, prob: Problem, full: Fit, exact: bool = False) -> dict:
    """Held-out Raw per group: one Gauss-Newton step (default) or the refit without the group."""
    if not exact:
        return one_step_heldout(space, prob, full)
    return {g: refit_heldout(space, prob, full, g) for g in prob.groups}


def _chi2(raw, prob, noise, cap=None, **kw) -> float:
    return robust_score(normalized(raw, prob, noise=noise, **kw), cap=cap)


def _heldout_chi2(s: _Scored, prob: Problem, noise: dict) -> float:
    return sum(_chi2(s.heldout[g], prob, noise, cap=HELDOUT_CAP, only_group=g) for g in prob.groups)


def _sweep_amp_errors(raw, prob: Problem, group: int | None = None):
    """Absolute amplitude errors (m) per sweep block index of the selected group."""
    out = {}
    for (kind, i), r in raw.blocks.items():
        if kind != "amp":
            continue
        b = prob.sweeps[i]
        if group is not None and b.group != group:
            continue
        e = r * b.amplitude_m
        out[i] = np.where(np.isfinite(e), e, b.amplitude_m)
    return out


def _heldout_rms(s: _Scored, prob: Problem, n_levels: int) -> tuple[float, tuple[float, ...]]:
    errs = []
    per = [[] for _ in range(n_levels)]
    for g in prob.groups:
        for i, e in _sweep_amp_errors(s.heldout[g], prob, g).items():
            errs.append(e)
            per[prob.sweeps[i].level].append(e)
    allv = np.concatenate(errs)
    per_rms = tuple(float(np.sqrt(np.mean(np.concatenate(p) ** 2))) if p else float("nan") for p in per)
    return float(np.sqrt(np.mean(allv ** 2))), per_rms


# a correlation of two fitted parameters below this is not reported (lmfit's min_correl default)
CORRELATION_SHOWN = 0.1


def _params(s: _Scored, noise_scale2: float) -> dict:
    nth = len(s.space.names)
    theta = s.fit.theta[:nth]
    vals = s.space.physical(theta)
    keys = list(vals)
    cov = covariance(s.fit, noise_scale2, s.cov_jac)[:nth, :nth]
    J = s.space.physical_jacobian(theta, keys)
    pc = J @ cov @ J.T
    out = {}
    sd = np.sqrt(np.clip(np.diag(pc), 0.0, None))
    for i, k in enumerate(keys):
        if k == "mass_kg" and not s.space.fit_mass:
            out[k] = {"value": vals[k], "uncertainty": 0.0, "unit": "kg", "fixed": True}
            continue
        unit = unit_of(k)
        if k == "gain":
            unit = s.space.scales.gain_unit
        out[k] = {"value": float(vals[k]), "uncertainty": float(math.sqrt(max(pc[i, i], 0.0))), "unit": unit}
        # correlations with the other fitted parameters above CORRELATION_SHOWN (lmfit's [[Correlations]])
        rho = {o: float(pc[i, j] / (sd[i] * sd[j])) for j, o in enumerate(keys)
               if j != i and sd[i] > 0 and sd[j] > 0 and (o != "mass_kg" or s.space.fit_mass)}
        rho = {o: r for o, r in rho.items() if abs(r) >= CORRELATION_SHOWN}
        if rho:
            out[k]["correlation"] = rho
    m, kk, R = vals["mass_kg"], vals["stiffness_N_per_m"], vals["damping_N_s_per_m"]
    i_k, i_m = keys.index("stiffness_N_per_m"), keys.index("mass_kg")
    # f0 = sqrt(k/m)/2π: relative error from k and m (correlated)
    g = np.zeros(len(keys))
    g[i_k] = 0.5 / kk
    g[i_m] = -0.5 / m if s.space.fit_mass else 0.0
    f0 = math.sqrt(kk / m) / (2 * math.pi)
    out["natural_frequency_Hz"] = {"value": f0, "uncertainty": f0 * math.sqrt(max(g @ pc @ g, 0.0)), "unit": "Hz"}
    q = math.sqrt(kk * m) / R
    i_r = keys.index("damping_N_s_per_m")
    g = np.zeros(len(keys))
    g[i_k] = 0.5 / kk
    g[i_r] = -1.0 / R
    if s.space.fit_mass:
        g[i_m] = 0.5 / m
    out["quality_factor"] = {"value": q, "uncertainty": q * math.sqrt(max(g @ pc @ g, 0.0)), "unit": "1"}
    # what sweeps identify without a mass: ratios to the stiffness and to the mass
    gn = vals["gain"]
    g = np.zeros(len(keys))
    g[keys.index("gain")] = 1.0 / m
    if s.space.fit_mass:
        g[i_m] = -gn / m ** 2
    unit = {"N/A": "N/(A·kg)", "1": "1/kg", "kg": "1"}.get(s.space.scales.gain_unit, "")
    out["gain_per_mass"] = {"value": gn / m, "uncertainty": math.sqrt(max(g @ pc @ g, 0.0)), "unit": unit}
    if "cubic_stiffness_N_per_m3" in vals:
        knl = vals["cubic_stiffness_N_per_m3"]
        g = np.zeros(len(keys))
        g[keys.index("cubic_stiffness_N_per_m3")] = 1.0 / kk
        g[i_k] = -knl / kk ** 2
        out["cubic_over_linear_stiffness_per_m2"] = {"value": knl / kk,
                                                     "uncertainty": math.sqrt(max(g @ pc @ g, 0.0)), "unit": "1/m²"}
    return out


def _labels(effects: tuple[str, ...], params: dict) -> tuple[str, ...]:
    out = []
    for e in effects:
        if e == "cubic_stiffness":
            v = params["cubic_stiffness_N_per_m3"]["value"]
            out.append("cubic_stiffness:hardening" if v > 0 else "cubic_stiffness:softening")
        else:
            out.append(e)
    return tuple(out)


# ---------------------------------------------------------------------------------------------
# the diagnosis


def diagnose(data: MeasuredSet, device=None, *, table=None, effects: Sequence[str] | None = None,
             pairs: bool = True, progress: Callable[[str], None] | None = None) -> Diagnosis:
    """Diagnose a measured data set against the linear model.

    Parameters
    ----------
    data : resonator.diagnosis.measured.MeasuredSet
        Validated measurements (:func:`resonator.diagnosis.measured.read_measured_set`).
    device : emfield.Device or None
        Device description: the mass (else :data:`NOMINAL_MASS_KG`, with k, R, gain scaling with
        it), and with [magnet]+[coil] the k_em table for ``coupling_variation``.
    table : emfield.KemTable or None
        k_em(s) table (default: :func:`emfield.get_table` of the device when it has magnet and coil).
    effects : sequence of str or None
        Candidate effects (default all of :data:`EFFECTS` that the data and device allow).
    pairs : bool
        Also fit every pair of effects.
    progress : callable or None
        Called with a short text before each stage.

    Returns
    -------
    Diagnosis
    """
    check_type("diagnose", "data", data, MeasuredSet, "a MeasuredSet (read_measured_set([paths]) reads the files)")
    if device is not None:
        require_device("diagnose", device)
    t_start = time.perf_counter()
    timings: dict[str, Any] = {}
    sweeps_per_stage: dict[str, int] = {}
    say = progress or (lambda text: log.debug(text))
    if table is None and device is not None and device.magnet is not None and device.coil is not None \
            and data.sweeps and data.sweeps[0].drive_column.startswith("current"):
        from emfield import get_table

        table = get_table(device)
    series_results = [_timeseries(s, device, table) for s in data.series]
    if not data.sweeps:
        if series_results:
            return _from_timeseries(data, series_results, timings, t_start)
        raise InputError("diagnose: nothing to diagnose: give at least one frequency sweep or time series")
    setup = _setup(data, device, table)
    prob = setup.prob
    allowed = setup.effects if effects is None else tuple(e for e in effects if e in setup.effects)
    n_levels = len(setup.level_labels)

    # 1. start values: describing-function fits (no jumps, no branches) from the backbone
    say("fitting the linear baseline")
    t0 = time.perf_counter()
    base_space = _space(setup, ())
    starts = _df_starts(setup, allowed, pairs)
    # robustness scale of the fits: the data noise, or the start's lack of fit where larger (a
    # soft-L1 loss whose scale is far below every residual is an L1 fit that ignores the bulk)
    best_start = min(starts, key=lambda e: starts[e][1])
    sp_start, th_start = _space(setup, best_start), starts[best_start][0]
    r_start = setup.points.residuals(sp_start.pack(th_start), drive=lambda u: sp_start.drive(th_start, u))
    prob.noise["amp"] = float(max(setup.data_noise["amp"], 1.4826 * np.median(np.abs(r_start))))
    timings["start_values"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    nuis = np.zeros(prob.n_nuisance())
    base_fit = fit(base_space, prob, np.concatenate([starts[()][0], nuis]))
    timings["baseline_fit"] = time.perf_counter() - t0
    sweeps_per_stage["baseline_fit"] = prob.sweeps_solved - sum(sweeps_per_stage.values())
    _check_resonance_in_band(setup, base_space, base_fit)
    feats = _features(setup, base_space, base_fit)

    # 2. candidates: singles then pairs, each from its own describing-function start
    say(f"fitting {len(allowed)} single effects" + (" and their pairs" if pairs else ""))
    t0 = time.perf_counter()
    sets: list[tuple[str, ...]] = [(e,) for e in allowed]
    if pairs:
        sets += list(itertools.combinations(allowed, 2))
    fits: dict[tuple[str, ...], tuple[Space, Fit]] = {(): (base_space, base_fit)}
    cand_times: dict[str, float] = {}
    cand_evals: dict[str, int] = {}
    screened = _screen(setup, starts, sets)
    for size in (1, 2):     # pairs also start from the better of their singles' fits
        jobs = []
        for eff in (e for e in sets if len(e) == size):
            sp = _space(setup, eff)
            cands_th = [np.concatenate([th, nuis]) for th in [starts[eff][0]] + starts[eff][2]]
            if size == 2:
                bsp, bfit = min((fits[(e,)] for e in eff if (e,) in fits),
                                key=lambda sf: robust_score(normalized(sf[1].raw, prob)))
                warm = cands_th[0].copy()
                for j, name in enumerate(bsp.names):
                    warm[sp.index(name)] = bfit.theta[j]
                if prob.n_nuisance():
                    warm[-prob.n_nuisance():] = bfit.theta[-prob.n_nuisance():]
                cands_th.append(warm)
                other = next(e for e in eff if e not in bsp.effects)
                if other != "coupling_variation":
                    # the better single itself (the other effect switched off): the pair's fit then
                    # starts no worse than its parent's, whatever the describing-function start did
                    nested = warm.copy()
                    nested[sp.index(other)] = 0.0
                    cands_th.append(nested)
            jobs.append((eff, sp, cands_th, eff not in screened))
        for eff, sp, fitted, spent, secs in _run_fits(prob, jobs):
            fits[eff] = (sp, fitted)
            cand_times["+".join(eff)] = secs
            cand_evals["+".join(eff)] = spent[0]
            prob.add(spent)
    timings["candidate_fits"] = time.perf_counter() - t0
    sweeps_per_stage["candidate_fits"] = prob.sweeps_solved - sum(sweeps_per_stage.values())

    # 3. selection units: the data's own noise, raised to the lack of fit of the best candidate when
    # no candidate reaches it (χ² margins in units the data cannot resolve would select anything)
    noise = _selection_noise(prob, fits, setup.data_noise)

    # 4. held-out
    say(f"cross-validating over {len(prob.groups)} held-out groups")
    t0 = time.perf_counter()
    scored: dict[tuple[str, ...], _Scored] = {}
    for eff, (sp, ft) in fits.items():
        tc = time.perf_counter()
        ho = _heldout(sp, prob, ft)
        scored[eff] = _Scored(eff, sp, ft, ho, ft.theta.size)
        cand_times["+".join(eff) or "baseline"] = cand_times.get("+".join(eff), 0.0) + time.perf_counter() - tc
    timings["heldout_fits"] = time.perf_counter() - t0
    sweeps_per_stage["heldout_fits"] = prob.sweeps_solved - sum(sweeps_per_stage.values())

    # 4b. the Jacobians of the uncertainties, free of the prediction's jumps (one evaluation per parameter)
    t0 = time.perf_counter()
    jobs = [("covjac", eff, s.space, s.fit) for eff, s in scored.items()]
    for (_, eff, _, _), (jac, spent) in zip(jobs, _run_fits(prob, jobs)):
        scored[eff].cov_jac = jac
        prob.add(spent)
    timings["uncertainty_jacobians"] = time.perf_counter() - t0
    sweeps_per_stage["uncertainty_jacobians"] = prob.sweeps_solved - sum(sweeps_per_stage.values())

    n_data = normalized(base_fit.raw, prob).size

    def candidate(s: _Scored, exact: bool) -> Candidate:
        chi2 = _chi2(s.fit.raw, prob, noise)
        hchi2 = _heldout_chi2(s, prob, noise)
        hrms, hper = _heldout_rms(s, prob, n_levels)
        amp_err = np.concatenate(list(_sweep_amp_errors(s.fit.raw, prob).values()))
        params = _params(s, _noise_ratio2(prob, noise))
        return Candidate(s.effects, _labels(s.effects, params), params, chi2, chi2 + s.n_params * math.log(n_data),
                         hchi2, hrms, hper, float(np.sqrt(np.mean(amp_err ** 2))), s.n_params,
                         heldout_exact=exact, backbone_shift=_backbone_shift(s.space, s.fit.theta, setup.scales.amp_ref_m),
                         fit=s, heldout_predictions=s.heldout, heldout_rho=_heldout_rho(s, prob, noise))

    cands: dict[tuple[str, ...], Candidate] = {eff: candidate(s, False) for eff, s in scored.items()}
    # model-free features decide the family, the fits quantify it: a fit bending against a decisive
    # measured backbone has failed, whatever its χ²
    failed = {e for e, c in cands.items() if e and _contradicts(setup.backbone, c.backbone_shift)}

    # 5. selection on the one-step held-out scores, then confirmed with exact refits: the chosen set
    # and its parents are refitted without each held-out group and must still earn their parameters
    chosen, ambiguous = _select(cands, n_data, failed)
    t0 = time.perf_counter()

    def refit_exact(sets) -> None:
        """The sets' held-out groups refitted without them (worker pool), their candidates rescored."""
        todo = [eff for eff in sets if not cands[eff].heldout_exact]
        jobs = [("heldout", eff, scored[eff].space, scored[eff].fit, g) for eff in todo for g in prob.groups]
        for (_, eff, _, _, g), (raw, spent) in zip(jobs, _run_fits(prob, jobs)):
            scored[eff].heldout[g] = raw
            prob.add(spent)
        for eff in todo:
            cands[eff] = candidate(scored[eff], True)

    while True:
        chain = [(), chosen] if len(chosen) <= 1 else [(), (chosen[0],), (chosen[1],), chosen]
        refit_exact(chain)
        if not chosen or _confirmed(cands, chosen, n_data):
            break
        ambiguous = []
        chosen = max((c for c in chain[1:-1] if c not in failed and _passes(cands[c], cands[()], n_data)),
                     key=lambda c: -cands[c].bic, default=())
    if chosen and ambiguous:
        # an ambiguity is judged on the same footing as the choice: the look-alikes refitted without
        # each held-out group too, then compared with the chosen set's exact scores
        refit_exact(ambiguous)
        ambiguous = [e for e in ambiguous if _heldout_tie(cands[e], cands[chosen])]
    timings["heldout_exact_refits"] = time.perf_counter() - t0
    sweeps_per_stage["heldout_exact_refits"] = prob.sweeps_solved - sum(sweeps_per_stage.values())

    # a time series can settle an ambiguity the sweeps leave open
    ts_note = ""
    for r in series_results:
        ts_labels = tuple(sorted(r["selected"]))
        match = [e for e in [chosen] + ambiguous if tuple(sorted(cands[e].labels)) == ts_labels]
        if match and ambiguous:
            if match[0] != chosen:
                ambiguous = [e for e in ambiguous if e != match[0]] + [chosen]
                chosen = match[0]
            ambiguous = []
            ts_note = f"; the time series {r['path']} selects the same and settles the ambiguity"
        elif match:
            ts_note = f"; the time series {r['path']} agrees"
        else:
            ts_note = (f"; the time series {r['path']} alone selects {list(r['selected']) or 'nothing'} "
                       f"(gain {r['gain']:.3g})")
    # 6. levels that do not share one model: the selected model fitted to each level alone
    t0 = time.perf_counter()
    level_findings: tuple[dict, ...] = ()
    offered: set = set()
    if n_levels >= 2:
        per_level = _per_level(setup, prob, chosen, scored[chosen], noise)
        level_findings = _level_consistency(per_level, setup.level_labels, cands)
        if (n_levels >= MIN_LEVELS_FOR_LOLO and ("drive_exponent",) not in cands
                and any(f["significant"] and f["parameter"] == "gain_per_mass" for f in level_findings)):
            # the levels want a level-dependent drive gain and the drive law was not a candidate (no
            # drive declared in a sensor unit): offer it, held out by level. A set that then earns its
            # parameters over the selection by the same rules is selected
            for eff, s_off in _offer_drive_law(setup, prob, chosen, scored[chosen]).items():
                scored[eff] = s_off
                cands[eff] = candidate(s_off, True)
                offered.add(eff)
            better = [e for e in offered if e not in failed and _passes(cands[e], cands[()], n_data)
                      and (not chosen or _passes(cands[e], cands[chosen], n_data))]
            if better:
                chosen = min(better, key=lambda e: cands[e].bic)
                ambiguous = []
                per_level = _per_level(setup, prob, chosen, scored[chosen], noise)
            level_findings = _level_consistency(per_level, setup.level_labels, cands)
    decisions = _decisions(cands, chosen, ambiguous, failed, n_data, setup.backbone, offered)
    cands = {e: dataclasses.replace(c, decision=decisions.get(e, {})) for e, c in cands.items()}
    sel = cands[chosen]
    base = cands[()]
    gain = base.heldout_rms_error_m / sel.heldout_rms_error_m if chosen else 1.0
    gain_lv = tuple((b / s_ if (chosen and s_ > 0) else 1.0) for b, s_ in zip(base.heldout_rms_per_level_m,
                                                                             sel.heldout_rms_per_level_m))
    timings["per_level_fits"] = time.perf_counter() - t0
    sep = _separator(chosen, ambiguous)
    amb_labels = tuple(lab for a in ambiguous for lab in cands[a].labels if lab not in sel.labels)
    # discrepancies: recompute the misfit with the final noise
    # discrepancies and adequacy against the data's own noise, never against a fitted model's
    plain = normalized(base_fit.raw, prob, noise=setup.data_noise)
    feats = _features(setup, base_space, base_fit, noise=setup.data_noise, chi2=float(np.sum(plain ** 2)), n=n_data,
                      rms=base.rms_error_m)
    adequacy = _adequacy(setup, scored[chosen])
    cause = _cause(sel, gain, feats, amb_labels, sep, adequacy, setup.response_unit) + ts_note
    if data.units:
        # declared sensor units: every unit of the results says so (no "1/m²" for a strain)
        units = _UnitsOf(setup.response_unit, data.units.get("drive_unit"),
                         data.sweeps[0].drive_column if data.sweeps else "")
        cands = {e: units.candidate(c) for e, c in cands.items()}
        base, sel = cands[()], cands[chosen]
        level_findings = tuple({**f, "unit": units.unit(f["parameter"], f.get("unit", ""))} for f in level_findings)
    timings["total"] = time.perf_counter() - t_start
    timings["per_candidate_s"] = cand_times
    timings["evaluations_per_candidate"] = cand_evals
    timings["model_evaluations"] = prob.evaluations
    timings["hb_sweeps"] = prob.sweeps_solved
    timings["hb_sweeps_per_stage"] = sweeps_per_stage
    timings["seconds_per_evaluation"] = prob.eval_seconds / max(prob.evaluations, 1)
    ts_json = tuple({k: v for k, v in r.items() if k != "diagnosis"} for r in series_results)
    for r in series_results:
        feats = feats + [d for d in r.get("discrepancies", [])]
    status = "ok" if all(s.fit.success for s in scored.values()) else "degraded"
    msg = (f"{len(cands) - 1} candidate sets fitted on {n_data} residuals from {len(data.files)} file(s); "
           f"selected {list(sel.labels) or 'nothing'}")
    data_json = tuple({"path": f.path, "kind": f.kind, "rows": f.rows, "warnings": list(f.warnings), "units": dict(f.units)}
                      for f in data.files)
    plot = {"setup": setup, "baseline": scored[()], "selected": scored[chosen], "noise": setup.data_noise}
    return Diagnosis(data_json, base, tuple(feats), tuple(c for e, c in cands.items() if e), sel.labels,
                     sel, float(gain), gain_lv, tuple(setup.level_labels), amb_labels, sep, cause,
                     _noise_json(setup, noise, adequacy),
                     tuple(data.warnings) + setup.ringdown_notes + _gap_warnings(series_results)
                     + _identifiability(setup, device),
                     timings, status, msg,
                     ts_json, setup.backbone, level_findings, "branches" if prob.branch_scales is not None else "path",
                     plot)


def _fit_job(prob: Problem, eff: tuple[str, ...], sp: Space, starts: list, refine: bool = True):
    """One candidate fit from the describing-function start that the branch-following model
    scores best (one evaluation each: the start fits do not see which branch a sweep can reach);
    ``refine=False`` scores that start as it is (a set screened out by the start fits)."""
    tc = time.perf_counter()
    c0 = prob.counters()
    start = starts[0] if len(starts) == 1 else min(
        starts, key=lambda th: robust_score(normalized(evaluate(sp, th, prob), prob)))
    fitted = fit(sp, prob, start, max_nfev=None if refine else 0)
    # the caller adds the counts (workers cannot update the parent's counters)
    return eff, sp, fitted, prob.spent_since(c0), time.perf_counter() - tc


_POOL_PROBLEM: Problem | None = None


def _heldout_job(prob: Problem, sp: Space, full: Fit, g: int):
    """Residuals of held-out group g from the refit without it, and the evaluation count and time
    (added by the caller, as for the candidate fits)."""
    c0 = prob.counters()
    raw = refit_heldout(sp, prob, full, g)
    return raw, prob.spent_since(c0)


def _covjac_job(prob: Problem, sp: Space, full: Fit):
    """jump_robust_jacobian of a full-data fit, and the evaluation count and time."""
    c0 = prob.counters()
    jac = jump_robust_jacobian(sp, prob, full)
    return jac, prob.spent_since(c0)


def _run_job(prob: Problem, job):
    if job[0] == "df":
        return describing.fit_implicit(*job[1:])
    if job[0] == "heldout":
        return _heldout_job(prob, *job[2:])
    if job[0] == "covjac":
        return _covjac_job(prob, *job[2:])
    if job[0] == "level":
        return _level_job(prob, *job[2:])
    return _fit_job(prob, *job)


def _level_job(prob: Problem, sp: Space, theta: np.ndarray, level: int):
    """The fit of one drive level's sweeps alone, from the all-level fit."""
    c0 = prob.counters()
    ft = fit(sp, prob, theta, only_level=level)
    return ft, prob.spent_since(c0)


def _pool_job(job):
    return _run_job(_POOL_PROBLEM, job)


def _workers(n_jobs: int) -> int:
    """Processes for the candidate fits: FWNAV_WORKERS, else 1 inside a pytest-xdist worker (the cores
    are taken), else up to the CPU count."""
    env = os.environ.get("FWNAV_WORKERS")
    if env is not None:
        try:
            n = int(env)
        except ValueError:
            raise InputError(f"FWNAV_WORKERS: expected an integer, got {env!r}") from None
    elif os.environ.get("PYTEST_XDIST_WORKER"):
        n = 1
    else:
        n = os.cpu_count() or 1
    return max(1, min(n, MAX_WORKERS, n_jobs))


def _run_fits(prob: Problem, jobs: list) -> list:
    """Fit the jobs, in forked worker processes when there are cores to spare (results identical:
    each fit is deterministic and independent)."""
    global _POOL_PROBLEM
    n = _workers(len(jobs))
    if n > 1 and "fork" in multiprocessing.get_all_start_methods():
        _POOL_PROBLEM = prob           # inherited by the forked workers, not pickled per job
        try:
            ctx = multiprocessing.get_context("fork")
            with ProcessPoolExecutor(max_workers=n, mp_context=ctx) as pool:
                return list(pool.map(_pool_job, jobs))
        except (OSError, BrokenProcessPool) as exc:   # no processes available: fit here instead
            log.debug("diagnose: worker processes unavailable (%s); fitting sequentially", exc)
        finally:
            _POOL_PROBLEM = None
    return [_run_job(prob, job) for job in jobs]


def _noise_ratio2(prob: Problem, noise: dict) -> float:
    """Factor of the covariance for the noise re-estimate (amplitude noise dominates the fits)."""
    return (noise["amp"] / prob.noise["amp"]) ** 2


def _selection_noise(prob: Problem, fits: dict, data_noise: dict) -> dict:
    """Per-kind units of the selection χ²: the data's own (model-free) noise, or the robust residual
    scale of the best-fitting candidate where that is larger (then no candidate reaches the noise
    and a χ² drop in noise units would reward any parameter)."""
    best = None
    for eff, (sp, ft) in fits.items():
        x = normalized(ft.raw, prob)
        score = robust_score(x) / max(x.size - ft.theta.size, 1)
        if best is None or score < best[0]:
            best = (score, ft)
    ft = best[1]
    noise = dict(data_noise)
    n_total = normalized(ft.raw, prob).size
    for kind in ("amp", "off", "ph", "rd", "st"):
        parts = [r for (k, _), r in ft.raw.blocks.items() if k == kind]
        if not parts:
            continue
        r = np.concatenate(parts)
        r = r[np.isfinite(r)]
        if r.size < 3:
            continue
        dof_frac = max(1.0 - ft.theta.size / max(n_total, 1), 0.1)
        s = 1.4826 * np.median(np.abs(r - np.median(r))) / math.sqrt(dof_frac)
        noise[kind] = float(max(s, data_noise[kind], NOISE_FLOOR[kind]))
    return noise


def _passes(child: Candidate, parent: Candidate, n: int) -> bool:
    dk = child.n_params - parent.n_params
    full_gain = parent.chi2 - child.chi2
    ho_gain = parent.heldout_chi2 - child.heldout_chi2
    return full_gain > dk * math.log(n) + IC_MARGIN and ho_gain > HELDOUT_MARGIN


def _confirmed(cands: dict, chosen: tuple[str, ...], n: int) -> bool:
    """The chosen set still earns its parameters over its parents with the exact held-out scores."""
    if len(chosen) == 1:
        return _passes(cands[chosen], cands[()], n)
    return _passes(cands[chosen], cands[()], n) and all(_passes(cands[chosen], cands[(e,)], n) for e in chosen)


def _heldout_rho(s: _Scored, prob: Problem, noise: dict) -> np.ndarray:
    """Capped soft-L1 contribution of every held-out row (the terms of the held-out χ²), in a
    fixed row order shared by every candidate."""
    c = ROBUST_SCALE
    cap = 2.0 * c * c * (math.sqrt(1.0 + (HELDOUT_CAP / c) ** 2) - 1.0)
    parts = [normalized(s.heldout[g], prob, noise=noise, only_group=g) for g in prob.groups]
    x = np.concatenate(parts) if parts else np.zeros(0)
    return np.minimum(2.0 * c * c * (np.sqrt(1.0 + (x / c) ** 2) - 1.0), cap)


def _heldout_tie(a: Candidate, b: Candidate) -> bool:
    """``a`` predicts the held-out data no worse than ``b`` beyond the uncertainty of the difference
    (2 standard errors of the summed per-row differences, never less than HELDOUT_MARGIN)."""
    if a.heldout_rms_error_m > TIE_RMS_FACTOR * b.heldout_rms_error_m:
        # capped χ² terms saturate where every misfit is many σ (a noise-free simulation): the
        # held-out errors themselves must be alike too
        return False
    if a.heldout_rho is None or b.heldout_rho is None or a.heldout_rho.size != b.heldout_rho.size:
        return a.heldout_chi2 - b.heldout_chi2 < HELDOUT_MARGIN
    d = a.heldout_rho - b.heldout_rho
    se = math.sqrt(d.size) * float(np.std(d)) if d.size > 1 else 0.0
    return float(np.sum(d)) < max(HELDOUT_MARGIN, 2.0 * se)


def _select(cands: dict, n: int, failed: set | frozenset = frozenset()) -> tuple[tuple[str, ...], list[tuple[str, ...]]]:
    """The smallest set that earns its parameters over its parents (lowest BIC among those), and the
    sets of its size the held-out data cannot tell from it. ``failed`` sets are never chosen."""
    base = cands[()]
    ok = {e: c for e, c in cands.items() if e not in failed}
    singles = [e for e in ok if len(e) == 1 and _passes(ok[e], base, n)]
    if not singles:
        pairs_ok = [e for e in ok if len(e) == 2 and _passes(ok[e], base, n)
                    and all(_passes(ok[e], cands[(x,)], n) for x in e)]
        if not pairs_ok:
            return (), []
        best = min(pairs_ok, key=lambda e: ok[e].bic)
        amb = [e for e in pairs_ok if e != best and _heldout_tie(ok[e], ok[best])]
        return best, amb
    best1 = min(singles, key=lambda e: ok[e].bic)
    chosen = best1
    pairs_ok = [e for e in ok if len(e) == 2 and set(best1) <= set(e) and _passes(ok[e], ok[best1], n)
                and all(_passes(ok[e], cands[(x,)], n) for x in e if (x,) in cands)]
    if pairs_ok:
        chosen = min(pairs_ok, key=lambda e: ok[e].bic)
    same = [e for e in ok if len(e) == len(chosen) and e != chosen]
    amb = [e for e in same if (_passes(ok[e], base, n) if len(e) == 1 else True) and _heldout_tie(ok[e], ok[chosen])]
    return chosen, amb


def _decisions(cands: dict, chosen: tuple[str, ...], ambiguous: list, failed: set, n: int,
               backbone: dict | None, offered: set | frozenset = frozenset()) -> dict:
    """Why each candidate was or was not selected: a code of :data:`DECISIONS` and the numbers of the
    rule that decided (its χ² drops against the parent it was compared with, the BIC penalty and
    the held-out margin, its gain)."""
    base = cands[()]
    out = {}
    for e, c in cands.items():
        if not e:
            continue
        parents = [()] + ([(x,) for x in e if (x,) in cands] if len(e) == 2 else [])
        failing = next((q for q in parents if not _passes(c, cands[q], n)), None)
        if e == chosen:
            code = "selected"
        elif e in offered:
            code = "offered"
        elif e in failed:
            code = "contradicts_backbone"
        elif e in ambiguous:
            code = "ambiguous_with_selected"
        elif failing is None:
            code = "outranked"
        elif failing:
            code = "not_better_than_parent"
        else:
            code = ("below_bic_penalty" if base.chi2 - c.chi2 <= (c.n_params - base.n_params) * math.log(n) + IC_MARGIN
                    else "below_heldout_margin")
        ref = cands[failing] if failing is not None else (cands[(e[0],)] if len(e) == 2 and (e[0],) in cands else base)
        ref_eff = failing if failing is not None else ref.effects
        rec = {"code": code, "compared_with": list(ref_eff),
               "chi2_drop": float(ref.chi2 - c.chi2),
               "bic_penalty": float((c.n_params - ref.n_params) * math.log(n) + IC_MARGIN),
               "heldout_chi2_drop": float(ref.heldout_chi2 - c.heldout_chi2),
               "heldout_margin": HELDOUT_MARGIN,
               "gain": float(base.heldout_rms_error_m / c.heldout_rms_error_m) if c.heldout_rms_error_m > 0 else 1.0,
               # scipy's status: False when the fit stopped at its evaluation budget (the selection
               # margins are 10 χ² units; a fit stopped short is still scored as it stands)
               "fit_converged": bool(c.fit.fit.success) if c.fit is not None else True}
        if code == "contradicts_backbone":
            rec["backbone_direction"] = backbone["direction"]
            rec["backbone_sigma"] = float(backbone["sigma"])
            rec["fit_backbone_shift"] = float(c.backbone_shift)
        if code in ("ambiguous_with_selected", "outranked") and chosen:
            rec["heldout_chi2_minus_selected"] = float(c.heldout_chi2 - cands[chosen].heldout_chi2)
        out[e] = rec
    return out


def _per_level(setup: _Setup, prob: Problem, chosen: tuple[str, ...], s_sel: _Scored, noise: dict) -> list[dict]:
    """The parameters (:func:`_params`) of the ``chosen`` set fitted to each drive level alone, in the
    worker pool."""
    jobs = [("level", chosen, s_sel.space, s_sel.fit.theta, lv) for lv in range(len(setup.level_labels))]
    per_level = []
    for (_, _, _, _, lv), (ft, spent) in zip(jobs, _run_fits(prob, jobs)):
        prob.add(spent)
        per_level.append(_params(_Scored(chosen, s_sel.space, ft, {}, ft.theta.size), _noise_ratio2(prob, noise)))
    return per_level


def _offer_drive_law(setup: _Setup, prob: Problem, chosen: tuple[str, ...], s_sel: _Scored) -> dict:
    """The drive law alone and with the selected set, fitted from the selected fit (α = 1) and
    refitted without each held-out level: {effects: _Scored}."""
    sets = [("drive_exponent",)] + ([chosen + ("drive_exponent",)] if len(chosen) == 1 else [])
    jobs = []
    for eff in sets:
        sp = _space(setup, eff)
        th = np.zeros(len(sp.names) + prob.n_nuisance())
        for j, name in enumerate(s_sel.space.names):
            if name in sp.names:
                th[sp.index(name)] = s_sel.fit.theta[j]
        if prob.n_nuisance():
            th[-prob.n_nuisance():] = s_sel.fit.theta[-prob.n_nuisance():]
        jobs.append((eff, sp, [th], True))
    out = {}
    for eff, sp, fitted, spent, _ in _run_fits(prob, jobs):
        prob.add(spent)
        out[eff] = _Scored(eff, sp, fitted, {}, fitted.theta.size)
    jobs = [("heldout", eff, s.space, s.fit, g) for eff, s in out.items() for g in prob.groups]
    for (_, eff, _, _, g), (raw, spent) in zip(jobs, _run_fits(prob, jobs)):
        out[eff].heldout[g] = raw
        prob.add(spent)
    return out


# per-level parameters compared across the levels (what a level-dependent drive or model changes)
LEVEL_KEYS = ("gain_per_mass", "natural_frequency_Hz", "quality_factor", "cubic_over_linear_stiffness_per_m2")
# per-level values whose spread about their weighted mean has a χ² this improbable under their
# own uncertainties: the levels do not share one model
LEVEL_P_VALUE = 1e-3


def _level_consistency(per_level: list[dict], labels: list[str], cands: dict) -> tuple[dict, ...]:
    """Per-level fitted values of LEVEL_KEYS, their weighted mean and χ²/dof; ``significant`` when
    the spread is improbable at LEVEL_P_VALUE. A disagreeing drive gain names the drive-law
    candidate and its held-out gain when it was fitted."""
    out = []
    for key in LEVEL_KEYS:
        rows = [(lab, p[key]["value"], p[key]["uncertainty"]) for lab, p in zip(labels, per_level) if key in p]
        rows = [r for r in rows if math.isfinite(r[1]) and math.isfinite(r[2]) and r[2] > 0]
        if len(rows) < 2:
            continue
        v = np.array([r[1] for r in rows])
        se = np.array([r[2] for r in rows])
        w = 1.0 / se ** 2
        mean = float(np.sum(w * v) / np.sum(w))
        chi2_dof = float(np.sum(w * (v - mean) ** 2) / (len(rows) - 1))
        limit = float(_chi2_dist.ppf(1.0 - LEVEL_P_VALUE, len(rows) - 1)) / (len(rows) - 1)
        rec = {"feature": "level_consistency", "parameter": key,
               "unit": per_level[0][key].get("unit", ""),
               "per_level": [{"level": lab, "value": float(x), "uncertainty": float(e)} for lab, x, e in rows],
               "weighted_mean": mean, "chi2_per_dof": chi2_dof,
               "significant": bool(chi2_dof > limit), "chi2_per_dof_limit": limit,
               "relative_change": float(v[-1] / v[0] - 1.0) if v[0] != 0 else float("nan")}
        if key == "gain_per_mass" and rec["significant"]:
            # the best of the candidates with the drive law (alone, or with the selected effects)
            drives = [c for e, c in cands.items() if "drive_exponent" in e and c.heldout_rms_error_m > 0]
            drive = min(drives, key=lambda c: c.heldout_rms_error_m, default=None)
            rec["candidate"] = list(drive.labels) if drive is not None else ["drive_exponent"]
            rec["candidate_gain"] = (float(cands[()].heldout_rms_error_m / drive.heldout_rms_error_m)
                                     if drive is not None else None)
        out.append(rec)
    return tuple(out)


def _separator(chosen: tuple[str, ...], ambiguous: list[tuple[str, ...]]) -> str:
    texts = []
    for a in ambiguous:
        for x in a:
            for y in chosen:
                if x != y:
                    t = separating_measurement(x, y)
                    if t and f"{x} vs {y}: {t} separates them" not in texts:
                        texts.append(f"{x} vs {y}: {t} separates them")
    return "; ".join(texts)


def _features(setup: _Setup, space: Space, ft: Fit, noise: dict | None = None, chi2: float | None = None,
              n: int | None = None, rms: float | None = None) -> list[dict]:
    prob = setup.prob
    noise = prob.noise if noise is None else noise
    preds = ft.raw.predictions
    feats: list[dict] = []
    if chi2 is not None:
        feats.append(sweep_features.misfit(rms, chi2, n, setup.response_unit))
    per_level = []
    lin = []
    for lv, label in enumerate(setup.level_labels):
        blks = [(i, b) for i, b in enumerate(prob.sweeps) if b.level == lv]
        i, b = next(((i, b) for i, b in blks if b.direction == "up"), blks[0])
        fv = b.frequency_Hz[b.valid]
        per_level.append((label, fv, b.amplitude_m, preds[i][0]))
        lin.append((label, setup.level_drives[lv], fv, b.amplitude_m))
    feats += sweep_features.backbone(per_level, noise["amp"], setup.response_unit)
    feats += sweep_features.linearity(lin, noise["amp"])
    feats += sweep_features.drive_tail([(lab, u, fv, am, ap) for (lab, fv, am, ap), (_, u, _, _) in zip(per_level, lin)],
                          noise["amp"])
    pairs = []
    for lv, label in enumerate(setup.level_labels):
        up = [b for b in prob.sweeps if b.level == lv and b.direction == "up"]
        dn = [b for b in prob.sweeps if b.level == lv and b.direction == "down"]
        if up and dn:
            u, d = up[0], dn[0]
            pairs.append((label, u.frequency_Hz[u.valid], u.amplitude_m, d.frequency_Hz[d.valid], d.amplitude_m))
    feats += sweep_features.hysteresis(pairs, noise["amp"])
    feats += sweep_features.jumps([(b.label, b.frequency_Hz[b.valid], b.amplitude_m, preds[i][0])
                      for i, b in enumerate(prob.sweeps)], noise["amp"])
    offs = [(b.amplitude_m, b.offset_m) for b in prob.sweeps if b.offset_m is not None]
    if offs:
        feats += sweep_features.offsets((np.concatenate([o[0] for o in offs]), np.concatenate([o[1] for o in offs])), noise["off"],
                           setup.response_unit)
    for r in prob.ringdowns:
        feats += sweep_features.ringdown(r.t_s, r.extrema_m, setup.data_noise["rd_envelope"])
    for s in prob.statics:
        feats += sweep_features.static(s.displacement_m, s.force_N)
    return feats


def _adequacy(setup: _Setup, s: _Scored) -> dict:
    """The selected model's residuals against the data's own noise: robust relative scale
    (1.4826·MAD) of the full-data and the held-out amplitude residuals, their ratio to the noise,
    and the largest discrepancy the model still leaves."""
    prob = setup.prob
    full = np.concatenate([r for (k, _), r in s.fit.raw.blocks.items() if k == "amp"])
    held = np.concatenate([r for g in prob.groups for (k, i), r in s.heldout[g].blocks.items()
                           if k == "amp" and prob.sweeps[i].group == g])

    def scale(r):
        r = r[np.isfinite(r)]
        return float(1.4826 * np.median(np.abs(r - np.median(r)))) if r.size else float("inf")

    sigma = setup.data_noise["amp"]
    ratio = scale(held) / sigma
    left = [f for f in _features(setup, s.space, s.fit, noise=setup.data_noise) if f["significant"]]
    # the feature sentences name the model they were measured on as the baseline
    remaining = left[0]["text"].replace("the linear model", "the selected model") if left else ""
    out = {"noise_rel": sigma, "residual_rel": scale(full), "heldout_residual_rel": scale(held),
           "ratio": ratio, "remaining": remaining}
    rd = [r for (k, _), r in s.fit.raw.blocks.items() if k == "rd"]
    ok = ratio <= ADEQUACY_RATIO
    if rd:
        # the ring-downs are part of the data the model must reach: the same rule on their residuals
        out["ringdown_residual_rel"] = scale(np.concatenate(rd))
        out["ringdown_noise_rel"] = setup.data_noise["rd"]
        out["ringdown_ratio"] = out["ringdown_residual_rel"] / setup.data_noise["rd"]
        ok = ok and out["ringdown_ratio"] <= ADEQUACY_RATIO
    out["adequate"] = bool(ok)
    return out


def _adequacy_text(ad: dict, what: str) -> str:
    held, noise, ratio = ad["heldout_residual_rel"], ad["noise_rel"], ad["ratio"]
    rd = (f"; its ring-down residuals are {ad['ringdown_residual_rel']:.2%} of the extrema, "
          f"{ad['ringdown_ratio']:.3g} times their noise ({ad['ringdown_noise_rel']:.2%})"
          if "ringdown_ratio" in ad else "")
    if ad["adequate"]:
        # one rule with the time-series diagnosis: within ADEQUACY_RATIO of the noise is adequate,
        # and only residuals at or below the noise "fit to the noise"
        reach = (f"{what} fits to the data's own noise" if max(ratio, ad.get("ringdown_ratio", 0.0)) <= 1.0 else
                 f"{what} stays within {ADEQUACY_RATIO:g} times the data's own noise")
        return (f"{reach}: held-out residuals {held:.2%} of the amplitude, {ratio:.3g} times the noise "
                f"({noise:.2%}){rd}")
    text = (f"{what} is inadequate: its held-out residuals are {held:.2%} of the amplitude, "
            f"{ratio:.3g} times the data's own noise ({noise:.2%}, model-free){rd}")
    if ad["remaining"]:
        text += f"; it still leaves: {ad['remaining']}"
    else:
        text += "; no single feature of the sweeps names the remaining misfit (outside the candidate set)"
    return text


@dataclass(frozen=True)
class _UnitsOf:
    """The units of the fitted parameters when the file declares sensor units (``# response_unit = strain``)."""

    response_unit: str
    drive_unit: str | None
    drive_column: str

    def unit(self, name: str, si_unit: str) -> str:
        if name == "gain_per_mass":
            return gain_per_mass_unit("", self.drive_column, self.response_unit, self.drive_unit)
        if name == "gain":   # gain = m·(g/m): for the nominal mass only, in kg times the per-mass unit
            per = gain_per_mass_unit("", self.drive_column, self.response_unit, self.drive_unit)
            return f"kg·{per}" if "(" not in per.split("/", 1)[0] else per
        return in_sensor_units(si_unit, self.response_unit)

    def candidate(self, c: Candidate) -> Candidate:
        params = {k: {**v, "unit": self.unit(k, v.get("unit", ""))} for k, v in c.params.items()}
        return dataclasses.replace(c, params=params)


def _cause(sel: Candidate, gain: float, feats: list[dict], amb: tuple[str, ...], sep: str, ad: dict,
           response_unit: str = "m") -> str:
    """One sentence: the leading discrepancy, the cause with its fitted numbers, the gain, ambiguity,
    and whether the selected model reaches the data's own noise (the same numbers as the list)."""
    sig = [f for f in feats if f["significant"] and f["feature"] != "baseline_misfit_vs_noise"]
    if not sel.effects:
        if ad["adequate"]:
            return ("the linear model is adequate: no extension earns its parameters and "
                    + _adequacy_text(ad, "it"))
        lead = f" (largest discrepancy: {sig[0]['text']})" if sig and sig[0]["text"] != ad["remaining"] else ""
        return ("no extension of the candidate set earns its parameters out of sample; "
                + _adequacy_text(ad, "the linear model") + lead)
    words = " together with ".join(EFFECT_WORDS[lab] for lab in sel.labels)
    nums = []
    mass = sel.params.get("mass_kg", {}).get("value")
    for k in EFFECT_PARAMETER.values():
        if k not in sel.params:
            continue
        v = sel.params[k]
        scaled = per_mass(k, v["value"], v["uncertainty"], mass, response_unit) if response_unit != "m" else None
        if scaled is not None:
            # in sensor units the mass is only nominal: the data fix the parameter per unit mass
            symbol, value, unc, unit = scaled
        else:
            symbol = k.split('_N')[0].split('_m')[0].replace('_', ' ')
            value, unc = v["value"], v["uncertainty"]
            unit = in_sensor_units(PARAMETERS[k].unit, response_unit)
        unit = "" if unit == "1" else unit   # a dimensionless exponent is written without its "1"
        nums.append(f"{symbol} = {format_number(value)} ± {format_sigma(unc)}" + (f" {unit}" if unit else ""))
    if "cubic_over_linear_stiffness_per_m2" in sel.params:
        v = sel.params["cubic_over_linear_stiffness_per_m2"]
        nums.append(f"k_nl/k = {format_number(v['value'])} ± {format_sigma(v['uncertainty'])} "
                    f"{in_sensor_units('1/m²', response_unit)}")
    lead = sig[0]["text"] if sig else "the baseline misses the data beyond the noise"
    text = (f"{lead}; the cause is {words} ({'; '.join(nums)}), which cuts the held-out error "
            f"{gain:.3g}-fold")
    if amb:
        text += f" — {', '.join(amb)} explains the data about as well ({sep})"
    return text + "; " + _adequacy_text(ad, "the selected model")


def _noise_json(setup: _Setup, selection: dict, ad: dict) -> dict:
    """The data's own noise per kind (model-free), the units of the selection χ² and the adequacy."""
    out = {k: float(v) for k, v in setup.data_noise.items()}
    out["amp_estimates"] = dict(setup.noise_estimates)
    out["selection_units"] = {k: float(v) for k, v in selection.items()}
    out["selected_model"] = {k: (float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else v)
                             for k, v in ad.items()}
    return out


def _identifiability(setup: _Setup, device) -> tuple[str, ...]:
    if device is not None and device.mechanics is not None:
        return ()
    from emfield.units import format_quantity

    return (f"without a device file the mass is not identified by sweeps: k, R, gain and k_nl are given for the "
            f"nominal mass {format_quantity(NOMINAL_MASS_KG, 'kg')} and scale with it; the data identify f0, Q, "
            f"k_nl/k ({in_sensor_units('1/m²', setup.response_unit)}), the backbone Δf/A² and the force per unit mass "
            f"(gain/m)",)


# ---------------------------------------------------------------------------------------------
# time series (engine: resonator.diagnosis.timeseries)


def _timeseries(series, device, table) -> dict:
    from resonator.diagnosis.timeseries import diagnose_timeseries

    kind = {"current_A": "current", "force_N": "force", "base_acceleration_m_s2": "base_acceleration"}[
        series.drive_column]
    initial = None
    if device is not None and device.mechanics is not None and kind in ("current", "base_acceleration"):
        from resonator.model import Model

        # a base-excited record does not contain the mass: the device's is held (no coupling table)
        tab = table if kind == "current" else None
        try:
            initial = Model.from_device(device, table=tab, coupling="table" if tab is not None else "constant",
                                        **({} if tab is not None else {"kem_rest_N_per_A": 1.0}))
        except InputError:
            initial = None
    v = series.valid
    d = diagnose_timeseries(series.time_s[v], series.drive[v], series.displacement_m[v], drive_kind=kind,
                            initial=initial, position=series.position)
    return {"path": series.path, "selected": list(d.selected), "gain": float(d.gain),
            "ambiguous_with": [list(a) for a in d.ambiguous_with],
            "separating_measurement": d.separating_measurement,
            "baseline_heldout_rms_error_m": float(d.baseline.heldout_rms_error_m or 0.0),
            "selected_heldout_rms_error_m": float((d.selected_fit.heldout_rms_error_m if d.selected_fit is not None
                                                   else d.baseline.heldout_rms_error_m) or 0.0),
            "discrepancies": [dict(x) for x in d.discrepancies], "cause": d.cause, "status": d.status,
            "equation_error": {k: dict(v) for k, v in d.equation_error.items()}, "message": d.message,
            "gaps_s": [list(g) for g in d.gaps_s], "diagnosis": d}


def _gap_warnings(results: list) -> tuple[str, ...]:
    """The time series' gaps in time, as warnings of the diagnosis (the report lists them)."""
    return tuple(f"{r['path']}: {len(r['gaps_s'])} gap(s) in time_s: the fit and the noise use the measured samples "
                 f"only" for r in results if r.get("gaps_s"))


def _from_timeseries(data: MeasuredSet, results: list, timings: dict, t_start: float) -> Diagnosis:
    """A diagnosis made of time series only: the time-series engine's result in this module's shape."""
    r = results[0]
    d = r["diagnosis"]

    def cand_of(fitobj, effects, labels, hrms) -> Candidate:
        params = {k: {"value": float(v), "uncertainty": float(fitobj.uncertainty.get(k, 0.0)),
                      "unit": unit_of(k)} for k, v in fitobj.params.items()
                  if isinstance(v, (int, float))}
        return Candidate(tuple(effects), tuple(labels), params, 0.0, float(fitobj.bic), 0.0, float(hrms),
                         (float(hrms),), float(fitobj.rms_error_m), int(fitobj.n_parameters))

    base = cand_of(d.baseline, (), (), d.baseline_split.heldout_rms_error_m or d.baseline.rms_error_m)
    cands = tuple(cand_of(c.fit, c.effects, c.labels, c.heldout_rms_error_m) for c in d.candidates)
    sel = next((c for c in cands if c.labels == tuple(d.selected)), base)
    timings["total"] = time.perf_counter() - t_start
    timings.update({f"timeseries_{k}": float(v) for k, v in d.timings_s.items()
                    if isinstance(v, (int, float))})
    data_json = tuple({"path": f.path, "kind": f.kind, "rows": f.rows, "warnings": list(f.warnings), "units": dict(f.units)}
                      for f in data.files)
    amb = tuple(lab for a in d.ambiguous_with for lab in a)
    ts = tuple({k: v for k, v in x.items() if k != "diagnosis"} for x in results)
    return Diagnosis(data_json, base, tuple(d.discrepancies), cands, tuple(d.selected), sel, float(d.gain),
                     tuple(float(g) for g in d.gain_per_segment), tuple(f"segment {i + 1}" for i in
                                                                    range(len(d.gain_per_segment))),
                     amb, d.separating_measurement, d.cause, {"displacement_rms_m": float(d.noise_rms_m)},
                     tuple(data.warnings) + _gap_warnings(results), timings, d.status, d.message, ts,
                     sweep_score="none")
