"""Edge: the one plotting style of the project, and the figures of the resonator results.

matplotlib is imported lazily (importing :mod:`resonator` does not load it), on the Agg canvas with
no pyplot state. :mod:`fwnav` builds its report figures with the same :func:`styled` /
:func:`new_figure` and palette, so a result's ``.plot()`` and the report look alike. Every axis
carries a label with its unit in square brackets; the file format follows the extension.
"""

from __future__ import annotations

import re
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from emfield.errors import InputError

__all__ = ["COLORS", "LINE_STYLES", "DPI", "FIG_WIDTH_IN", "FORMATS", "style", "styled", "new_figure",
           "save", "figure_axes", "figure_to", "UNIT_PATTERN", "AxisRecord", "mark_categorical", "axis_records",
           "plot_simulation", "plot_sweep", "plot_amplitude_sweeps", "plot_power_cycle", "ledger_figure", "plot_ledger"]

DPI = 150  # sharp on high-density screens; pages scale the images to their column
FIG_WIDTH_IN = 7.6
# Colour-blind-safe palette (Okabe-Ito without its yellow, too pale on white), shared by every figure.
COLORS = ("#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#000000", "#999999")
LINE_STYLES = ("-", "--", "-.", ":")
FORMATS = {".png": "png", ".svg": "svg", ".pdf": "pdf"}
UNIT_PATTERN = re.compile(r"\[[^\[\]]+\]\s*$")
_CATEGORICAL_ATTR = "_fwnav_categorical"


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


@dataclass(frozen=True)
class AxisRecord:
    """Labels of one axes of a figure as found on the Figure object before saving.

    Parameters
    ----------
    title : str
        Axes title.
    xlabel, ylabel : str
        Axis labels (each ends with ``[unit]`` unless the axis is categorical).
    x_categorical, y_categorical : bool
        The axis shows names, not numbers.
    """

    title: str
    xlabel: str
    ylabel: str
    x_categorical: bool = False
    y_categorical: bool = False


def mark_categorical(ax, which: str) -> None:
    """Declare that axis ``which`` ("x" or "y") of ``ax`` shows names (needs a label, no unit)."""
    if which not in ("x", "y"):
        raise ValueError(f"which must be 'x' or 'y', got {which!r}")
    current = set(getattr(ax, _CATEGORICAL_ATTR, ()))
    current.add(which)
    setattr(ax, _CATEGORICAL_ATTR, frozenset(current))


def axis_records(fig: Figure, name: str = "figure") -> tuple[AxisRecord, ...]:
    """Labels of every visible axes of ``fig``; ValueError when one lacks a label or its unit."""
    records = []
    for k, ax in enumerate(fig.axes):
        if not ax.get_visible() or not ax.axison:
            continue
        cat = getattr(ax, _CATEGORICAL_ATTR, frozenset())
        rec = AxisRecord(ax.get_title(), ax.get_xlabel(), ax.get_ylabel(), "x" in cat, "y" in cat)
        for axis, label, categorical in (("x", rec.xlabel, rec.x_categorical), ("y", rec.ylabel, rec.y_categorical)):
            if not label.strip():
                # An axis without tick labels (the shared x of an upper panel) needs no label.
                if _tick_labels_shown(ax, axis):
                    raise ValueError(f"{name}: axes {k} has no {axis} label")
                continue
            if not categorical and not UNIT_PATTERN.search(label):
                raise ValueError(f"{name}: axes {k} {axis} label {label!r} has no unit in [brackets]")
        records.append(rec)
    if not records:
        raise ValueError(f"{name}: figure has no axes")
    return tuple(records)


def _tick_labels_shown(ax, axis: str) -> bool:
    params = getattr(ax, f"{axis}axis").get_tick_params()
    keys = ("labelbottom", "labeltop") if axis == "x" else ("labelleft", "labelright")
    return any(params.get(k, False) for k in keys)


def save(fig, path) -> Path:
    """Save ``fig`` to ``path`` in the format of its extension (.png, .svg, .pdf); the folder must exist."""
    path = Path(path)
    fmt = FORMATS.get(path.suffix.lower())
    if fmt is None:
        raise InputError(f"{path}: expected a figure file ending in {', '.join(FORMATS)}, got {path.suffix or 'no extension'!r}")
    axis_records(fig, path.name)  # every axis labelled with its unit, before anything is written
    with styled():
        fig.savefig(path, format=fmt, dpi=DPI, metadata={"Software": "fwnav"} if fmt == "png" else None)
    return path


def figure_axes(ax=None):
    """(Figure, Axes) for a result's ``.plot()``: a new styled one-axes Figure, or the Figure of ``ax``."""
    if ax is not None:
        return ax.figure, ax
    with styled():
        fig, axes = new_figure()
    return fig, axes[0, 0]


def figure_to(fig, path=None):
    """The Figure of a result's ``.plot()``: written to ``path`` when one is given, returned either way."""
    if path is not None:
        save(fig, path)
    return fig


def plot_simulation(res, path=None):
    """Displacement, current and voltage of a :class:`~resonator.simulate.SimulationResult` (the Figure)."""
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
    return figure_to(fig, path)


def plot_sweep(res, path=None, title: str | None = None, others=()):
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
    return figure_to(fig, path)


def plot_amplitude_sweeps(
    frequency_Hz: np.ndarray,
    amplitudes_m: Sequence[np.ndarray],
    labels: Sequence[str],
    marker_Hz: float | None = None,
    marker_label: str = "",
    title: str = "",
) -> Figure:
    """Displacement amplitude versus frequency, one curve per drive level (the paper's Fig. 8).

    Parameters
    ----------
    frequency_Hz : array
        Drive frequencies, Hz.
    amplitudes_m : sequence of arrays
        Amplitude (half peak-to-peak) per level on ``frequency_Hz``, m.
    labels : sequence of str
        Legend entry per level.
    marker_Hz : float or None
        A frequency to mark with a vertical line (the resonance), Hz.
    """
    with styled():
        fig, axes = new_figure(1, 1, height_in=3.8)
        ax = axes[0, 0]
        for k, (amp, label) in enumerate(zip(amplitudes_m, labels)):
            ax.plot(frequency_Hz, np.asarray(amp) * 1e6, color=COLORS[k % len(COLORS)], label=label)
        if marker_Hz is not None:
            ax.axvline(marker_Hz, color="0.35", ls=":", lw=1.0, label=marker_label or f"{marker_Hz:.1f} Hz")
        ax.set_xlabel("drive frequency f [Hz]")
        ax.set_ylabel("displacement amplitude |z| [µm]")
        ax.set_title(title or "Linear model: magnet displacement amplitude vs frequency")
        ax.legend(loc="upper right")
    return fig


def plot_power_cycle(
    time_s: np.ndarray,
    powers_W: Mapping[str, np.ndarray],
    groups: Mapping[str, Sequence[str]],
    title: str = "",
) -> Figure:
    """Instantaneous power of each Bond Graph element over one drive cycle (the paper's Fig. 11).

    Parameters
    ----------
    time_s : array
        Time over the cycle, s (shown from 0).
    powers_W : mapping element -> array
        Instantaneous power into each element, W (sign convention of the ledger).
    groups : mapping panel title -> element names
        One panel per group (electromagnetic side, mechanical side).
    """
    with styled():
        fig, axes = new_figure(len(groups), 1, height_in=2.5 * len(groups) + 0.6, sharex=True)
        t_ms = (np.asarray(time_s) - float(np.asarray(time_s)[0])) * 1e3
        color_of = {name: COLORS[k % len(COLORS)] for k, name in enumerate(powers_W)}
        for ax, (panel, names) in zip(axes[:, 0], groups.items()):
            for k, name in enumerate(names):
                # Line styles differ too: at resonance MGY and R_eq coincide and must both stay visible.
                # Earlier lines wider: a later one that coincides (R_eq on MGY at resonance) leaves it visible.
                ax.plot(t_ms, np.asarray(powers_W[name]) * 1e6, color=color_of[name], label=name,
                        ls=LINE_STYLES[k % len(LINE_STYLES)], lw=max(1.2, 3.0 - 0.6 * k))
            ax.axhline(0.0, color="0.5", lw=0.7)
            ax.set_title(panel)
            ax.set_ylabel("power [µW]")
            ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)  # beside, not over, the data
        axes[-1, 0].set_xlabel("time in the cycle [ms]")
        if title:
            fig.suptitle(title)
    return fig


def ledger_figure(led):
    """:func:`plot_power_cycle` of a :class:`~resonator.power.PowerLedger`: the electromagnetic side, and
    each mechanical element whose power is not identically zero (Fc included)."""
    from resonator.power import ELECTRICAL_ELEMENTS, ELEMENTS, MECHANICAL_ELEMENTS

    names = [n for n in ELEMENTS
             if n in led.power_W and (n in ELECTRICAL_ELEMENTS or np.any(led.power_W[n] != 0.0))]
    groups = {"electromagnetic side": [n for n in ELECTRICAL_ELEMENTS if n in names],
              "mechanical side": [n for n in MECHANICAL_ELEMENTS if n in names]}
    return plot_power_cycle(led.time_s, {n: led.power_W[n] for n in names}, groups,
                            title=f"Bond Graph power flow, {led.current_rms_A * 1e3:.3g} mA rms at "
                                  f"{led.frequency_Hz:.5g} Hz")


def plot_ledger(led, path=None):
    """:func:`ledger_figure`, saved to ``path`` when one is given."""
    return figure_to(ledger_figure(led), path)

