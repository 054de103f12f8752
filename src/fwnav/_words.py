"""Edge: the words and symbols of fwnav's pages for the identifiers and terminal texts of the libraries.

One home for the labels a person reads instead of ``stiffness_N_per_m`` or ``cubic_stiffness:hardening``,
for the Unicode symbols (µm, mΩ, ω, η) that replace the ASCII of terminal texts, and for the keys of
summary.json made from labels (no ``row0``).
"""

from __future__ import annotations

import re

import numpy as np

from emfield.units import format_number, format_sigma

__all__ = ["slug", "unicode_text", "param_label", "FEATURE_LABELS", "effect_words",
           "diagnosis_words", "discrepancy_words", "decision_words", "level_words", "backbone_words"]

def slug(text: str) -> str:
    """A summary.json key part from a label: "10 mA rms" -> "10mA_rms", "P_u (rms of P_I + P_C)" -> "P_u_rms_of_P_I_P_C"."""
    text = re.sub(r"(\d)\s+(?=[a-zA-Zµ])", r"\1", str(text))
    return re.sub(r"[^0-9A-Za-zµ]+", "_", text).strip("_") or "item"


# Library texts written for a terminal, shown with the page's Unicode symbols.
_UNICODE = (("mOhm", "mΩ"), ("uOhm", "µΩ"), ("Ohm", "Ω"), ("ohm", "Ω"), ("eta_", "η_"), ("z'", "ż"),
            ("w^2", "ω²"), ("zdot", "ż"), ("^2", "²"), ("^3", "³"), ("uW", "µW"), (" um", " µm"), ("omega", "ω"))


# A cycle mean <x> becomes ⟨x⟩; a lone comparison sign (k_nl > 0) stays as it is.
_MEAN = re.compile(r"<([^<>\s]+)>")


def unicode_text(text: str) -> str:
    text = _MEAN.sub(r"⟨\1⟩", text)
    for old, new in _UNICODE:
        text = text.replace(old, new)
    return text


# Fitted parameters of resonator.diagnosis: key and label. "gain" there is the fitted force per ampere
# (k_em of the fit), not the held-out error ratio the page calls "error ratio".
# the page keys of summary.json (the labels are the registry's: resonator.diagnosis.common.parameters)
_PARAM_KEYS = {
    "mass_kg": "mass", "stiffness_N_per_m": "stiffness", "damping_N_s_per_m": "damping",
    "natural_frequency_Hz": "natural_frequency", "quality_factor": "quality_factor", "gain": "force_gain",
    "cubic_stiffness_N_per_m3": "cubic_stiffness", "quadratic_stiffness_N_per_m2": "quadratic_stiffness",
    "quadratic_damping_N_s2_per_m2": "quadratic_damping", "coulomb_force_N": "coulomb_friction",
    "quadratic_over_linear_stiffness_per_m": "quadratic_over_linear_stiffness",
    "cubic_over_linear_stiffness_per_m2": "cubic_over_linear_stiffness", "base_gain_kg": "base_gain",
    "initial_velocity_m_per_s": "initial_velocity",
}
_UNIT_SUFFIX = re.compile(r"_(N_s2_per_m2|N_s_per_m|N_per_m\d?|N_per_A|kg|Hz|N|m|s)$")


def param_label(name: str) -> tuple[str, str]:
    """(summary.json key, page label) of a fitted parameter; the label is the registry's."""
    if name in _PARAM_KEYS:
        # imported here: the CLI reads its inputs before it loads the physics
        from resonator.diagnosis.common.parameters import PARAMETERS

        return _PARAM_KEYS[name], PARAMETERS[name].label
    base = _UNIT_SUFFIX.sub("", name)
    return base, base.replace("_", " ")


# Discrepancy features of resonator.diagnosis, for people.
FEATURE_LABELS = {
    "baseline_misfit_vs_noise": "misfit of the linear model against the noise",
    "resonance_shift_largest_level": "resonance shift at the largest drive",
    "backbone_shift_per_amplitude_squared": "resonance shift per amplitude² (backbone)",
    "peak_amplitude_drive_exponent": "exponent of peak amplitude vs drive",
    "up_down_hysteresis": "up/down hysteresis",
    "largest_jump": "largest jump",
    "ringdown_log_envelope_curvature": "curvature of the ring-down log-envelope",
    "tail_per_drive": "off-resonance tail per unit drive across the levels",
    "backbone_model_free": "measured backbone (peak frequency vs peak amplitude, model-free)",
}
_POWER = re.compile(r"\^(\d+(?:\.\d+)?)")


def effect_words(effects) -> str:
    """"cubic_stiffness:hardening" -> "cubic stiffness (hardening)"; several joined by " + "."""
    if isinstance(effects, str):
        effects = [e for e in effects.split("+") if e]
    out = []
    for e in effects:
        name, _, variant = str(e).partition(":")
        out.append(name.replace("_", " ") + (f" ({variant})" if variant else ""))
    return " + ".join(out)


_E_NOTATION = re.compile(r"(?<![\w.])(\d+(?:\.\d+)?)e([+-]?\d+)\b")


def _page_number(match: re.Match) -> str:
    from fwnav.report import format_number

    value = float(match.group(0))
    digits = max(1, len(match.group(1).replace(".", "").lstrip("0")))
    return format_number(value, digits)


def diagnosis_words(text: str) -> str:
    """A sentence of the diagnosis with the page's symbols and number format, and no exponent it contradicts."""
    text = _E_NOTATION.sub(_page_number, str(text))   # the library words its exponents; numbers in the page format
    return unicode_text(_POWER.sub(lambda m: " to the power " + m.group(1), text))


def discrepancy_words(d: dict) -> str:
    """The diagnosis sentence, without claims the significance column contradicts."""
    if not d["significant"]:
        sigma = d.get("sigma")
        size = f" ({format_sigma(float(sigma))} σ)" if sigma is not None and np.isfinite(float(sigma)) else ""
        return f"within the noise{size}: the linear model is consistent with the data on this feature"
    return diagnosis_words(d["text"])


def _g(x: float) -> str:
    """Three significant digits in the page's number format (1.69×10³, not 1.69e+03): a χ² drop or a gain."""
    return format_number(float(x), 3) if np.isfinite(float(x)) else "n/a"


def decision_words(c: dict) -> str:
    """Why a candidate of the diagnosis JSON was or was not selected, with the rule's numbers."""
    d = c.get("decision") or {}
    code = d.get("code", "")
    ref = effect_words(d.get("compared_with") or []) or "the linear model"
    drops = (f"χ² drop {_g(d['chi2_drop'])} against the BIC penalty {_g(d['bic_penalty'])}, held-out χ² drop "
             f"{_g(d['heldout_chi2_drop'])} against the margin {_g(d['heldout_margin'])}, over {ref}") if d else ""
    head = f"{effect_words(c['labels'])} (error ratio {_g(d.get('gain', c.get('gain', 1.0)))})"
    if code == "selected":
        text = f"{head}: selected ({drops})"
    elif code == "contradicts_backbone":
        text = (f"{head}: failed: its fit bends the resonance the other way ({_g(100 * d['fit_backbone_shift'])} % "
                f"stiffness change at the largest peak) against the measured {d['backbone_direction']} backbone "
                f"({format_sigma(abs(d['backbone_sigma']))} σ)")
    elif code == "ambiguous_with_selected":
        text = (f"{head}: predicts the held-out data as well as the selected model (held-out χ² "
                f"{_g(d.get('heldout_chi2_minus_selected', 0.0))} from it, within its uncertainty): ambiguous")
    elif code == "below_bic_penalty":
        text = f"{head}: not selected, it does not earn its parameters on all the data ({drops})"
    elif code == "below_heldout_margin":
        text = f"{head}: not selected, it does not predict the held-out data better ({drops})"
    elif code == "not_better_than_parent":
        text = f"{head}: not selected, it does not improve on {ref} ({drops})"
    elif code == "offered":
        text = (f"{head}: offered for the level finding (a drive gain that follows the level), fitted after the "
                f"selection and held out by level, not selected ({drops})")
    elif code == "outranked":
        text = (f"{head}: earns its parameters, but the selected set does so with a lower BIC or fewer effects "
                f"(held-out χ² {_g(d.get('heldout_chi2_minus_selected', 0.0))} above it)")
    else:
        text = head
    if d and not d.get("fit_converged", True):
        text += "; its fit stopped at the evaluation budget"
    return unicode_text(text)


def level_words(f: dict) -> str:
    """A level-consistency finding: the per-level values with their uncertainties and χ²/dof."""
    label = param_label(f["parameter"])[1]
    unit = f.get("unit") or ""
    vals = ", ".join(f"{format_number(r['value'])} ± {format_sigma(r['uncertainty'])} ({r['level']})"
                     for r in f["per_level"])
    verdict = ("the levels do not share one model" if f["significant"] else "consistent across the levels")
    text = f"{label} fitted per level: {vals}{' ' + unit if unit and unit != '1' else ''} (χ²/dof {format_number(f['chi2_per_dof'])}): {verdict}"
    if f.get("candidate") and f["significant"]:
        g = f.get("candidate_gain")
        text += ("; a drive not proportional to its declared level shows this way: the drive-law candidate "
                 + (f"({effect_words(f['candidate'])}) has error ratio {format_number(g)}" if g is not None else
                    "(drive_exponent) needs three levels or more"))
    return unicode_text(text)


def backbone_words(b: dict) -> str:
    """The model-free backbone as one line."""
    return diagnosis_words(b["text"])
