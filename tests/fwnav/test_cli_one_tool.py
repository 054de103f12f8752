"""Issue 20 items 3, 7, 8, 10: the CLI as one tool.

One output convention (``--out PATH``: the extension names the format, a folder gets the full set,
``-`` is stdout; the old flags warn), one meaning of ``--method``, a mistyped flag named with the
closest one, ``-q``/``-v`` after every subcommand, and ``fwnav design`` quiet, in-process on a small
machine, with the user's device as its baseline and its SPACE file checked like a device file.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np
import pytest

from fwnav import cli
from fwnav.cli import main

REPO = Path(__file__).resolve().parents[2]
BIG_MAGNET = REPO / "examples" / "devices" / "big_magnet.toml"
SIM = ["simulate", "--current-rms", "0.02", "--frequency", "267", "--duration", "0.004", "-q"]
EFF = ["efficiency", "--current-rms", "0.02", "-q"]


def _leaves():
    parser = cli.build_parser()
    todo = [((), parser)]
    while todo:
        name, p = todo.pop()
        subs = [a for a in p._actions if isinstance(a, argparse._SubParsersAction)]
        if not subs:
            yield name, p
        for s in subs:
            todo.extend(((*name, k), v) for k, v in s.choices.items())


# -- item 8: flags -------------------------------------------------------------------------------

@pytest.mark.parametrize("argv,typo,meant", [
    (["sweep", "--current-rms", "0.02", "--f-start", "250", "--f-stop", "290", "--points", "3", "--metod", "hb"],
     "--metod", "--method"),
    (["design", "--worker", "0"], "--worker", "--workers"),
    (["table", "build", "--kem-modle", "per_turn"], "--kem-modle", "--kem-model"),
])
def test_mistyped_flag_is_one_line_with_the_closest_flag(capsys, argv, typo, meant):
    with pytest.raises(SystemExit) as ex:
        main(argv)
    assert ex.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"unrecognized argument {typo}; did you mean {meant}?" in err[0]


def test_no_abbreviated_flags(capsys):
    """allow_abbrev=False: `--dur` is not silently `--duration`."""
    with pytest.raises(SystemExit) as ex:
        main(["simulate", "--current-rms", "0.02", "--frequency", "267", "--dur", "0.004"])
    assert ex.value.code == 2 and "--dur" in capsys.readouterr().err


def test_quiet_and_verbose_after_every_subcommand_and_in_its_help():
    for name, p in _leaves():
        flags = {o for a in p._actions for o in a.option_strings}
        assert {"-q", "--quiet", "-v", "--verbose"} <= flags, name
        assert "--quiet" in p.format_help(), name


# -- item 7: one meaning of --method, one output convention --------------------------------------

def test_method_means_the_solution_method_only():
    """--method is shown only where it chooses the solution method (sweep: time | hb); elsewhere the
    old spelling is hidden and deprecated (simulate --integrator, design --search, table --kem-model)."""
    shown = {}
    for name, p in _leaves():
        for a in p._actions:
            if "--method" in a.option_strings and a.help is not argparse.SUPPRESS:
                shown[name] = tuple(a.choices)
    assert shown == {("sweep",): ("time", "hb")}


@pytest.mark.parametrize("argv,new_dest,value,line", [
    (["simulate", "--current-rms", "1", "--frequency", "1", "--duration", "1", "--method", "dopri5"],
     "integrator", "dopri5", "warning: --method dopri5 is deprecated, use --integrator dopri5"),
    (["design", "--method", "nsga2"], "search", "nsga2", "warning: --method nsga2 is deprecated, use --search nsga2"),
    (["table", "build", "--method", "sliding_average"], "kem_model", "sliding_average",
     "warning: --method sliding_average is deprecated, use --kem-model sliding_average"),
])
def test_old_method_spellings_still_work_with_one_warning(argv, new_dest, value, line):
    from fwnav.commands._out import DEPRECATED

    args = cli.build_parser().parse_args(argv)
    assert getattr(args, new_dest) == value and getattr(args, DEPRECATED) == [line]


@pytest.mark.slow   # renders the figure (matplotlib): ~3 s
def test_out_folder_gets_the_full_set_through_the_manifest(tmp_path, capsys):
    d = tmp_path / "sim"
    d.mkdir()
    (d / "notes.txt").write_text("mine")
    assert main([*SIM, "--out", str(d)]) == 0
    names = {p.name for p in d.iterdir()}
    assert {"simulate.csv", "simulate.png", ".fwnav-manifest.json", "notes.txt"} <= names
    manifest = json.loads((d / ".fwnav-manifest.json").read_text())
    assert manifest["writers"]["simulate"] == ["simulate.csv", "simulate.png"]
    before = (d / "simulate.csv").stat().st_mtime_ns
    assert main([*SIM, "--out", str(d)]) == 0              # fwnav's own files replaced, the user's kept
    assert (d / "notes.txt").read_text() == "mine" and (d / "simulate.csv").stat().st_mtime_ns >= before


def test_out_folder_refuses_a_user_file_on_its_names_before_the_work(tmp_path, capsys, monkeypatch):
    import importlib

    d = tmp_path / "eff"
    d.mkdir()
    (d / "efficiency.json").write_text("{}")
    monkeypatch.setattr(importlib.import_module("resonator.power"), "power_ledger",
                        lambda *a, **k: pytest.fail("computed before the check"))
    assert main([*EFF, "--out", str(d)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "efficiency.json exists there and was not written by fwnav" in err[0]
    assert (d / "efficiency.json").read_text() == "{}"


def test_out_dash_is_the_data_on_stdout_and_the_lines_on_stderr(capsys):
    assert main([*EFF, "--out", "-"]) == 0
    cap = capsys.readouterr()
    doc = json.loads(cap.out)                        # stdout is the ledger and nothing else
    assert math.isclose(doc["frequency_Hz"], 266.7567, rel_tol=1e-4)
    assert "Bond Graph power ledger" in cap.err


def test_out_extension_names_the_format_and_the_alias_warns(tmp_path, capsys):
    csv, js = tmp_path / "s.csv", tmp_path / "s.json"
    assert main([*SIM, "--out", str(csv), "--out", str(js)]) == 0
    data = np.loadtxt(csv, delimiter=",", skiprows=1)
    doc = json.loads(js.read_text())
    np.testing.assert_allclose(data[:, 0], doc["time_s"], rtol=1e-10, atol=0)   # one series, two formats
    assert main([*EFF, "--json", str(tmp_path / "l.json")]) == 0
    err = capsys.readouterr().err
    assert err.count("warning: --json is deprecated, use --out FILE.json") == 1
    assert json.loads((tmp_path / "l.json").read_text())["success"] is True


@pytest.mark.parametrize("argv", [[*SIM, "--out", "x.txt"], [*EFF, "--out", "-", "--out", "-"],
                                  ["reproduce", "--out", "r.json"], ["design", "--out", "-"]])
def test_out_forms_a_command_cannot_write_are_one_line_exit_2(tmp_path, capsys, monkeypatch, argv):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--out" in err[0]


# -- item 10 and item 3: design ------------------------------------------------------------------

def test_design_default_is_in_process_on_a_small_machine_or_space():
    from fwnav.design.run import SMALL_SPACE_DESIGNS, default_workers

    assert default_workers(18144, cores=2) == 0            # 2 cores: in-process whatever the space
    assert default_workers(10 ** 9, cores=2) == 0
    assert default_workers(SMALL_SPACE_DESIGNS, cores=16) == 0   # small space: workers cost more than they save
    assert default_workers(SMALL_SPACE_DESIGNS + 1, cores=16) == 16
    help_text = cli.build_parser("design")._subparsers._group_actions[0].choices["design"].format_help()
    assert "0 on a machine of at" in " ".join(help_text.split()) and "--dashboard" in help_text


def test_design_progress_moves_per_kernel_batch():
    from fwnav.design.evaluate import KERNEL_BATCH, evaluate_ids
    from fwnav.design.space import parse_space

    space = parse_space({"space": {"turns_per_layer": list(range(1, 41)), "layers": [1, 2, 3, 4, 5, 6, 7, 8]},
                         "search": {"chunk_size": 2000}})
    ticks = []
    table = evaluate_ids(space, np.arange(space.size), on_batch=ticks.append)
    assert sum(ticks) == space.size == len(table) and len(ticks) == math.ceil(space.size / KERNEL_BATCH) > 1


@pytest.mark.parametrize("text,where,hint", [
    ("[fixed]\nwire_radius_m = 40e-3\n", "[fixed] wire_radius_m", "40 µm"),
    ("[space]\nwire_radius_m = [40, 60]\n", "[space] wire_radius_m[0]", "did you mean 40e-6, 40 µm?"),
    ("[space]\nwire_radius_m = [40e-6, 2e-3]\n", "[space] wire_radius_m[1]", "2 µm"),
])
def test_space_file_unit_slips_refused_up_front(tmp_path, capsys, text, where, hint):
    space = tmp_path / "s.toml"
    space.write_text(text)
    assert main(["design", str(space), "--out", str(tmp_path / "d")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"{space}: {where}:" in err[0] and hint in err[0]
    assert not (tmp_path / "d").exists()


def test_device_baseline_is_the_device_evaluated_by_the_closed_forms():
    """--device: the baseline row is the user's device: its masses by hand and eta_e = beta/(beta + R_m)
    with its own k_em at rest (emfield's per-turn table at the device's rest offset)."""
    from emfield import get_table, load_device
    from emfield.winding import winding_wire_length_m
    from fwnav.design.outputs import prototype_row
    from fwnav.design.space import default_space

    space = default_space()
    dev = load_device(BIG_MAGNET)
    row = {k: v[0] for k, v in prototype_row(space, dev).columns.items()}
    m, c = dev.magnet, dev.coil
    magnet_mass = space.levels["magnet_density_kg_per_m3"][0] * math.pi * (m.diameter_m / 2) ** 2 * m.height_m
    length = winding_wire_length_m(c.first_turn_radius_m, c.pitch_m, c.turns_per_layer, c.layers)
    coil_mass = 8960.0 * math.pi * c.wire_radius_m ** 2 * length
    assert math.isclose(row["magnet_mass_kg"], magnet_mass, rel_tol=1e-12)
    assert math.isclose(row["coil_mass_kg"], coil_mass, rel_tol=1e-3)   # copper 8.96 g/cm³
    assert row["turns"] == 40 and row["rest_offset_m"] == dev.mechanics.rest_offset_m
    kem = get_table(dev, quadrature=1).kem_at(dev.mechanics.rest_offset_m)
    assert math.isclose(row["kem_rest_N_per_A"], kem, rel_tol=1e-6)
    beta = kem ** 2 / row["resistance_ohm"]
    r_m = space.target.mechanical_damping_N_s_per_m
    assert math.isclose(row["eta_e"], beta / (beta + r_m), rel_tol=1e-12)


@pytest.mark.slow   # a real design run with figures (~10 s)
def test_quiet_design_with_a_device_is_at_most_5_lines_and_names_the_device(tmp_path):
    import subprocess
    import sys

    space = tmp_path / "s.toml"
    space.write_text("[space]\nturns_per_layer = [4, 8, 12]\nwire_radius_m = [30e-6, 60e-6]\n")
    fwnav = str(Path(sys.executable).parent / "fwnav")
    run = subprocess.run([fwnav, "-q", "design", str(space), "--device", str(BIG_MAGNET), "--out", str(tmp_path / "d")],
                         capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr
    lines = run.stdout.strip().splitlines()
    assert len(lines) <= 5 and run.stderr == ""
    assert lines[1].startswith(f"{BIG_MAGNET} as a design: ") and "paper prototype" not in run.stdout
    html = (tmp_path / "d" / "design.html").read_text()
    assert "turns: 40 -&gt;" in html and "magnet diameter: 3 -&gt; 1.5 mm" in html   # what changed, from the device


@pytest.mark.slow   # starts a local Dask cluster (~10-20 s)
def test_dask_cluster_in_its_own_session_gives_the_in_process_bits(tmp_path):
    """The cluster process of fwnav.design._cluster, smaller Dask tasks than chunks: the same rows."""
    from fwnav.design.search import search
    from fwnav.design.space import parse_space

    space = parse_space({"space": {"turns_per_layer": list(range(1, 31)), "layers": [1, 2, 3, 4],
                                   "wire_radius_m": [30e-6, 60e-6]}, "search": {"chunk_size": 2000}})
    local = search(space, tmp_path / "a", "grid", workers=0)
    dask = search(space, tmp_path / "b", "grid", workers=2, quiet=True)
    assert dask.workers == 2 and len(list((tmp_path / "b" / "chunks").glob("chunk_*.csv"))) == 1   # 240 < 512
    for k, v in local.designs.columns.items():
        if v.dtype == object:
            assert list(v) == list(dask.designs.columns[k]), k
        else:
            np.testing.assert_array_equal(v, dask.designs.columns[k], err_msg=k)
