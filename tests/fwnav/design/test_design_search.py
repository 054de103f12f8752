"""fwnav.design search, Dask engine and outputs: grid vs NSGA-II, resume, worker-count independence."""

from __future__ import annotations

import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import emfield
from fwnav.design.csvfile import read_csv, write_csv
from fwnav.design.outputs import choose_best, write_best_toml
from fwnav.design.search import hypervolume, objective_values, search
from fwnav.design.space import SpaceError, parse_space

SMALL = {
    "fixed": {"rest_offset_m": "peak"},
    "space": {"magnet_height_m": [0.3e-3, 0.5e-3, 0.7e-3, 1.0e-3], "wire_radius_m": [30e-6, 40e-6, 60e-6, 80e-6],
              "turns_per_layer": [2, 4, 8, 12], "layers": [1, 2, 3], "material": ["copper", "aluminium"]},
    "constraints": {"actuator_mass_kg_max": 14e-6, "kem_stroke_fraction_min": 0.9},
    "search": {"chunk_size": 100, "population": 40, "generations": 30, "seed": 7},
}


def _same(a, b):
    for k in a.columns:
        x, y = a.columns[k], b.columns[k]
        assert x.dtype == y.dtype, k
        if x.dtype == object:
            assert list(x) == list(y), k
        else:
            assert np.array_equal(x, y, equal_nan=x.dtype.kind == "f"), k


def test_grid_and_nsga2_fronts_agree_within_one_percent(tmp_path):
    space = parse_space(SMALL)
    grid = search(space, tmp_path / "g", "grid", workers=0)
    ns = search(space, tmp_path / "n", "nsga2", workers=0)
    assert len(grid.designs) == space.size == 384
    assert len(ns.designs) < space.size  # it searched, it did not enumerate
    ref = np.array([0.0, space.constraints.actuator_mass_kg_max])
    hv_grid = hypervolume(objective_values(grid.designs, "eta_e")[grid.front], ref)
    hv_ns = hypervolume(objective_values(ns.designs, "eta_e")[ns.front], ref)
    assert hv_grid > 0
    assert hv_ns >= 0.99 * hv_grid
    assert np.max(ns.designs.columns["eta_e"][ns.front]) >= 0.99 * np.max(grid.designs.columns["eta_e"][grid.front])
    # the same design ids carry the same numbers in both runs
    common = np.intersect1d(grid.designs.columns["design_id"], ns.designs.columns["design_id"])
    gi = np.searchsorted(grid.designs.columns["design_id"], common)
    ni = np.searchsorted(ns.designs.columns["design_id"], common)
    assert np.array_equal(grid.designs.columns["eta_e"][gi], ns.designs.columns["eta_e"][ni], equal_nan=True)


def test_csv_round_trip_is_exact_and_best_toml_is_a_device(tmp_path):
    space = parse_space(SMALL)
    res = search(space, tmp_path, "grid", workers=0)
    back, _ = read_csv(write_csv(res.designs, tmp_path / "designs.csv"))
    _same(res.designs, back)
    chosen = choose_best(res, space)
    row = {k: v[0] for k, v in chosen.best.columns.items()}
    assert row["eta_e"] == np.max(res.designs.columns["eta_e"][res.designs.columns["feasible"]])
    device = emfield.load_device(write_best_toml(chosen, space, tmp_path))
    assert emfield.coil_resistance_ohm(device.coil) == pytest.approx(row["resistance_ohm"], rel=1e-12)
    assert device.mechanics.stiffness_N_per_m == row["stiffness_N_per_m"]
    assert device.mechanics.rest_offset_m == row["rest_offset_m"]
    k = emfield.compute_coupling(device, [row["rest_offset_m"]], "per_turn", 1).kem_N_per_A[0]
    assert k == pytest.approx(row["kem_rest_N_per_A"], rel=1e-9)


def test_store_of_another_space_is_refused(tmp_path):
    search(parse_space(SMALL), tmp_path, "grid", workers=0)
    other = dict(SMALL, target={"amplitude_m": 50e-6})
    with pytest.raises(SpaceError, match="another design space"):
        search(parse_space(other), tmp_path, "grid", workers=0)


# The run kills itself (SIGKILL: no clean-up) right after its third chunk, so the kill falls in the
# middle of the run however loaded the machine is; a parent polling for chunks could be too late.
_KILL_SCRIPT = """
import os, signal, sys
from fwnav.design.run import Engine
from fwnav.design.search import search
from fwnav.design.space import parse_space
store = Engine._store
def store_then_die(self, *a, **k):
    store(self, *a, **k)
    if self._seq == 3:
        os.kill(os.getpid(), signal.SIGKILL)
Engine._store = store_then_die
space = parse_space({space!r})
search(space, sys.argv[1], "grid", workers=0)
"""


@pytest.mark.slow
def test_resume_after_a_killed_run(tmp_path):
    big = dict(SMALL, space=dict(SMALL["space"], magnet_diameter_m=[1.0e-3, 1.25e-3, 1.5e-3],
                                 turns_per_layer=[2, 4, 8, 12, 16, 24, 32, 48]),
               search=dict(SMALL["search"], chunk_size=20, quadrature=3))
    space = parse_space(big)
    run_dir = tmp_path / "killed"
    script = tmp_path / "run.py"
    script.write_text(_KILL_SCRIPT.format(space=big), encoding="utf-8")
    proc = subprocess.run([sys.executable, str(script), str(run_dir)], timeout=600)
    assert proc.returncode == -signal.SIGKILL
    done = len(list((run_dir / "chunks").glob("chunk_*.csv")))
    assert done == 3 < space.size // 20, "the run was not interrupted in the middle"
    resumed = search(space, run_dir, "grid", workers=0)
    assert resumed.reused == done * 20
    assert resumed.evaluated == space.size - done * 20
    fresh = search(space, tmp_path / "fresh", "grid", workers=0)
    _same(resumed.designs, fresh.designs)


@pytest.mark.slow
def test_bit_identical_on_one_and_two_workers_of_a_real_scheduler(tmp_path):
    from distributed import LocalCluster

    space = parse_space(SMALL)
    tables = []
    for n in (1, 2):
        with LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                          scheduler_kwargs={"dashboard": False}) as cluster:
            res = search(space, tmp_path / f"w{n}", "grid", scheduler=cluster.scheduler_address)
            tables.append(res.designs)
            assert res.evaluated == space.size
    _same(tables[0], tables[1])
    names = [sorted(p.name for p in (tmp_path / f"w{n}" / "chunks").glob("*.csv")) for n in (1, 2)]
    assert len(names[0]) == len(names[1]) == 4
    a = (tmp_path / "w1" / "designs.csv")
    write_csv(tables[0], a)
    b = (tmp_path / "w2" / "designs.csv")
    write_csv(tables[1], b)
    assert Path(a).read_bytes() == Path(b).read_bytes()
