"""One vocabulary for both diagnoses: every label has words and a name, every pair of effects a
separating measurement, and the two engines use the same objects."""

from __future__ import annotations

import importlib
from itertools import combinations

from resonator.diagnosis.common import vocabulary as V


def test_every_label_and_pair_is_covered():
    assert {lab.split(":")[0] for lab in V.LABELS} == set(V.SWEEP_EFFECTS)
    assert set(V.EFFECT_WORDS) == set(V.LABELS) == set(V.EFFECT_NAMES)
    for a, b in combinations(V.SWEEP_EFFECTS, 2):
        text = V.separating_measurement(a, b)
        assert text and text == V.separating_measurement(b, a)
    assert V.separating_measurement("cubic_stiffness:softening", "quadratic_stiffness") == \
        V.separating_measurement("cubic_stiffness", "quadratic_stiffness")


def test_both_engines_use_the_vocabulary():
    sweeps = importlib.import_module("resonator.diagnosis.diagnose")
    series = importlib.import_module("resonator.diagnosis.timeseries")
    assert sweeps.EFFECTS is V.EFFECTS is series.EFFECTS
    assert sweeps.LABELS is V.LABELS


def test_viscous_and_coulomb_have_a_separator():
    """The linear model's damping and Coulomb friction look alike in one record: the vocabulary
    names the envelope shape and the dead-band at velocity reversals."""
    text = V.separating_measurement(V.VISCOUS, "coulomb_friction")
    assert text == V.separating_measurement("coulomb_friction", V.VISCOUS)
    assert "linearly" in text and "exponentially" in text and "dead-band" in text
