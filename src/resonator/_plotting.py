"""Edge: the one plotting style of the project, and the figures of the resonator results.

matplotlib is imported lazily (importing :mod:`resonator` does not load it), on the Agg canvas with
no pyplot state. :mod:`fwnav` builds its report figures with the same :func:`styled` /
:func:`new_figure` and palette, so a result's ``.plot()`` and the report look alike. Every axis
carries a label with its unit in square brackets; the file format follows the extension.
"""

from __future__ import annotations

from contextlib import contextmanager
from pathlib import Path

import numpy as np

from emfield.errors import InputError

__all__ = ["COLORS", "LINE_STYLES", "DPI", "FIG_WIDTH_IN", "FORMATS", "style", "styled", "new_figure",
           "save", "plot_simulation", "plot_sweep", "ledger_figure", "plot_ledger"]

DPI = 150  # sharp on high-density screens; pages scale the images to their column
FIG_WIDTH_IN = 7.6
# Colour-blind-safe palette (Okabe-Ito without its yellow, too pale on white), shared by every figure.
COLORS = ("#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#000000", "#999999")
LINE_STYLES = ("-", "--", "-.", ":")
FORMATS = {".png": "png", ".svg": "svg", ".pdf": "pdf"}


def style() -> dict:
    """The shared matplotlib rc settings."""
    import matplotlib

    return {
        "font.size": 9.5,
        "axes.titlesize": 10,
        "axes.labelsize": 9.5,
        "legend.fontsize": 8.5,
        "xtick.labelsize": 8.5,
        "ytick.labelsize": 8.5,
        "axes.grid": True,
        "grid.alpha": 0.3,
        "grid.linewidth": 0.6,
        "axes.spines.top": False,
        "axes.spines.right": False,
        "lines.linewidth": 1.6,
        "axes.prop_cycle": matplotlib.cycler(color=list(COLORS)),
        "savefig.dpi": DPI,
        "figure.dpi": DPI,
        "font.family": "DejaVu Sans",  # bundled with matplotlib: no system font needed
    }


@contextmanager
def styled():
    """The shared style, active while a figure is built and saved."""
    import matplotlib

    with matplotlib.rc_context(style()):
        yield


def new_figure(nrows: int = 1, ncols: int = 1, height_in: float = 3.6, **subplot_kw):
    """A Figure (not registered with pyplot) and its axes as a 2-D array; call inside :func:`styled`."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(FIG_WIDTH_IN, height_in), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, squeeze=False, **subplot_kw)
    return fig, axes


def save(fig, path) -> Path:
    """Save ``fig`` to ``path`` in the format of its extension (.png, .svg, .pdf); the folder must exist."""
    path = Path(path)
    fmt = FORMATS.get(path.suffix.lower())
    if fmt is None:
        raise InputError(f"{path}: expected a figure file ending in {', '.join(FORMATS)}, got {path.suffix or 'no extension'!r}")
    with styled():
        fig.savefig(path, format=fmt, dpi=DPI, metadata={"Software": "fwnav"} if fmt == "png" else None)
    return path


def plot_simulation(res, path) -> Path:
    """Displacement, current and voltage of a :class:`~resonator.simulate.SimulationResult`."""
    with styled():
        fig, axes = new_figure(3, 1, height_in=6.4, sharex=True)
    a0, a1, a2 = axes[:, 0]
    t_ms = res.time_s * 1e3
    a0.plot(t_ms, res.displacement_m * 1e6, color=COLORS[0])
    a0.set_ylabel("displacement z [µm]")
    a1.plot(t_ms, res.current_A * 1e3, color=COLORS[1])
    a1.set_ylabel("current i [mA]")
    a2.plot(t_ms, res.voltage_V * 1e3, color=COLORS[2])
    a2.set_ylabel("voltage U [mV]")
    a2.set_xlabel("time [ms]")
    a0.set_title(f"transient ({res.method}, {res.drive_mode} drive)")
    return save(fig, path)


def plot_sweep(res, path, title: str | None = None, others=()) -> Path:
    """Amplitude vs frequency of a SweepResult (up solid, down dashed); ``others`` = (label, SweepResult)."""
    with styled():
        fig, axes = new_figure()
    ax = axes[0, 0]
    series = [("", res)] + list(others)
    ci = 0
    for label, r in series:
        for a, level in enumerate(r.current_rms_A):
            color = COLORS[ci % len(COLORS)]
            ci += 1
            for d, name in enumerate(r.directions):
                ls = "-" if name == "up" else "--"
                lab = f"{label}{level * 1e3:.3g} mA rms, {name}".strip()
                ax.plot(r.frequency_Hz, r.amplitude_m[a, d] * 1e6, ls, color=color, label=lab, lw=1.4)
            for j in r.jumps():
                if j.current_rms_A == level:
                    ax.annotate("", xy=(j.frequency_to_Hz, j.amplitude_to_m * 1e6),
                                xytext=(j.frequency_from_Hz, j.amplitude_from_m * 1e6),
                                arrowprops=dict(arrowstyle="->", color=color, lw=0.8))
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("amplitude (half peak-to-peak) [µm]")
    ax.set_title(title or f"steady-state sweep ({res.method})")
    ax.legend(fontsize=7, ncol=2)
    return save(fig, path)


def ledger_figure(led):
    """Instantaneous element powers over the recorded window: electrical and mechanical panels.

    Every element of :data:`resonator.power.ELECTRICAL_ELEMENTS` is drawn, and each mechanical one
    whose power is not identically zero (Fc included).
    """
    from resonator.power import ELECTRICAL_ELEMENTS, MECHANICAL_ELEMENTS

    with styled():
        fig, axes = new_figure(2, 1, height_in=5.6, sharex=True)
    a0, a1 = axes[:, 0]
    t_ms = (led.time_s - led.time_s[0]) * 1e3
    for c, name in zip(COLORS, ELECTRICAL_ELEMENTS):
        a0.plot(t_ms, led.power_W[name] * 1e6, color=c, label=name)
    for c, name in zip(COLORS, MECHANICAL_ELEMENTS):
        if np.any(led.power_W[name] != 0.0):
            a1.plot(t_ms, led.power_W[name] * 1e6, color=c, label=name)
    a0.set_ylabel("electrical power [µW]")
    a1.set_ylabel("mechanical power [µW]")
    a1.set_xlabel("time [ms]")
    a0.set_title(f"Bond Graph power flow, {led.current_rms_A * 1e3:.3g} mA rms at {led.frequency_Hz:.5g} Hz")
    for a in (a0, a1):
        a.legend(fontsize=7, ncol=4)
    return fig


def plot_ledger(led, path) -> Path:
    """:func:`ledger_figure` saved to ``path``."""
    return save(ledger_figure(led), path)
