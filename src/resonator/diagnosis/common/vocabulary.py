"""Validated API: the effects the diagnosis can name: their names, labels, words and the measurement that tells
two look-alikes apart (one table for the sweep and the time-series diagnoses)."""

from __future__ import annotations

__all__ = ["EFFECTS", "DRIVE_EFFECTS", "SWEEP_EFFECTS", "LABELS", "EFFECT_WORDS", "EFFECT_NAMES",
           "separating_measurement", "SEPARATE_DEFAULT", "VISCOUS", "NO_SPRING_WORDS", "INADEQUATE_WORDS",
           "FREE_MASS_DRIFT_WORDS", "BASE_POSITIONS"]

# effects of the resonator model (both diagnoses)
EFFECTS = ("cubic_stiffness", "quadratic_stiffness", "quadratic_damping", "coulomb_friction",
           "coupling_variation")
# effects of the excitation (sweep diagnosis, drive declared in uncalibrated units such as generator
# volts): the actuator delivers U_ref·(U/U_ref)^α, not a force proportional to the declared level U
DRIVE_EFFECTS = ("drive_exponent",)
SWEEP_EFFECTS = EFFECTS + DRIVE_EFFECTS
# the cubic is labelled by the sign of the fitted k_nl
LABELS = ("cubic_stiffness:hardening", "cubic_stiffness:softening", "quadratic_stiffness",
          "quadratic_damping", "coulomb_friction", "coupling_variation", "drive_exponent")
# the cause sentence of a sweep diagnosis
EFFECT_WORDS = {
    "cubic_stiffness:hardening": "a hardening cubic spring (geometric non-linearity, k_nl > 0)",
    "cubic_stiffness:softening": "a softening cubic spring (k_nl < 0)",
    "quadratic_stiffness": "an asymmetric (quadratic) spring k2·z²",
    "quadratic_damping": "quadratic (drag-like) damping c2·ż|ż|",
    "coulomb_friction": "Coulomb friction Fc·sign(ż)",
    "coupling_variation": "the position dependence of the coupling k_em(z) (magnet moving in the coil's field)",
    "drive_exponent": "a drive not proportional to its declared level (the actuator delivers ∝ U^α)",
}
# short names (time-series cause, lists)
EFFECT_NAMES = {
    "cubic_stiffness:hardening": "hardening cubic stiffness",
    "cubic_stiffness:softening": "softening cubic stiffness",
    "quadratic_stiffness": "asymmetric (quadratic) stiffness",
    "quadratic_damping": "quadratic damping",
    "coulomb_friction": "Coulomb friction",
    "coupling_variation": "position-dependent coupling k_em(z)",
    "drive_exponent": "non-proportional drive",
}
# the linear model's own dissipation, the look-alike of every other damping effect
VISCOUS = "viscous_damping"
# time-series cause sentence: a fit without a restoring spring (k·A negligible against the drive)
NO_SPRING_WORDS = ("no restoring spring: k = {k} N/m, its force k·A is {share:.2g} % of the rms drive "
                   "force (a free mass, such as a stage)")
# ... a selected model far above the record's model-free noise
INADEQUATE_WORDS = ("the selected model is inadequate: its held-out error is {ratio:.3g} times the record's "
                    "model-free noise ({noise:.3g} m)")
# what the displacement of a base-excited time series holds (``# position = ...`` in the file)
BASE_POSITIONS = ("relative", "absolute")
FREE_MASS_DRIFT_WORDS = ("without a spring the simulated position keeps every force error as a drift (a body "
                         "that sticks in the data creeps in the smoothed friction model)")
# measurement (a noun phrase) that separates two effects
_SEPARATE = {
    frozenset({VISCOUS, "coulomb_friction"}):
        "a ring-down (viscous damping decays exponentially, Coulomb friction linearly and to a stop) or the "
        "motion at velocity reversals (Coulomb friction holds the body still for a dead-band until the drive "
        "exceeds Fc; viscous damping does not)",
    frozenset({"cubic_stiffness", "quadratic_stiffness"}):
        "a static force–displacement curve (k2 makes it asymmetric, k_nl curves it symmetrically) or the "
        "DC offset of the sweeps (offset_m)",
    frozenset({"quadratic_damping", "coulomb_friction"}):
        "a ring-down (quadratic damping decays fastest at large amplitude, Coulomb friction decays linearly "
        "and stops), sweeps at lower drive or the motion at velocity reversals (a friction dead-band)",
    frozenset({"quadratic_damping", "coupling_variation"}):
        "a ring-down (the coupling does not act in a free decay; quadratic damping does) or the phase of the "
        "sweeps (phase_rad)",
    frozenset({"coulomb_friction", "coupling_variation"}):
        "a ring-down (friction makes the envelope linear in time) or sweeps at lower drive",
    frozenset({"cubic_stiffness", "coupling_variation"}):
        "a static force–displacement curve (cubic stiffness bends it, the coupling does not change it) or a "
        "ring-down",
    frozenset({"quadratic_stiffness", "coupling_variation"}):
        "a static force–displacement curve (asymmetric only for k2)",
    frozenset({"cubic_stiffness", "quadratic_damping"}):
        "a frequency sweep at two drive levels (cubic stiffness moves the resonance, quadratic damping only "
        "flattens the peak), a ring-down (the envelope shape) or a static curve",
    frozenset({"cubic_stiffness", "coulomb_friction"}):
        "a ring-down (the envelope shape) or a static curve",
    frozenset({"quadratic_stiffness", "quadratic_damping"}):
        "a static force–displacement curve or the DC offset of the sweeps",
    frozenset({"quadratic_stiffness", "coulomb_friction"}):
        "a static force–displacement curve or the DC offset of the sweeps",
}
# a calibrated measurement of the excitation tells the actuator from the resonator
for _e in EFFECTS:
    _SEPARATE[frozenset({_e, "drive_exponent"})] = (
        "a calibrated measurement of the excitation at each level (an accelerometer on the base or a force "
        "gauge), or a ring-down (the drive does not act in a free decay)")
SEPARATE_DEFAULT = "a frequency sweep at several drive levels together with a ring-down"


def separating_measurement(a: str, b: str) -> str | None:
    """The measurement that separates effects ``a`` and ``b`` (names, labels or :data:`VISCOUS`), or None."""
    return _SEPARATE.get(frozenset({a.split(":")[0], b.split(":")[0]}))
