"""The eta_e map of `fwnav design`: the best feasible design per cell, at a cost bounded by what it draws."""

from __future__ import annotations

import tracemalloc

import numpy as np

from fwnav.design.evaluate import DesignTable
from fwnav.design.outputs import MAP_CELLS_MAX, eta_map
from fwnav.design.space import parse_space


def _table(space, ids, rng):
    ids = np.asarray(ids, dtype=np.int64)
    cols = {"design_id": ids, "feasible": rng.random(ids.size) < 0.7, "eta_e": rng.random(ids.size)}
    return DesignTable(cols, "ok", "synthetic")


def test_map_is_the_best_feasible_eta_per_level_pair():
    space = parse_space({"space": {"wire_radius_m": [40e-6, 60e-6, 80e-6], "turns_per_layer": [4, 8],
                                   "layers": [1, 2], "material": ["copper", "aluminium"]},
                         "outputs": {"map_variables": ["wire_radius_m", "turns_per_layer"]}}, "small.toml")
    rng = np.random.default_rng(3)
    t = _table(space, np.arange(space.size), rng)
    grid, xs, ys, binned = eta_map(t, space)
    c = t.columns
    values = {n: np.array([space.levels[n][k] for k in space.decode(c["design_id"])[:, i]])
              for i, n in enumerate(space.levels)}
    want = np.full((len(ys), len(xs)), np.nan)          # the plain double loop over the levels
    for i, y in enumerate(ys):
        for j, x in enumerate(xs):
            sel = c["feasible"] & (values["wire_radius_m"] == x) & (values["turns_per_layer"] == y)
            if sel.any():
                want[i, j] = 100.0 * c["eta_e"][sel].max()
    assert not binned and grid.shape == (2, 3)
    np.testing.assert_array_equal(grid, want)


def test_map_of_ten_thousand_levels_per_axis_stays_small_and_fast():
    space = parse_space({"space": {"wire_radius_m": {"min": 20e-6, "max": 80e-6, "n": 10_000},
                                   "magnet_height_m": {"min": 0.3e-3, "max": 1e-3, "n": 10_000},
                                   "coil_gap_m": {"min": 0.25e-3, "max": 0.4e-3, "n": 10_000}},
                         "outputs": {"map_variables": ["wire_radius_m", "magnet_height_m"]}}, "fine.toml")
    rng = np.random.default_rng(4)
    ids = rng.choice(space.size, 3000, replace=False)
    ids[0] = space.size - 1                      # the last level of every variable lands in the last cell
    t = _table(space, ids, rng)
    t.columns["feasible"][0] = True
    tracemalloc.start()
    try:
        grid, _, _, binned = eta_map(t, space)
        peak_B = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak_B < 4e6  # the level grid itself would be 10_000² cells, 800 MB of float64
    assert binned and grid.shape == (MAP_CELLS_MAX, MAP_CELLS_MAX)
    assert grid[-1, -1] >= 100.0 * t.columns["eta_e"][0]
    feas = t.columns["feasible"]
    assert np.nanmax(grid) == 100.0 * t.columns["eta_e"][feas].max()
    assert np.count_nonzero(np.isfinite(grid)) <= feas.sum()
