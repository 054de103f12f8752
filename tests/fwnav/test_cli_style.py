"""The CLI as one tool: flags, help, drive plausibility, jumps with evidence, solver settings, progress."""

from __future__ import annotations

import argparse
import importlib
import json
import math

import numpy as np
import pytest

from fwnav import cli
from fwnav.cli import main

SWEEP = ["sweep", "--f-start", "250", "--f-stop", "290", "--points", "3"]


def _subparsers(parser=None, prefix=()):
    parser = parser or cli.build_parser()
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield prefix + (name,), sub
                yield from _subparsers(sub, prefix + (name,))


def _leaves():
    return [(name, p) for name, p in _subparsers()
            if not any(isinstance(a, argparse._SubParsersAction) for a in p._actions)]


def test_every_option_has_help_and_a_readable_default():
    for name, p in _leaves():
        for a in p._actions:
            if a.help == argparse.SUPPRESS or isinstance(a, argparse._HelpAction):
                continue
            assert a.help and a.help.strip(), (name, a.dest)
            if a.default not in (None, False, argparse.SUPPRESS) and a.option_strings:
                assert "default" in a.help, (name, a.dest)
        text = p.format_help()
        assert "(default: (" not in text and "[-0.003" not in text  # no Python tuples as defaults


def test_one_device_flag_and_one_coupling_default():
    couplings = set()
    for name, p in _leaves():
        dests = {a.dest: a for a in p._actions}
        if name[-1] in ("simulate", "sweep", "efficiency", "build", "reproduce", "diagnose"):
            assert "--device" in dests["device"].option_strings, name
        if "coupling" in dests:
            couplings.add(dests["coupling"].default)
    assert couplings == {"table"}


@pytest.mark.parametrize("name", ["sweep", "simulate", "efficiency", "table build", "table list", "reproduce",
                                  "diagnose", "design"])
def test_quiet_after_any_subcommand(name):
    parser = cli.build_parser()
    argv = name.split() + ["-q"]
    required = {"sweep": ["--current-rms", "1", "--f-start", "1", "--f-stop", "2", "--points", "2"],
                "simulate": ["--current-rms", "1", "--frequency", "1", "--duration", "1"],
                "efficiency": ["--current-rms", "1"], "diagnose": ["x.csv"]}
    args = parser.parse_args(argv + required.get(name, []))
    assert args.quiet is True


def test_old_positional_device_still_works(tmp_path, capsys):
    from emfield.device import load_device  # noqa: F401 - the built-in file is the one to copy
    from importlib import resources

    dev = tmp_path / "d.toml"
    dev.write_text(resources.files("emfield").joinpath("data/paper_prototype.toml").read_text(encoding="utf-8"))
    assert main(["efficiency", str(dev), "--current-rms", "0.02", "-q"]) == 0
    assert main(["efficiency", "--device", str(dev), "--current-rms", "0.02", "-q"]) == 0
    assert main(["efficiency", str(dev), "--device", str(tmp_path / "other.toml"), "--current-rms", "0.02"]) == 2
    assert "two device files" in capsys.readouterr().err


def test_current_unit_slip_is_named(capsys):
    assert main(["efficiency", "--current-rms", "60"]) == 2
    err = capsys.readouterr().err
    assert "A/mm²" in err and "60 mA" in err and "--current-rms 0.06" in err
    assert main(["simulate", "--voltage-rms", "48", "--frequency", "267", "--duration", "0.01"]) == 2
    assert "48 mV" in capsys.readouterr().err


def test_heating_and_stroke_warnings_once(capsys):
    assert main(["sweep", "--coupling", "constant", "--current-rms", "0.9", "--f-start", "260", "--f-stop", "280",
                 "--points", "3"]) == 0
    err = capsys.readouterr().err
    assert err.count("temperature rise") == 1 and err.count("exceeds the coil height") == 1
    assert "--coupling table" in err


def test_coarse_linear_grid_reports_no_jump(capsys):
    assert main(SWEEP + ["--current-rms", "0.06", "--coupling", "constant"]) == 0
    assert "jump" not in capsys.readouterr().out


def test_duffing_jumps_are_reported_both_ways(capsys):
    assert main(["sweep", "--current-rms", "0.08", "--cubic-stiffness", "126e6", "--f-start", "250", "--f-stop", "330",
                 "--points", "41", "-q"]) == 0
    out = capsys.readouterr().out
    assert "jump (up, 80 mA)" in out and "jump (down, 80 mA)" in out


def test_tight_tolerance_matches_the_closed_form(tmp_path):
    from resonator.paper import paper_model

    out = tmp_path / "s.json"
    assert main(["sweep", "--coupling", "constant", "--current-rms", "0.05", "--f-start", "240", "--f-stop", "300",
                 "--points", "4", "--direction", "up", "--tol", "1e-8", "--out", str(out), "-q"]) == 0
    m = paper_model()
    rows = json.loads(out.read_text())["rows"]
    for r in rows:
        w = 2 * math.pi * r["frequency_Hz"]
        force = abs(m.kem_rest_N_per_A) * math.sqrt(2) * r["current_rms_A"]
        exact = force / math.hypot(m.stiffness_N_per_m - m.mass_kg * w * w, m.damping_N_s_per_m * w)
        assert r["amplitude_m"] == pytest.approx(exact, rel=1e-6)


def test_hb_settings_are_reachable_and_time_settings_refused(capsys):
    assert main(SWEEP + ["--current-rms", "0.02", "--method", "hb", "--harmonics", "7", "--tol", "1e-10", "-q"]) == 0
    assert main(SWEEP + ["--current-rms", "0.02", "--method", "hb", "--max-cycles", "10"]) == 2
    err = capsys.readouterr().err
    assert "--max-cycles" in err and "max_cycles" not in err


def test_unconverged_points_are_nan_and_exit_3(tmp_path, capsys):
    out = tmp_path / "s.csv"
    code = main(SWEEP + ["--current-rms", "0.02", "--max-cycles", "3", "--tol", "1e-12", "--out", str(out)])
    assert code == 3
    lines = out.read_text().splitlines()
    assert lines[0].endswith(",converged") and all(",nan," in ln and ln.endswith(",0") for ln in lines[1:])
    err = capsys.readouterr().err
    assert err.count("did not converge") == 1 and "--max-cycles" in err
    assert main(SWEEP + ["--current-rms", "0.02", "--max-cycles", "3", "--tol", "1e-12", "--allow-unconverged",
                         "-q"]) == 0


def test_both_methods_stop_with_a_clear_error_when_the_motion_leaves_the_table(capsys):
    errors = {}
    for method in ("time", "hb"):
        code = main(["sweep", "--z-range", "0.3e-3", "0.8e-3", "--current-rms", "0.1", "--f-start", "250",
                     "--f-stop", "290", "--points", "5", "--method", method, "-q"])
        assert code == 2
        errors[method] = capsys.readouterr().err
        assert "left the k_em table" in errors[method] and "--z-range" in errors[method]
        assert "Traceback" not in errors[method] and len(errors[method].strip().splitlines()) == 1
    # one wording for both engines: the same level and sentence (the frequency is where each one failed)
    words = {m: e.split(" Hz: ", 1) for m, e in errors.items()}
    assert words["time"][1] == words["hb"][1]
    assert words["time"][0].rsplit(",", 1)[0] == words["hb"][0].rsplit(",", 1)[0]


def test_table_option_uses_a_table_file(tmp_path, capsys):
    assert main(["table", "build", "--z-range", "-4e-3", "4e-3", "--points", "801", "--cache-dir", str(tmp_path),
                 "--json", str(tmp_path / "t.json"), "-q"]) == 0
    path = json.loads((tmp_path / "t.json").read_text())["path"]
    assert main(SWEEP + ["--current-rms", "0.02", "--table", path, "-q"]) == 0
    assert main(SWEEP + ["--current-rms", "0.02", "--table", str(tmp_path / "none.h5")]) == 2
    assert "no such file" in capsys.readouterr().err


def test_verbose_prints_durations_of_the_steps(capsys):
    assert main(["-v", "efficiency", "--current-rms", "0.02"]) == 0
    err = capsys.readouterr().err
    assert "power ledger: " in err and " s" in err


def test_time_series_advice_names_the_file_and_cli_options(tmp_path, capsys):
    t = np.arange(2000) * 1e-4
    i = 0.05 * np.sin(2 * np.pi * 267 * t)
    z = 1e-5 * np.sin(2 * np.pi * 267 * t - 1.0)
    path = tmp_path / "tone.csv"
    path.write_text("time_s,current_A,displacement_m\n" + "".join(f"{a:.6e},{b:.6e},{c:.6e}\n"
                                                                   for a, b, c in zip(t, i, z)))
    assert main(["diagnose", str(path)]) == 2
    err = capsys.readouterr().err
    assert "initial=Model" not in err and "--device" in err and "tone.csv" in err


@pytest.mark.parametrize("extra,needle", [(["--steps-per-period", "17"], "--steps-per-period"),
                                          (["--harmonics", "40"], "--harmonics"),
                                          (["--tol", "2"], "--tol")])
def test_solver_settings_are_checked_with_their_flag_names(extra, needle, capsys):
    assert main(SWEEP + ["--current-rms", "0.02"] + extra) == 2
    err = capsys.readouterr().err
    assert needle in err and "steps_per_period" not in err


def test_efficiency_table_in_unicode_units(capsys):
    assert main(["efficiency", "--current-rms", "0.02", "-q"]) == 0
    out = capsys.readouterr().out
    assert "µW" in out and "η_e" in out and "ω" in out and "µΩ" in out
    for ascii_unit in (" uW", "[uW]", " um", "uOhm", "mOhm", "omega", "eta_"):
        assert ascii_unit not in out, ascii_unit
