"""`fwnav simulate`, `fwnav sweep`, `fwnav efficiency`: CSV schemas, output, exit codes."""

import json

import numpy as np
import pytest

from fwnav.cli import main


def test_simulate_writes_csv(tmp_path, capsys):
    out = tmp_path / "sim.csv"
    rc = main(["simulate", "--current-rms", "0.06", "--frequency", "267", "--duration", "0.01",
               "--out", str(out)])
    assert rc == 0
    lines = out.read_text().splitlines()
    assert lines[0] == "time_s,current_A,voltage_V,displacement_m"
    data = np.loadtxt(out, delimiter=",", skiprows=1)
    assert data.shape[1] == 4 and data[-1, 0] == pytest.approx(0.01, rel=1e-3)
    assert np.max(np.abs(data[:, 1])) == pytest.approx(0.06 * np.sqrt(2), rel=1e-3)
    assert np.max(np.abs(data[:, 3])) > 1e-6


@pytest.mark.parametrize("extra, periodic", [
    (["--duration", "0.3"], True),   # linear, 30 decay times: steady
    (["--duration", "0.1", "--cubic-stiffness", "1e20"], False),  # chaotic after ~40 ms
])
def test_simulate_says_when_the_tail_is_not_a_steady_state(extra, periodic, capsys):
    rc = main(["simulate", "--current-rms", "0.02", "--frequency", "268", "--coupling", "constant", *extra])
    assert rc == 0
    captured = capsys.readouterr()
    assert "amplitude over the last tenth" in captured.out
    assert ("not periodic at the drive period" in captured.err) is not periodic


def test_simulate_voltage_drive_constant_coupling(tmp_path):
    out = tmp_path / "v.csv"
    rc = main(["simulate", "--voltage-rms", "0.0045", "--frequency", "267",
               "--duration", "0.005", "--coupling", "constant", "--method", "dopri5", "--out", str(out)])
    assert rc == 0
    data = np.loadtxt(out, delimiter=",", skiprows=1)
    assert np.max(np.abs(data[:, 2])) == pytest.approx(0.0045 * np.sqrt(2), rel=1e-3)


@pytest.mark.parametrize("method", ["time", "hb"])
def test_sweep_writes_measured_schema(tmp_path, capsys, method):
    out = tmp_path / "sweep.csv"
    rc = main(["sweep", "--current-rms", "0.02", "0.08", "--f-start", "250", "--f-stop", "330", "--points", "41",
               "--direction", "both", "--cubic-stiffness", "126e6", "--method", method, "--out", str(out)])
    assert rc == 0
    lines = out.read_text().splitlines()
    assert lines[0] == "frequency_Hz,current_rms_A,amplitude_m,sweep,phase_rad,offset_m,converged"
    assert len(lines) == 1 + 2 * 2 * 41
    text = capsys.readouterr().out
    assert "jump (up, 80 mA)" in text and "jump (down, 80 mA)" in text


def test_efficiency_table_and_json(tmp_path, capsys):
    js = tmp_path / "e.json"
    rc = main(["efficiency", "--current-rms", "0.06", "--json", str(js)])
    assert rc == 0
    text = capsys.readouterr().out
    assert "R_eq" in text and "closure residual" in text and "η_e" in text
    d = json.loads(js.read_text())
    assert d["closure_residual"] < 1e-6 and 0 < d["eta_e"] < 1
    assert d["joule_share"] + d["mechanical_share"] == pytest.approx(1.0)


@pytest.mark.parametrize("argv,needle", [
    (["simulate", "--frequency", "267", "--duration", "0.01"], "--current-rms"),
    (["simulate", "--current-rms", "0.06", "--frequency", "-1", "--duration", "0.01"], "frequency"),
    (["sweep", "--current-rms", "0.02", "--f-start", "300", "--f-stop", "200", "--points", "5"], "f-start"),
    (["simulate", "no_such_device.toml", "--current-rms", "0.06", "--frequency", "267", "--duration", "0.01"],
     "no_such_device"),
    (["simulate", "--current-rms", "0.5", "--frequency", "267", "--duration", "0.05", "--cubic-stiffness", "-5e8"],
     "diverged"),
])
def test_bad_input_exit_2(argv, needle, capsys):
    try:
        code = main(argv)
    except SystemExit as exc:  # usage errors (a missing drive, a negative frequency) come from argparse
        code = exc.code
    assert code == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err


@pytest.mark.parametrize("argv", [
    ["simulate", "--frequency", "abc", "--duration", "1"],
    ["sweep", "--f-start", "1"],
    ["efficiency"],
    ["table", "build", "--points", "x"],
    ["table"],
])
def test_usage_errors_are_one_line_exit_2(argv, capsys):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    err = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert len(err) == 1 and err[0].startswith("fwnav ") and "error:" in err[0] and "--help" in err[0]


def test_help_has_one_line_example(capsys):
    for cmd in (["simulate"], ["sweep"], ["efficiency"], ["table"], ["table", "build"]):
        with pytest.raises(SystemExit):
            main(cmd + ["--help"])
        out = capsys.readouterr().out
        assert sum(line.startswith("example: fwnav ") for line in out.splitlines()) == 1, cmd


def test_numerical_failure_advice_names_options_that_exist():
    """The library's advice for an unstable step names its arguments; the CLI names its options."""
    from emfield.errors import InputError
    from fwnav.commands._common import cli_advice
    from fwnav.commands.simulate import API_ADVICE
    from resonator import layout
    from resonator.model import Model
    from resonator.simulate import divergence_message

    model = Model(mass_kg=6.78e-6, stiffness_N_per_m=19.1, damping_N_s_per_m=0.00085, coupling="constant",
                  kem_rest_N_per_A=-0.0042, resistance_ohm=0.075)
    with pytest.raises(InputError) as err:
        with cli_advice(API_ADVICE):
            raise InputError("simulate: " + divergence_message(layout.ST_NONFINITE, 0.1, model))
    text = str(err.value)
    assert "numerical" in text or "non-finite" in text
    assert "--steps-per-period" in text and "--integrator dopri5" in text and "method='" not in text


def test_efficiency_far_below_resonance(capsys):
    """1 Hz is 267 natural periods per drive period: the ledger's step follows the natural period, so
    the quasi-static amplitude F/k is reported (not 'left the k_em table')."""
    import math
    import re

    rc = main(["efficiency", "--current-rms", "0.02", "--frequency", "1", "--coupling", "constant", "-q"])
    assert rc == 0
    out = capsys.readouterr().out
    amplitude_um = float(re.search(r"amplitude ([0-9.]+) µm", out).group(1))
    from emfield import paper_prototype
    mech = paper_prototype().mechanics
    assert amplitude_um == pytest.approx(4.19e-3 * math.sqrt(2) * 0.02 / mech.stiffness_N_per_m * 1e6, rel=5e-3)
