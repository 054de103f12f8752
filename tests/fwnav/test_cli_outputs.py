"""Output paths of every command: checked before the work, written whole or not at all, in the
format their extension names; folders created at most one level deep; broken pipes quiet."""

from __future__ import annotations

import errno
import importlib
import io
import json
import os
import sys
from pathlib import Path

import numpy as np
import pytest

from fwnav.cli import EXIT_BROKEN_PIPE, main

R = importlib.import_module("fwnav.reproduce.pipeline")  # the module whose _STEPS the run reads
from fwnav.reproduce import example_data_paths  # noqa: E402
importlib.import_module("fwnav.commands.table")  # binds emfield names at import: before any monkeypatch

SWEEP = ["sweep", "--current-rms", "0.02", "--f-start", "250", "--f-stop", "290", "--points", "3", "-q"]
SIM = ["simulate", "--current-rms", "0.02", "--frequency", "267", "--duration", "0.004", "-q"]
EFF = ["efficiency", "--current-rms", "0.02", "-q"]
COMMANDS = {"sweep": (SWEEP, "--out", ".csv"), "simulate": (SIM, "--out", ".csv"),
            "efficiency": (EFF, "--out", ".json")}


@pytest.fixture
def no_compute(monkeypatch):
    """Fail the test when a command computes anything (its outputs must be refused first)."""
    def boom(*a, **k):
        raise AssertionError("computed before checking the output path")

    for module, name in (("resonator.steady", "sweep"), ("resonator.simulate", "simulate"),
                         ("resonator.power", "power_ledger"), ("emfield", "get_table")):
        monkeypatch.setattr(importlib.import_module(module), name, boom)


def _bad_paths(tmp_path: Path, suffix: str) -> dict[str, str]:
    ro = tmp_path / "readonly"
    ro.mkdir()
    ro.chmod(0o555)
    return {"deep_missing_folder": str(tmp_path / "x" / "y" / "d"), "deep_missing": str(tmp_path / "x" / "y" / f"f{suffix}"),
            "read_only": str(ro / f"f{suffix}")}


ROOT = os.geteuid() == 0
READ_ONLY = pytest.param("read_only", marks=pytest.mark.skipif(ROOT, reason="root writes into read-only folders"))


@pytest.mark.parametrize("command", sorted(COMMANDS))
@pytest.mark.parametrize("which", ["data", "plot"])
@pytest.mark.parametrize("kind", ["deep_missing_folder", "deep_missing", READ_ONLY])
def test_unwritable_output_refused_before_the_work(tmp_path, capsys, no_compute, command, which, kind):
    argv, option, suffix = COMMANDS[command]
    if which == "plot":
        suffix = ".png"
    path = _bad_paths(tmp_path, suffix)[kind]
    assert main(argv + [option, path]) == 2
    err = capsys.readouterr().err
    assert option in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_deprecated_plot_alias_warns_and_keeps_its_checks(tmp_path, capsys, no_compute, command):
    """--plot FILE still works for one release, but a folder is still refused for it (it named a figure
    file): one error line naming --plot, before any work (the deprecation line follows a run only)."""
    argv = COMMANDS[command][0]
    (tmp_path / "a_folder").mkdir()
    assert main(argv + ["--plot", str(tmp_path / "a_folder")]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"fwnav {command}: error: --plot ") and "is a folder" in lines[0]


def test_write_error_after_the_work_is_exit_2_and_leaves_no_file(tmp_path, capsys, monkeypatch):
    out = tmp_path / "s.csv"

    def full_disk(self, target):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(Path, "replace", full_disk)
    assert main(SWEEP + ["--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "--out" in err and "No space left" in err and "Traceback" not in err
    assert not out.exists() and not list(tmp_path.iterdir())  # no temporary file left either


def test_diagnose_refuses_to_overwrite_its_input(tmp_path, capsys):
    data = tmp_path / "ringdown.csv"
    data.write_bytes((example_data_paths()[0].parent / "ringdown.csv").read_bytes())
    before = data.read_bytes()
    assert main(["diagnose", str(data), "--json", str(data)]) == 2
    assert "input" in capsys.readouterr().err
    assert data.read_bytes() == before


def test_sweep_out_creates_at_most_the_last_folder(tmp_path, capsys):
    assert main(SWEEP + ["--out", str(tmp_path / "new" / "s.csv")]) == 0
    assert (tmp_path / "new" / "s.csv").is_file()
    assert main(SWEEP + ["--out", str(tmp_path / "a" / "b" / "s.csv")]) == 2
    assert "does not exist" in capsys.readouterr().err and not (tmp_path / "a").exists()


@pytest.mark.parametrize("command", sorted(COMMANDS) + ["table"])
@pytest.mark.parametrize("suffix,magic", [(".svg", b"<?xml"), (".pdf", b"%PDF"), (".png", b"\x89PNG")])
def test_plot_format_follows_the_extension(tmp_path, command, suffix, magic):
    argv = ["table", "build", "-q"] if command == "table" else COMMANDS[command][0]
    out = tmp_path / f"fig{suffix}"
    assert main(argv + ["--plot", str(out)]) == 0
    assert out.read_bytes().startswith(magic)


def test_plot_unknown_extension_is_refused(tmp_path, capsys):
    assert main(SWEEP + ["--plot", str(tmp_path / "fig.jpeg")]) == 2
    assert ".png or .svg or .pdf" in capsys.readouterr().err


@pytest.mark.parametrize("command", ["sweep", "simulate"])
def test_out_json_writes_json_and_other_extensions_fail(tmp_path, capsys, command):
    argv = COMMANDS[command][0]
    out = tmp_path / "r.json"
    assert main(argv + ["--out", str(out)]) == 0
    doc = json.loads(out.read_text())
    if command == "sweep":
        assert doc["rows"][0]["amplitude_m"] > 0 and doc["rows"][0]["converged"] is True
        assert set(doc["rows"][0]) == set(importlib.import_module("resonator.steady").SWEEP_CSV_COLUMNS)
    else:
        assert len(doc["time_s"]) == len(doc["displacement_m"]) > 10
    assert main(argv + ["--out", str(tmp_path / "r.txt")]) == 2
    assert ".csv or .json" in capsys.readouterr().err


class _ClosedPipe(io.TextIOBase):
    def write(self, s):
        raise BrokenPipeError(errno.EPIPE, "Broken pipe")

    def flush(self):
        raise BrokenPipeError(errno.EPIPE, "Broken pipe")


@pytest.mark.parametrize("argv", [["table", "list"], SWEEP])
def test_broken_pipe_exits_quietly(monkeypatch, capsys, argv):
    monkeypatch.setattr(sys, "stdout", _ClosedPipe())
    assert main(argv) == EXIT_BROKEN_PIPE
    err = capsys.readouterr().err
    assert "Traceback" not in err and "bug" not in err


@pytest.mark.slow
def test_broken_pipe_in_a_real_pipeline(tmp_path):
    import subprocess

    code = (f"import sys; sys.argv=['fwnav','table','list','--cache-dir',{str(tmp_path)!r}]; "
            "from fwnav.cli import main; sys.exit(main())")
    proc = subprocess.run(f"{sys.executable} -c \"{code}\" | head -c 1", shell=True, capture_output=True,
                          text=True, timeout=120)
    assert "Traceback" not in proc.stderr and "bug" not in proc.stderr


# -------------------------------------------------------------------------------------------
# reproduce: the output folder
# -------------------------------------------------------------------------------------------


@pytest.fixture
def quick_steps(monkeypatch):
    """Only the Table 2 step (fast), on a device without data to diagnose."""
    monkeypatch.setattr(R, "_STEPS", tuple((k, fn) for k, fn in R._STEPS if k == "table2"))
    monkeypatch.setattr(R, "_read_measured", lambda ctx: None)


@pytest.mark.parametrize("kind", ["file", "deep_missing", READ_ONLY])
def test_reproduce_unwritable_out_fails_before_any_step(tmp_path, capsys, monkeypatch, kind):
    monkeypatch.setattr(R, "_STEPS", (("table2", lambda ctx: (_ for _ in ()).throw(AssertionError("ran"))),))
    ro = tmp_path / "ro"
    ro.mkdir()
    (ro / "file").write_text("x")
    target = {"file": ro / "file", "deep_missing": ro / "a" / "b", "read_only": ro / "results"}[kind]
    ro.chmod(0o555)
    try:
        assert main(["reproduce", "-q", "--out", str(target)]) == 2
    finally:
        ro.chmod(0o755)
    err = capsys.readouterr().err
    assert "--out" in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_reproduce_interrupted_leaves_the_old_report(tmp_path, capsys, monkeypatch, quick_steps):
    out = tmp_path / "results"
    assert main(["reproduce", "-q", "--out", str(out)]) == 0
    (out / "ringdown.png").write_text("a file of the user's, not fwnav's")
    old_page = (out / "report.html").read_bytes()

    def interrupted(ctx):
        raise KeyboardInterrupt

    monkeypatch.setattr(R, "_STEPS", (("table2", interrupted),))
    assert main(["reproduce", "-q", "--out", str(out)]) == 130
    assert (out / "report.html").read_bytes() == old_page
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results"]
    assert not list(out.glob(".fwnav-building-*"))  # no building folder left
    monkeypatch.undo()
    monkeypatch.setattr(R, "_STEPS", tuple((k, fn) for k, fn in R._STEPS if k == "table2"))
    monkeypatch.setattr(R, "_read_measured", lambda ctx: None)
    assert main(["reproduce", "-q", "--out", str(out)]) == 0
    assert (out / "ringdown.png").read_text() == "a file of the user's, not fwnav's"  # never fwnav's to remove
    assert sorted(p.name for p in out.iterdir()) == [".fwnav-manifest.json", "figures.json", "report.html",
                                                     "ringdown.png", "summary.json"]


def test_reproduce_figures_dir_keeps_png_files(tmp_path, monkeypatch):
    out = tmp_path / "r"
    monkeypatch.setattr(R, "_STEPS", tuple((k, fn) for k, fn in R._STEPS if k in ("fig8",)))
    monkeypatch.setattr(R, "_read_measured", lambda ctx: None)
    assert main(["reproduce", "-q", "--out", str(out), "--figures-dir", "png"]) == 0
    assert (out / "png" / "fig8.png").read_bytes().startswith(b"\x89PNG")
    page = (out / "report.html").read_text()
    assert "data:image/png;base64," in page


def test_simulate_drive_selection(tmp_path, capsys):
    out = tmp_path / "v.csv"
    assert main(["simulate", "--voltage-rms", "0.0045", "--frequency", "267", "--duration", "0.004",
                 "--coupling", "constant", "--out", str(out), "-q"]) == 0
    data = np.loadtxt(out, delimiter=",", skiprows=1)
    assert np.max(np.abs(data[:, 2])) == pytest.approx(0.0045 * np.sqrt(2), rel=1e-3)  # voltage is the drive
    with pytest.raises(SystemExit) as exc:
        main(["simulate", "--voltage-rms", "0.0045", "--current-rms", "0.06", "--frequency", "267",
              "--duration", "0.004"])
    assert exc.value.code == 2 and "not allowed with" in capsys.readouterr().err


def test_reproduce_result_to_dict_and_to_json_text(tmp_path, monkeypatch):
    monkeypatch.setattr(R, "_STEPS", tuple((k, fn) for k, fn in R._STEPS if k == "table2"))
    monkeypatch.setattr(R, "_read_measured", lambda ctx: None)
    result = R.reproduce(R.ReproduceConfig(out_dir=tmp_path / "out"))
    text = result.to_json()
    assert isinstance(text, str)
    doc = json.loads(text)
    assert doc == json.loads(json.dumps(result.to_dict()))
    assert doc["quantities"]["table2.f1_Hz"]["si_value"] == pytest.approx(result.value("table2.f1_Hz"))
    assert doc["run"]["status"] == "complete" and doc["run"]["files"]["html_path"].endswith("report.html")


def test_reproduce_write_error_keeps_the_old_report(tmp_path, capsys, monkeypatch, quick_steps):
    out = tmp_path / "results"
    assert main(["reproduce", "-q", "--out", str(out)]) == 0
    old_page = (out / "report.html").read_bytes()
    report = importlib.import_module("fwnav.report")

    def full_disk(path, text):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(report, "atomic_write_text", full_disk)
    assert main(["reproduce", "-q", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "No space left" in err and "Traceback" not in err
    assert (out / "report.html").read_bytes() == old_page
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results"]
    assert not list(out.glob(".fwnav-building-*"))


def test_ctrl_c_while_the_parser_is_built_is_one_line(capsys, monkeypatch):
    """A Ctrl-C that lands while the command's module is imported (before the command runs) is the
    same one line and exit 130 as one during the run, not a traceback."""
    import fwnav.cli as cli

    def interrupted(command=None):
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, "build_parser", interrupted)
    assert cli.main(["sweep", "--help"]) == 130
    err = capsys.readouterr().err
    assert err.strip() == "fwnav: interrupted" and "Traceback" not in err


def test_ctrl_c_while_the_cli_is_imported_is_one_line(capsys, monkeypatch):
    """The console script imports the CLI (numpy, h5py, numba) under the same guard; importing the
    package alone does not load it."""
    import subprocess
    import types

    from fwnav import _console

    class Interrupting(types.ModuleType):
        def __getattr__(self, name):
            raise KeyboardInterrupt

    monkeypatch.setitem(sys.modules, "fwnav.cli", Interrupting("fwnav.cli"))
    assert _console.main() == 130
    err = capsys.readouterr().err
    assert err.strip() == "fwnav: interrupted" and "Traceback" not in err
    out = subprocess.run([sys.executable, "-c", "import fwnav, sys; print('fwnav.cli' in sys.modules, "
                          "'numpy' in sys.modules, callable(fwnav.main))"], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False", "True"]
