"""Validated API: identification of the resonator from a driven time series.

The public face of three private modules, one job each: :mod:`~resonator.diagnosis.timeseries._fit` (the
fit), :mod:`~resonator.diagnosis.timeseries._selection` (the diagnosis: candidates and selection) and
:mod:`~resonator.diagnosis.timeseries._features` (the discrepancy features).

Output-error (simulation-error) least squares: the numba simulator of :mod:`resonator.diagnosis.timeseries._kernels`
(the shared force kernels of :mod:`resonator.force_kernels`, driven by the *sampled* input) is run over
the record, and MINPACK's Levenberg-Marquardt (``scipy.optimize.least_squares(method="lm")``, with
forward-difference Jacobians from one numba call) adjusts the physical parameters until the
simulated displacement matches the measured one.

Start values, because output-error costs of lightly damped resonances have several valleys:

* linear model: closed-form frequency-domain fit ``(k − m ω² + i ω R)·Y(ω) = g·U(ω)`` (linear least
  squares over the excited FFT bins);
* each extension: the best of (a) the refined linear model with the new coefficient at zero,
  (b) for a pair, its better single, (c) an equation-error fit ``g·u + F0 − m·ÿ = internal_force(y,
  ẏ)``. That fit is linear in every coefficient, and uses band-limited derivatives of the measured
  displacement;
* a second, growing-horizon attempt (first 20 % of the record, then all of it) when the first
  result stays above the record's measured noise floor.

Where the displacement can be differentiated (:mod:`~resonator.diagnosis.timeseries._inverse`:
Savitzky–Golay derivatives, a measurable noise floor), the equation error also starts the linear
baseline, and a free mass (k → 0, a stage) is allowed: k ≥ 0 with a scale that stays well
conditioned. Coulomb friction candidates get their own RK4 sub-steps, so that the friction
smoothing speed v_ε can be small (docs/diagnosis.md, section 6).

Time-series extensions beyond the contract's parameter array ``p`` (indexed in ``_kernels``, named
in ``_fit``): a constant force offset ``force_offset_N`` (static bias of the drive or
sensor chain; always fitted) and the initial state ``initial_displacement_m``,
``initial_velocity_m_per_s`` (fitted, so the record needs no warm-up).

Input reconstruction between samples matters as much as the model. A resonance sampled ~10 times per
period is driven by an input that is *not* constant between samples. ``input_interpolation`` is one
of ``band_limited`` (Fourier interpolation, right for a band-limited generator behind a reconstruction
filter), ``cubic``, ``linear`` or ``zoh`` (zero-order hold, right for a raw D/A). With ``auto``,
:func:`diagnose_timeseries` checks the others with the best-fitting structure on the held-out part.

:func:`diagnose_timeseries` is the time-series part of the diagnosis. It fits the linear baseline,
every candidate extension and every pair on the first part of the record, and selects on the
held-out last part (squared-error improvement against the noise, plus BIC). It returns the gain,
the discrepancy features and a cause sentence, with the label vocabulary of the issue
(``cubic_stiffness:hardening`` ...).
"""

from resonator.diagnosis.timeseries._features import timeseries_discrepancies
from resonator.diagnosis.timeseries._fit import (DRIVE_COLUMN_KINDS, DRIVE_KINDS, INTERPOLATIONS, CandidateResult,
                                         TimeSeriesDiagnosis, TimeSeriesFit, TimeSeriesSimulation, effect_label,
                                         fit_timeseries, simulate_timeseries)
from resonator.diagnosis.timeseries._selection import diagnose_timeseries
from resonator.diagnosis.common.vocabulary import EFFECTS

__all__ = [
    "EFFECTS", "DRIVE_KINDS", "INTERPOLATIONS", "DRIVE_COLUMN_KINDS",
    "TimeSeriesFit", "TimeSeriesSimulation", "CandidateResult", "TimeSeriesDiagnosis",
    "fit_timeseries", "simulate_timeseries", "diagnose_timeseries", "timeseries_discrepancies",
    "effect_label",
]
