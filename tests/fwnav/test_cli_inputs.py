"""`fwnav` on bad inputs (issue 23, input side): one error line and exit 2, warnings as `warning:` lines
on stderr, the headline gain in the declared units, no advice naming options a command lacks."""

from __future__ import annotations

import math
import os
import warnings

import pytest

from fwnav import cli
from fwnav.cli import main


def test_diagnose_dev_zero_exits_2_at_once(capsys):
    if not os.path.exists("/dev/zero"):
        pytest.skip("no /dev/zero on this system")
    assert main(["diagnose", "/dev/zero"]) == 2
    err = capsys.readouterr().err
    assert err.strip() == "fwnav diagnose: error: /dev/zero: is not a regular file (a device, pipe or socket); " \
                          "expected a CSV data file"


def test_diagnose_the_same_file_twice_exits_2(tmp_path, capsys):
    p = tmp_path / "s.csv"
    p.write_text("frequency_Hz,current_rms_A,amplitude_m\n" + "".join(f"{200 + i},0.02,{1e-6 * (1 + i)}\n"
                                                                      for i in range(6)))
    assert main(["diagnose", str(p), str(p)]) == 2
    assert "the same file is given twice" in capsys.readouterr().err


def test_library_warnings_are_one_warning_line_on_stderr(monkeypatch, capsys):
    from fwnav.commands import efficiency
    from emfield.errors import TableWarning

    def run(args):
        for _ in range(2):          # the same warning twice is said once
            warnings.warn("the rest offset is near the edge of the table", TableWarning, stacklevel=1)
        print("result")
        return 0

    monkeypatch.setattr(efficiency, "run", run)
    assert main(["efficiency", "--current-rms", "0.02"]) == 0
    cap = capsys.readouterr()
    assert cap.out == "result\n"
    assert cap.err.splitlines() == ["warning: the rest offset is near the edge of the table"]
    assert warnings.showwarning is not cli._show_warning          # restored after the command


def test_headline_gain_in_declared_units():
    from resonator.diagnosis.common.parameters import gain_per_mass_unit

    unit = gain_per_mass_unit
    assert unit("N/A", "current_rms_A") == "N/(A·kg)"                       # SI: N/(A·kg)
    assert unit("N/A", "current_rms_A", response_unit="V") == "V/(s²·A)"
    assert unit("N/A", "current_rms_A", drive_unit="V") == "m/(s²·V)"
    assert unit("N/A", "current_rms_A", response_unit="V", drive_unit="V") == "1/s² (V of response per V of drive)"
    assert unit("1", "force_peak_N", response_unit="strain") == "strain/(s²·N)"


@pytest.mark.slow
def test_diagnose_in_sensor_units_prints_no_si_gain(tmp_path, capsys):
    import numpy as np

    # the linear prototype in closed form, two levels up and down, 1 % seeded noise, both in "V"
    m, k, r, kem = 6.78e-6, 19.1, 0.00085, 4.18911e-3
    rng = np.random.default_rng(3)
    rows = []
    for level in (0.02, 0.04):
        for way, f in (("up", np.linspace(200, 350, 31)), ("down", np.linspace(350, 200, 31))):
            w = 2 * np.pi * f
            a = kem * level * math.sqrt(2) / np.hypot(k - m * w * w, r * w) * (1 + 0.01 * rng.standard_normal(f.size))
            rows += [f"{x:.9g},{level},{y:.9g},{way}" for x, y in zip(f, a)]
    p = tmp_path / "v.csv"
    p.write_text("# response_unit = V\n# drive_unit = V\nfrequency_Hz,current_rms_A,amplitude_m,sweep\n"
                 + "\n".join(rows) + "\n")
    assert main(["-q", "diagnose", str(p)]) == 0
    out = capsys.readouterr().out
    assert "N/(A·kg)" not in out and "mN/A" not in out
    assert "fitted drive gain per unit mass:" in out and "1/s² (V of response per V of drive)" in out


def test_power_ledger_without_steady_state_names_no_missing_option():
    from resonator.model import Model
    from resonator.power import power_ledger

    from emfield.errors import InputError

    m = Model(mass_kg=6.78e-6, stiffness_N_per_m=19.1, damping_N_s_per_m=0.00085, kem_rest_N_per_A=-4.19e-3)
    with pytest.raises(InputError) as err:
        power_ledger(m, 0.02, 1e9)
    text = str(err.value)
    tau = 2 * 6.78e-6 / 0.00085
    assert "max_cycles" not in text and f"2 m/R_eq = {tau:.3g} s, {tau * 1e9:.3g} drive periods" in text
    assert f"natural frequency {math.sqrt(19.1 / 6.78e-6) / (2 * math.pi):.4g} Hz" in text
