"""`fwnav sweep` estimates its work before it starts: a sweep far beyond a minute is refused with
the estimate (exit 2, one line) unless --allow-long, before the model or the sweep is built."""

from __future__ import annotations

import pytest

import resonator.steady
from fwnav.cli import main
from fwnav.commands.sweep import MAX_SWEEP_S
from resonator.cost import sweep_seconds as estimate_seconds

BASE = ["sweep", "--current-rms", "0.02", "--f-start", "200", "--f-stop", "350"]


@pytest.mark.parametrize("method", ["hb", "time"])
def test_a_huge_sweep_is_refused_before_any_work(method, capsys, monkeypatch):
    def no_sweep(*a, **k):
        raise AssertionError("the sweep started")

    monkeypatch.setattr(resonator.steady, "sweep", no_sweep)
    assert main([*BASE, "--method", method, "--points", "1e6"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "Traceback" not in err[0]
    assert "would take long" in err[0] and "--allow-long" in err[0] and "1000000 frequencies" in err[0]


def test_the_estimate_scales_with_the_work():
    # the documented cost model (resonator.cost): 100 µs a point for hb, 500 µs for time, rounded up from
    # measurements; the hb Newton system grows with the harmonics squared, the time engine with its steps
    one = estimate_seconds("hb", 2000, 1, 2, {})
    assert one == pytest.approx(2000 * 2 * 100e-6, rel=1e-12)
    assert estimate_seconds("time", 2000, 1, 2, {}) == pytest.approx(2000 * 2 * 500e-6, rel=1e-12)
    assert estimate_seconds("hb", 2000, 2, 2, {}) == pytest.approx(2 * one, rel=1e-12)
    assert estimate_seconds("hb", 2000, 1, 2, {"harmonics": 10}) == pytest.approx(one * (10 / 5) ** 2, rel=1e-12)
    assert estimate_seconds("hb", 2000, 1, 2, {"harmonics": 3}) == pytest.approx(one, rel=1e-12)  # never below
    assert estimate_seconds("time", 2000, 1, 2, {"steps_per_period": 128}) == pytest.approx(
        2 * estimate_seconds("time", 2000, 1, 2, {}), rel=1e-12)
    assert estimate_seconds("hb", 1_000_000, 1, 2, {}) > MAX_SWEEP_S
    # the defaults of the README examples stay far below the limit
    assert estimate_seconds("time", 151, 5, 2, {}) < MAX_SWEEP_S / 10


@pytest.mark.slow
@pytest.mark.parametrize("method,points", [("hb", 400), ("time", 60)])
def test_the_estimate_is_conservative_against_a_timed_sweep(method, points):
    """The estimate is an upper bound of a real, warm sweep of the paper mechanics (a k_em table in the loop)."""
    import math
    import time

    import numpy as np

    from _resonator_helpers import analytic_table, paper_mechanics
    from resonator.model import Model

    model = Model(**paper_mechanics(coupling="table", table=analytic_table(), rest_offset_m=0.5e-3))
    f = np.linspace(200.0, 350.0, points)
    resonator.steady.sweep(model, f[:5], [0.02], "up", method=method)        # compile / load the kernels
    took = math.inf
    for _ in range(3):      # the best of three: a loaded machine only ever adds time
        t0 = time.perf_counter()
        res = resonator.steady.sweep(model, f, [0.02], "both", method=method)
        took = min(took, time.perf_counter() - t0)
    assert res.status == "ok"
    assert took <= estimate_seconds(method, points, 1, 2, {})
