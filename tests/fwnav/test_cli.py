"""The `fwnav` command line as a user meets it: help with examples, version, exit codes, verbosity.

Help, version and usage errors run the real console entry point in a subprocess (real exit codes);
the verbosity and internal-error checks run :func:`fwnav.cli.main` in-process on a short
reproduce (only the Table 2 step), so they cost well under a second.
"""

from __future__ import annotations

import importlib
import argparse
import shutil
import subprocess
import sys

import pytest

from fwnav import cli
R = importlib.import_module("fwnav.reproduce.pipeline")  # the module whose _STEPS the run reads

EXIT_OK, EXIT_INTERNAL, EXIT_INPUT = 0, 1, 2


def _fwnav(*args: str) -> subprocess.CompletedProcess:
    exe = shutil.which("fwnav")
    cmd = [exe, *args] if exe else [sys.executable, "-m", "fwnav.cli", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120)


def _subcommands() -> list[str]:
    """Every command path, nested ones included ("table build", ...)."""
    out = []

    def walk(parser, prefix):
        for action in parser._actions:
            if isinstance(action, argparse._SubParsersAction):
                for name, sub in action.choices.items():
                    out.append(f"{prefix} {name}".strip())
                    walk(sub, f"{prefix} {name}")

    walk(cli.build_parser(), "")
    return out


def _parser_of(path: str):
    parser = cli.build_parser()
    for name in path.split():
        action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
        parser = action.choices[name]
    return parser


def _example_lines(text: str) -> list[str]:
    return [line.strip() for line in text.splitlines() if line.strip().startswith("example:")]


@pytest.mark.slow
def test_top_level_help_lists_every_command_with_an_example():
    res = _fwnav("--help")
    assert res.returncode == EXIT_OK, res.stderr
    for name in cli.COMMAND_MODULES:
        assert name in res.stdout
    examples = _example_lines(res.stdout)
    assert examples and examples[0].startswith("example: fwnav ")


def test_every_command_module_is_registered():
    assert set(cli.COMMAND_MODULES) <= set(_subcommands())


def _choices(parser) -> dict:
    return next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction)).choices


def test_a_named_command_builds_the_same_parser_alone():
    """main builds only the command it runs: that parser's help and parsing equal the full build's."""
    full = cli.build_parser()
    for name in cli.COMMAND_MODULES:
        alone = cli.build_parser(name)
        assert list(_choices(alone)) == [name]
        assert _choices(alone)[name].format_help() == _choices(full)[name].format_help()
    argv = ["-q", "sweep", "--method", "hb", "--current-rms", "0.01", "0.08", "--f-start", "200", "--f-stop", "350",
            "--points", "9", "--out", "s.csv"]
    assert vars(cli.build_parser(cli._command_in(argv)).parse_args(argv)) == vars(full.parse_args(argv))
    assert [cli._command_in(a) for a in (["-q", "-v", "table"], ["--help", "sweep"], ["--qui", "sweep"], ["swee"], [])] \
        == ["table", None, None, None, None]


@pytest.mark.parametrize("name", _subcommands())
def test_subcommand_help_has_a_one_line_example(name):
    text = _parser_of(name).format_help()
    examples = _example_lines(text)
    assert examples, f"`fwnav {name} --help` shows no 'example:' line"
    assert all(e.startswith(f"example: fwnav {name}") for e in examples), examples


def test_subcommand_help_exits_0():
    res = _fwnav("reproduce", "--help")
    assert res.returncode == EXIT_OK
    assert "example: fwnav reproduce" in res.stdout
    assert "--device" in res.stdout and "--data" in res.stdout and "--cache-dir" in res.stdout


def test_version():
    from importlib.metadata import version

    res = _fwnav("--version")
    assert res.returncode == EXIT_OK
    assert res.stdout.strip() == f"fwnav {version('fwnav')}"


@pytest.mark.slow
def test_usage_errors_exit_2(capsys):
    # the console entry point's real exit code once; the other usage errors through cli.main
    res = _fwnav("no-such-command")
    assert res.returncode == EXIT_INPUT and "Traceback" not in res.stderr, res.stderr
    for args in ((), ("reproduce", "--no-such-option"), ("-q", "-v", "reproduce")):
        try:
            code = cli.main(list(args))
        except SystemExit as exc:        # argparse's usage errors
            code = exc.code
        err = capsys.readouterr().err
        assert code == EXIT_INPUT, (args, err)
        assert "Traceback" not in err


def test_bad_input_exits_2_with_one_line(tmp_path):
    res = _fwnav("reproduce", "--device", str(tmp_path / "missing.toml"), "--out", str(tmp_path / "o"))
    assert res.returncode == EXIT_INPUT
    lines = [line for line in res.stderr.splitlines() if line.strip()]
    errors = [line for line in lines if "error" in line]
    assert len(errors) == 1 and "missing.toml" in errors[0], res.stderr
    assert "Traceback" not in res.stderr


def test_mass_unit_slip_is_named_before_any_work(tmp_path, capsys):
    # issue 20 item 4: mass_kg = 110 (110 mg) once ran into "the magnet left the k_em table"
    from emfield.device import PAPER_PROTOTYPE_RESOURCE
    from importlib import resources
    text = resources.files("emfield").joinpath("data", PAPER_PROTOTYPE_RESOURCE).read_text(encoding="utf-8")
    dev = tmp_path / "slip.toml"
    dev.write_text(text.replace("mass_kg = 6.78e-6", "mass_kg = 110"), encoding="utf-8")
    code = cli.main(["sweep", "--device", str(dev), "--current-rms", "0.06", "--f-start", "250",
                     "--f-stop", "300", "--points", "3", "--out", str(tmp_path / "s.csv")])
    err = capsys.readouterr().err
    assert code == EXIT_INPUT, err
    assert f"{dev}: [mechanics] mass_kg:" in err and "did you mean 110e-6, 110 mg?" in err, err
    assert "k_em table" not in err and "Traceback" not in err
    assert not (tmp_path / "s.csv").exists()


def test_internal_error_exits_1_with_traceback_and_report_line(monkeypatch, capsys):
    def explode(args):
        raise RuntimeError("boom")

    parser = cli.build_parser()

    def patched_build(command=None):
        sub = next(a for a in parser._actions if a.dest == "command").choices["reproduce"]
        sub.set_defaults(func=explode)
        return parser

    monkeypatch.setattr(cli, "build_parser", patched_build)
    code = cli.main(["reproduce"])
    err = capsys.readouterr().err
    assert code == EXIT_INTERNAL
    assert "Traceback" in err and "RuntimeError: boom" in err
    assert "report" in err.splitlines()[-1]


@pytest.fixture
def short_reproduce(monkeypatch, tmp_path):
    """Reproduce with the Table 2 step only (fast) and a step made slow enough to be reported."""
    original = dict(R._STEPS)["table2"]

    def slow_table2(ctx):
        with ctx.progress.step("slow step", total=3) as bar:
            for _ in range(3):
                bar.advance()
        ctx.progress.threshold_s = 0.0  # every step counts as long from here on
        return original(ctx)

    monkeypatch.setattr(R, "_STEPS", (("table2", slow_table2),))
    # A clean data file (the bundled set would be read too, and its warnings are not progress).
    lines = ["frequency_Hz,current_rms_A,amplitude_m"] + [f"{f},0.01,{1e-5 * (1 + k % 3)}"
                                                          for k, f in enumerate(range(250, 260))]
    (tmp_path / "clean.csv").write_text("\n".join(lines) + "\n", encoding="utf-8")
    return tmp_path


@pytest.mark.parametrize("where", ["before", "after"])
def test_quiet_prints_nothing_on_stderr(short_reproduce, capsys, where):
    out = short_reproduce / "o"
    data = ["--data", str(short_reproduce / "clean.csv")]
    args = ["-q", "reproduce", "--out", str(out), *data] if where == "before" else \
        ["reproduce", "--out", str(out), "--quiet", *data]
    code = cli.main(args)
    captured = capsys.readouterr()
    assert code == EXIT_OK
    assert captured.err == ""
    assert "report.html" in captured.out  # the result line
    assert (out / "report.html").is_file()


def test_default_and_verbose_progress(short_reproduce, capsys):
    data = ["--data", str(short_reproduce / "clean.csv")]
    code = cli.main(["reproduce", "--out", str(short_reproduce / "a"), *data])
    default_err = capsys.readouterr().err
    assert code == EXIT_OK
    assert "fwnav reproduce:" in default_err
    code = cli.main(["-v", "reproduce", "--out", str(short_reproduce / "b"), *data])
    verbose_err = capsys.readouterr().err
    assert code == EXIT_OK
    # verbose announces every step as it starts, and reports quick steps too
    assert "... device and measured data" in verbose_err
    assert "device and measured data:" in verbose_err
    assert "slow step:" in verbose_err and "(3 items)" in verbose_err
    assert len(verbose_err.splitlines()) > len(default_err.splitlines())


def test_verbose_is_fwnav_detail_not_library_debug_logs(short_reproduce, capsys):
    import logging

    code = cli.main(["-v", "reproduce", "--out", str(short_reproduce / "c"),
                     "--data", str(short_reproduce / "clean.csv")])
    capsys.readouterr()
    assert code == EXIT_OK
    assert logging.getLogger("resonator").getEffectiveLevel() == logging.DEBUG
    for name in ("numba", "matplotlib"):
        assert logging.getLogger(name).getEffectiveLevel() >= logging.WARNING
