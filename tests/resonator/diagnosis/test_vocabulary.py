"""One vocabulary for both diagnoses: every label has words and a name, every pair of effects a
separating measurement, and the two engines use the same objects."""

from __future__ import annotations

import importlib
from itertools import combinations

import pytest

from resonator.diagnosis.common import vocabulary as V


def test_every_label_and_pair_is_covered():
    assert {lab.split(":")[0] for lab in V.LABELS} == set(V.SWEEP_EFFECTS)
    assert set(V.EFFECT_WORDS) == set(V.LABELS) == set(V.EFFECT_NAMES)
    for a, b in combinations(V.SWEEP_EFFECTS, 2):
        text = V.separating_measurement(a, b)
        assert text and text == V.separating_measurement(b, a)
    assert V.separating_measurement("cubic_stiffness:softening", "quadratic_stiffness") == \
        V.separating_measurement("cubic_stiffness", "quadratic_stiffness")


# The model equation of resonator (its docstring, the paper's eq. with the extensions):
#   m z'' + R z' + k z + k_nl z³ + k2 z² + c2 z'|z'| + Fc tanh(z'/v_s) = k_em(s_rest + z) i
# every term beyond the linear model is one effect, fitted through the Model field that scales it
MODEL_TERMS = {"cubic_stiffness": "cubic_stiffness_N_per_m3", "quadratic_stiffness": "quadratic_stiffness_N_per_m2",
               "quadratic_damping": "quadratic_damping_N_s2_per_m2", "coulomb_friction": "coulomb_force_N",
               "coupling_variation": "rest_offset_m"}


def test_the_effects_of_both_engines_are_the_extension_terms_of_the_model():
    from resonator.diagnosis.common.parameters import EFFECT_PARAMETER

    sweeps = importlib.import_module("resonator.diagnosis.diagnose")
    series = importlib.import_module("resonator.diagnosis.timeseries")
    for engine in (V, sweeps, series):
        assert set(engine.EFFECTS) == set(MODEL_TERMS), engine.__name__
    assert {e: EFFECT_PARAMETER[e] for e in MODEL_TERMS} == MODEL_TERMS
    # the sweeps add the drive law (a property of the drive chain, not of the resonator) and split the
    # cubic spring by sign; nothing else
    assert set(sweeps.LABELS) == (set(MODEL_TERMS) - {"cubic_stiffness"}) | {
        "cubic_stiffness:hardening", "cubic_stiffness:softening", "drive_exponent"}


def test_the_time_series_engine_takes_exactly_the_vocabulary():
    from emfield.errors import InputError
    from resonator.diagnosis.timeseries._fit import _check_effects

    assert _check_effects(tuple(MODEL_TERMS)[::-1], "current", object()) == tuple(MODEL_TERMS)
    assert _check_effects("cubic_stiffness:softening", "force", None) == ("cubic_stiffness",)
    with pytest.raises(InputError, match=r"unknown effect 'cubic_spring'; expected names from"):
        _check_effects(("cubic_spring",), "force", None)


def test_viscous_and_coulomb_have_a_separator():
    """The linear model's damping and Coulomb friction look alike in one record: the vocabulary
    names the envelope shape and the dead-band at velocity reversals."""
    text = V.separating_measurement(V.VISCOUS, "coulomb_friction")
    assert text == V.separating_measurement("coulomb_friction", V.VISCOUS)
    assert "linearly" in text and "exponentially" in text and "dead-band" in text
