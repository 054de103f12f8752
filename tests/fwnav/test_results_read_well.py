"""Issue 20, results that read well: one warning line on every command, figures, pages at 420 px, result objects."""

from __future__ import annotations

import warnings

import pytest

from fwnav import cli
from fwnav.cli import main

COMMANDS = {
    "simulate": ["simulate", "--current-rms", "0.02", "--frequency", "267", "--duration", "0.01"],
    "sweep": ["sweep", "--current-rms", "0.02", "--f-start", "250", "--f-stop", "290", "--points", "3"],
    "efficiency": ["efficiency", "--current-rms", "0.02"],
    "reproduce": ["reproduce"],
    "diagnose": ["diagnose", "x.csv"],
    "table": ["table", "list"],
}


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_a_library_warning_is_one_warning_line_on_every_command(name, monkeypatch, capsys):
    """Item 9: a warning raised by the library inside any command is one `warning: ...` line on stderr,
    never Python's raw form with the source file, line number and the source line."""
    import importlib

    from emfield.errors import TableWarning

    module = importlib.import_module(f"fwnav.commands.{name}")

    def run(args):
        warnings.warn("near the edge of the table", TableWarning, stacklevel=1)
        warnings.warn("overflow in the fit", RuntimeWarning, stacklevel=1)   # numpy-style, not fwnav's own
        return 0

    monkeypatch.setattr(module, "run", run)
    argv = COMMANDS[name]
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 0, err
    assert err.splitlines() == ["warning: near the edge of the table", "warning: overflow in the fit"], err
    assert ".py:" not in err and "Warning:" not in err
    assert warnings.showwarning is not cli._show_warning
