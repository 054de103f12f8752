"""Edge: the figures of `fwnav reproduce` (matplotlib Agg, no pyplot state, one shared style).

Every figure goes through :func:`save_figure`, which checks *before saving* that every axis of
the figure carries a label with its unit in square brackets (``"frequency [Hz]"``) — categorical
axes (element names) are marked with :func:`mark_categorical` and need a label only — and returns
a :class:`FigureRecord` with the labels it found. The report writes these records to
``figures.json`` next to the page, so a test can check the labels without trusting the plotting code.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Mapping, Sequence

import matplotlib

matplotlib.use("Agg", force=False)

import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from resonator.plotting import (COLORS, DPI, UNIT_PATTERN, AxisRecord, axis_records,  # noqa: E402  (the one style)
                                 mark_categorical, new_figure, plot_amplitude_sweeps, plot_power_cycle,
                                 styled)
from resonator.diagnosis.figures import diagnosis_curve, diagnosis_levels_figure  # noqa: E402

__all__ = [
    "FigureRecord",
    "AxisRecord",
    "COLORS",
    "DPI",
    "UNIT_PATTERN",
    "styled",
    "new_figure",
    "mark_categorical",
    "axis_records",
    "save_figure",
    "plot_kem",
    "plot_amplitude_sweeps",
    "plot_duffing_sweeps",
    "plot_power_cycle",
    "plot_power_bars",
    "diagnosis_curve",
    "diagnosis_levels_figure",
]

# A bar smaller than this fraction of the largest one is labelled 0 (a cycle mean that vanishes
# up to round-off, e.g. the mass and the springs in steady state).
NEGLIGIBLE_FRACTION = 1e-6


@dataclass(frozen=True)
class FigureRecord:
    """A saved figure: where it is, what it shows, and its axis labels.

    Parameters
    ----------
    name : str
        Identifier (also the file stem).
    file : str
        Path relative to the report directory (forward slashes).
    caption : str
        Caption shown under the figure on the page.
    axes : tuple of AxisRecord
        The labelled axes of the figure.
    width_px, height_px : int
        Pixel size of the PNG.
    """

    name: str
    file: str
    caption: str
    axes: tuple[AxisRecord, ...]
    width_px: int
    height_px: int

    def to_dict(self) -> dict:
        return {
            "name": self.name,
            "file": self.file,
            "caption": self.caption,
            "width_px": self.width_px,
            "height_px": self.height_px,
            "axes": [a.__dict__.copy() for a in self.axes],
        }


def save_figure(fig: Figure, out_dir: str | Path, name: str, caption: str, subdir: str = "figures") -> FigureRecord:
    """Check the labels of ``fig``, save it as ``out_dir/subdir/name.png`` and describe it.

    Parameters
    ----------
    fig : Figure
        The figure (any matplotlib Figure; pyplot figures work too).
    out_dir : str or Path
        Report directory.
    name : str
        File stem and identifier.
    caption : str
        Caption for the page.
    subdir : str
        Folder under ``out_dir`` for the PNG files.
    """
    axes = axis_records(fig, name)
    folder = Path(out_dir) / subdir
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{name}.png"
    with styled():
        fig.savefig(path, format="png", dpi=DPI, metadata={"Software": "fwnav"})
    width, height = (int(round(v)) for v in fig.get_size_inches() * DPI)
    return FigureRecord(name, f"{subdir}/{name}.png", caption, axes, width, height)


# --------------------------------------------------------------------------------------------
# The reproduce figures. Each takes plain arrays (SI units) and returns a Figure; the display
# units (mm, µm, mN/A, µW) are chosen here and stated in the labels.
# --------------------------------------------------------------------------------------------


def plot_kem(
    s_m: np.ndarray,
    curves: Mapping[str, np.ndarray],
    reference: str,
    rest_offset_m: float,
    title: str = "",
) -> Figure:
    """k_em(s) for several methods (top) and each one's difference from ``reference`` (bottom).

    Parameters
    ----------
    s_m : array
        Table coordinate (magnet centre minus coil centre), m.
    curves : mapping label -> array
        k_em on ``s_m`` for each method, N/A.
    reference : str
        Key of ``curves`` the differences are taken against.
    rest_offset_m : float
        Rest position, m (marked with a vertical line).
    """
    with styled():
        if len(curves) > 1:
            fig, axes = new_figure(2, 1, height_in=5.0, sharex=True, gridspec_kw={"height_ratios": [2.0, 1.0]})
            top, bottom = axes[0, 0], axes[1, 0]
        else:   # one curve, no difference panel: a hidden one would carry the shared x axis away with it
            fig, axes = new_figure(1, 1, height_in=3.6)
            top, bottom = axes[0, 0], None
        s_mm = np.asarray(s_m) * 1e3
        ref = np.asarray(curves[reference])
        for k, (label, kem) in enumerate(curves.items()):
            style = "-" if label == reference else "--"
            top.plot(s_mm, np.asarray(kem) * 1e3, style, color=COLORS[k % len(COLORS)], label=label)
            if label != reference:
                bottom.plot(s_mm, (np.asarray(kem) - ref) * 1e3, style, color=COLORS[k % len(COLORS)],
                            label=f"{label} − {reference}")
        panels = [ax for ax in (top, bottom) if ax is not None]
        if np.isfinite(rest_offset_m):
            for ax in panels:
                ax.axvline(rest_offset_m * 1e3, color="0.4", lw=0.9, ls=":")
            top.annotate("rest", (rest_offset_m * 1e3, top.get_ylim()[1]), textcoords="offset points",
                         xytext=(3, -10), fontsize=8, color="0.3")
        top.set_ylabel("k_em [mN/A]")
        top.set_title(title or "Electromagnetic coupling k_em(s) = force on the magnet per ampere")
        top.legend(loc="best")
        panels[-1].set_xlabel("s = magnet centre − coil centre [mm]")
        if bottom is not None:
            bottom.set_ylabel("difference [mN/A]")
            bottom.legend(loc="best")
    return fig


def plot_duffing_sweeps(
    curves: Sequence[Mapping[str, object]],
    jumps: Sequence[Mapping[str, float]],
    title: str = "",
) -> Figure:
    """Linear vs Duffing sweeps, up and down, with the jumps marked (the paper's Fig. 10).

    Parameters
    ----------
    curves : sequence of mappings
        Each ``{"frequency_Hz": array, "amplitude_m": array, "label": str, "style": "-"|"--"|..,
        "color": int}``.
    jumps : sequence of mappings
        Each ``{"frequency_Hz": f, "from_m": a0, "to_m": a1, "label": str}``: a jump drawn as an arrow.
    """
    with styled():
        fig, axes = new_figure(1, 1, height_in=4.0)
        ax = axes[0, 0]
        for k, c in enumerate(curves):
            color = COLORS[int(c.get("color", k)) % len(COLORS)]
            ax.plot(np.asarray(c["frequency_Hz"]), np.asarray(c["amplitude_m"]) * 1e6,
                    ls=str(c.get("style", "-")), marker=c.get("marker"), markersize=3,
                    color=color, label=str(c["label"]))
        for j in jumps:
            f, a0, a1 = float(j["frequency_Hz"]), float(j["from_m"]) * 1e6, float(j["to_m"]) * 1e6
            ax.annotate("", xy=(f, a1), xytext=(f, a0),
                        arrowprops={"arrowstyle": "->", "color": "0.15", "lw": 1.2})
            ax.plot([f], [a0], "o", mfc="none", mec="0.15", ms=6)
            ax.annotate(str(j.get("label", f"{f:.1f} Hz")), (f, 0.5 * (a0 + a1)), textcoords="offset points",
                        xytext=(4, 0), fontsize=8, color="0.15")
        ax.set_xlabel("drive frequency f [Hz]")
        ax.set_ylabel("displacement amplitude |z| [µm]")
        ax.set_title(title or "Linear vs Duffing model: up and down sweeps, jumps marked")
        ax.legend(loc="upper left")
    return fig


def plot_power_bars(mean_W: Mapping[str, float], title: str = "") -> Figure:
    """Cycle-mean power per Bond Graph element as horizontal bars (source positive, losses by element).

    Parameters
    ----------
    mean_W : mapping element -> float
        Cycle-mean power, W.
    """
    with styled():
        names = list(mean_W)
        fig, axes = new_figure(1, 1, height_in=0.32 * len(names) + 1.3)
        ax = axes[0, 0]
        values = np.array([mean_W[n] for n in names]) * 1e6
        y = np.arange(len(names))[::-1]
        colors = [COLORS[k % len(COLORS)] for k in range(len(names))]
        ax.barh(y, values, color=colors)
        span = float(np.max(np.abs(values))) if values.size else 1.0
        for yk, v in zip(y, values):
            shown = 0.0 if abs(v) < NEGLIGIBLE_FRACTION * span else v  # round-off of a zero mean
            ax.annotate(f"{shown:.3g}", (v, yk), textcoords="offset points", xytext=(4 if v >= 0 else -4, 0),
                        ha="left" if v >= 0 else "right", va="center", fontsize=8)
        ax.set_yticks(y, names)
        # Room for the value labels on both sides of the bars.
        ax.set_xlim(min(0.0, float(values.min(initial=0.0))) - 0.12 * span,
                    float(values.max(initial=0.0)) + 0.22 * span)
        ax.axvline(0.0, color="0.4", lw=0.8)
        ax.set_xlabel("cycle-mean power [µW]")
        ax.set_ylabel("Bond Graph element")
        mark_categorical(ax, "y")
        ax.grid(axis="y", visible=False)
        ax.set_title(title or "Where the power goes: cycle-mean power per element")
    return fig
