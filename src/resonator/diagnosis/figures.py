"""Edge: the figures of a diagnosis, in the one style of :mod:`resonator.plotting`:
``Diagnosis.plot()`` and fwnav's diagnosis page draw the same figure."""

from __future__ import annotations

import numpy as np

from resonator.plotting import COLORS, new_figure, styled

__all__ = ["diagnosis_curve", "diagnosis_levels_figure", "CURVE_POINTS"]


# The diagnosis (resonator.diagnosis.diagnose.Diagnosis): measured sweeps against both models

CURVE_POINTS = 160
_MEASURED = "#222222"


def diagnosis_curve(d, model, block):
    """Model amplitude along a dense grid of the sweep's range (same direction), in µ of the response unit."""
    f = np.linspace(block.frequency_Hz.min(), block.frequency_Hz.max(), CURVE_POINTS)
    if block.direction == "down":
        f = f[::-1]
    return f, d.predict(block.level, f, block.direction, model) * 1e6


def _draw_branches(ax, d, level, model, color, lw):
    """The model's response curve at the level: stable states solid, unstable ones dotted (the
    states the sweeps were scored on)."""
    br = d.branches(level, model)
    f, a = br.frequency_Hz, br.amplitude_m * 1e6
    handle = None
    for mask, line in ((br.stable, "-"), (~br.stable, ":")):
        h = ax.plot(f, np.where(mask, a, np.nan), line, color=color, lw=lw)
        handle = handle or h[0]
    return handle


def diagnosis_levels_figure(d):
    """Measured sweeps (● up, ○ down) against the linear model and the selected extension, one panel per level."""
    setup = d.plot_data["setup"]
    prob = setup.prob
    sel = d.plot_data["selected"]
    base_c, ext_c = COLORS[0], COLORS[1]
    n = len(setup.level_labels)
    ncols = 2 if n > 1 else 1
    nrows = int(np.ceil(n / ncols))
    with styled():
        fig, axes = new_figure(nrows, ncols, height_in=2.6 * nrows + 0.5)
        handles = {}
        for lv in range(n):
            ax = axes[lv // ncols, lv % ncols]
            for b in prob.sweeps:
                if b.level != lv:
                    continue
                f = b.frequency_Hz[b.valid]
                mk = "o" if b.direction == "up" else "s"
                h = ax.plot(f, b.amplitude_m * 1e6, mk, ms=3.2, mfc=_MEASURED if b.direction == "up" else "none",
                            mec=_MEASURED, ls="none", zorder=3)
                handles.setdefault(f"measured {b.direction}", h[0])
                if d.sweep_score == "branches":
                    continue
                # The linear model has one branch: its up and down curves coincide, so it is drawn once.
                if b.direction == "up" or not any(o.level == lv and o.direction == "up" for o in prob.sweeps):
                    fb, ab = diagnosis_curve(d, "baseline", b)
                    h = ax.plot(fb, ab, "-", color=base_c, lw=1.2)
                    handles.setdefault("linear model (up = down)", h[0])
                if sel.effects:
                    fe, ae = diagnosis_curve(d, "selected", b)
                    # Down dashed and wider underneath: visible where it coincides with the up branch.
                    up = b.direction == "up"
                    h = ax.plot(fe, ae, "-" if up else "--", color=ext_c, lw=1.2 if up else 2.2,
                                alpha=1.0 if up else 0.6, zorder=2 if up else 1)
                    handles.setdefault(f"extended {b.direction}", h[0])
            if d.sweep_score == "branches":
                # what the sweeps were scored on: every steady state of each model, stability marked
                handles.setdefault("linear model", _draw_branches(ax, d, lv, "baseline", base_c, 1.2))
                if sel.effects:
                    handles.setdefault("selected model (stable ─, unstable ┄)",
                                       _draw_branches(ax, d, lv, "selected", ext_c, 1.4))
                lo = min(float(b.frequency_Hz.min()) for b in prob.sweeps if b.level == lv)
                hi = max(float(b.frequency_Hz.max()) for b in prob.sweeps if b.level == lv)
                ax.set_xlim(lo - 0.02 * (hi - lo), hi + 0.02 * (hi - lo))
            ax.set_title(setup.level_labels[lv])
            ax.set_xlabel("frequency [Hz]")
            ax.set_ylabel(f"amplitude [µ{d.response_unit}]")
        for k in range(n, nrows * ncols):
            axes[k // ncols, k % ncols].set_visible(False)
        # Legend outside the panels: never over the data.
        fig.legend(list(handles.values()), list(handles), loc="outside lower center", ncols=3, fontsize=8)
    return fig
