"""`fwnav sweep` estimates its work before it starts: a sweep far beyond a minute is refused with
the estimate (exit 2, one line) unless --allow-long, before the model or the sweep is built."""

from __future__ import annotations

import pytest

import resonator.steady
from fwnav.cli import main
from fwnav.commands.sweep import MAX_SWEEP_S
from resonator.cost import SECONDS_PER_POINT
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
    one = estimate_seconds("hb", 2000, 1, 2, {})
    assert one == pytest.approx(2000 * 2 * SECONDS_PER_POINT["hb"])
    assert estimate_seconds("hb", 2000, 2, 2, {}) == pytest.approx(2 * one)
    assert estimate_seconds("hb", 2000, 1, 2, {"harmonics": 10}) > one
    assert estimate_seconds("time", 2000, 1, 2, {"steps_per_period": 256}) > estimate_seconds("time", 2000, 1, 2, {})
    assert estimate_seconds("hb", 1_000_000, 1, 2, {}) > MAX_SWEEP_S
    # the defaults of the README examples stay far below the limit
    assert estimate_seconds("time", 151, 5, 2, {}) < MAX_SWEEP_S / 10
