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


def test_kem_plot_of_one_table_has_its_x_axis():
    """Item 11: `table build --plot` (one curve) shows the x axis with tick labels on a visible axes."""
    import numpy as np

    from fwnav._figures import plot_kem

    s = np.linspace(-3e-3, 3e-3, 61)
    fig = plot_kem(s, {"per turn": -4e-3 * np.exp(-(s / 1e-3) ** 2)}, "per turn", 5.5e-4)
    fig.canvas.draw()
    visible = [ax for ax in fig.axes if ax.get_visible()]
    assert len(visible) == 1
    ax = visible[0]
    assert ax.get_xlabel().endswith("[mm]")
    ticks = [t.get_text() for t in ax.get_xticklabels() if t.get_visible() and t.get_text()]
    assert len(ticks) >= 3


def test_ringdown_models_are_drawn_as_envelopes(tmp_path, monkeypatch):
    """Item 11: each model is two smooth envelopes (maxima, minima), not one saw-tooth through all |extrema|.

    Half-cycle extrema of a decaying cosine with an offset alternate between e^{-t/τ} + c and
    −(e^{-t/τ} − c): one line through their magnitudes zigzags; each envelope decays monotonically."""
    from types import SimpleNamespace

    import numpy as np

    from fwnav.diagnosis_report import _fig_ringdown

    n = np.arange(40)
    t = n * 0.5 / 40.0
    ext = np.where(n % 2 == 0, 1.0, -1.0) * 1e-4 * np.exp(-t / 0.3) + 2e-6
    rd = SimpleNamespace(t_s=t, extrema_m=ext)
    model = SimpleNamespace(effects=("cubic_stiffness",),
                            fit=SimpleNamespace(raw=SimpleNamespace(blocks={("rd", 0): np.full(40, 0.01)})))
    d = SimpleNamespace(plot_data={"setup": SimpleNamespace(prob=SimpleNamespace(ringdowns=[rd])),
                                   "baseline": model, "selected": model})
    captured = {}

    def keep(fig, out, name, caption, subdir="figures"):
        captured["fig"] = fig
        return name

    monkeypatch.setattr("fwnav.diagnosis_report.save_figure", keep)
    _fig_ringdown(d, tmp_path)
    lines = [ln for ln in captured["fig"].axes[0].get_lines() if ln.get_linestyle() in ("-", "--")]
    assert len(lines) == 4                               # two models × two envelopes
    for ln in lines:
        y = np.asarray(ln.get_ydata())
        assert len(y) == 20 and np.all(np.diff(y) < 0)   # each envelope decays: no saw-tooth
