"""The packed parameter array p of Model.pack() against its documented layout (the table in
docs/architecture.md, read here): each documented index holds the field it names. The index
constants of the code are not used, so a layout that drifts from its documentation fails."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from resonator.model import Model
from _resonator_helpers import analytic_table, paper_mechanics

DOC = Path(__file__).resolve().parents[2] / "docs" / "architecture.md"
# the Model field behind each documented slot (P_COUPLING, P_TAB_*: derived from the coupling)
FIELD_OF = {"P_MASS": "mass_kg", "P_DAMP": "damping_N_s_per_m", "P_K": "stiffness_N_per_m",
            "P_KNL": "cubic_stiffness_N_per_m3", "P_K2": "quadratic_stiffness_N_per_m2",
            "P_C2": "quadratic_damping_N_s2_per_m2", "P_FC": "coulomb_force_N",
            "P_VSMOOTH": "coulomb_smoothing_m_per_s", "P_KEM0": "kem_rest_N_per_A", "P_ZREST": "rest_offset_m",
            "P_RB": "resistance_ohm", "P_L": "inductance_H"}


def _documented():
    """{name: index} of the rows '| 3 | `P_KNL` | ... |', and the first index of the table arrays."""
    text = DOC.read_text(encoding="utf-8")
    rows = dict((name, int(i)) for i, name in re.findall(r"^\| (\d+) \| `(P_[A-Z0-9_]+)` \|", text, re.MULTILINE))
    tail = re.search(r"^\| (\d+)\.\. \| +\| `kem\[n\]` then `dkem\[n\]` \|", text, re.MULTILINE)
    assert rows and tail, "the parameter table of docs/architecture.md is not where this test reads it"
    return rows, int(tail.group(1))


# distinct values, none of them a default, so a value in the wrong slot cannot pass
VALUES = dict(mass_kg=6.78e-6, damping_N_s_per_m=0.00085, stiffness_N_per_m=19.1, cubic_stiffness_N_per_m3=126e6,
              quadratic_stiffness_N_per_m2=5.0, quadratic_damping_N_s2_per_m2=1e-3, coulomb_force_N=2e-5,
              coulomb_smoothing_m_per_s=3e-4, kem_rest_N_per_A=0.0123, rest_offset_m=5e-4, resistance_ohm=0.075,
              inductance_H=1.4e-7)


def test_constant_coupling_fills_every_documented_slot():
    rows, first_table = _documented()
    assert set(FIELD_OF) | {"P_COUPLING", "P_TAB_N", "P_TAB_Z0", "P_TAB_DZ"} == set(rows)
    assert sorted(rows.values()) == list(range(first_table))
    p = Model(**paper_mechanics(**VALUES)).pack()
    assert p.dtype == np.float64 and p.shape == (first_table,)
    for name, field in FIELD_OF.items():
        assert p[rows[name]] == VALUES[field], name
    assert p[rows["P_COUPLING"]] == 0.0 and p[rows["P_TAB_N"]] == 0.0


def test_table_coupling_appends_kem_then_its_slope():
    rows, first_table = _documented()
    tab = analytic_table(points=101)
    model = Model(**paper_mechanics(coupling="table", table=tab, rest_offset_m=0.5e-3))
    p = model.pack()
    n = 101
    assert p.shape == (first_table + 2 * n,)
    assert p[rows["P_COUPLING"]] == 1.0 and p[rows["P_TAB_N"]] == n
    assert p[rows["P_TAB_Z0"]] == tab.z0_m and p[rows["P_TAB_DZ"]] == pytest.approx(tab.dz_m, rel=1e-15)
    assert np.array_equal(p[first_table:first_table + n], tab.kem_N_per_A)
    assert np.array_equal(p[first_table + n:], tab.dkem_dz_N_per_A_m)
    # the motion range the table allows, in resonator coordinates z = s - s_rest
    assert model.table_z_range_m == pytest.approx((tab.z_m[0] - 0.5e-3, tab.z_m[-1] - 0.5e-3), rel=1e-12)
