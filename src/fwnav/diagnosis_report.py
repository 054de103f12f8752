"""Edge, private to the diagnosis: the ``--report DIR`` figures and HTML page of `fwnav diagnose`.

Files (PNG under ``figures/``):

* ``levels.png`` — measured sweeps (dots: up ●, down ○) against the linear baseline (blue) and
  the selected extension (red), one panel per drive level: the paper's Fig. 10, generalised;
* ``residuals.png`` — residuals of both models in noise units per level;
* ``features.png`` — backbone (peak frequency vs peak amplitude) and linearity (peak amplitude vs
  drive), measured against both models;
* ``ringdown.png`` / ``static.png`` when those data are present;
* ``index.html`` — the cause, the gain, the discrepancy sentences, the candidate table and the
  figures (relative links, no external resources).

Figures go through :func:`fwnav._figures.save_figure` (every axis has a label with its unit).
"""

from __future__ import annotations

import html
import math
from pathlib import Path

import numpy as np

from fwnav._figures import COLORS, new_figure, save_figure, styled
from resonator.hb import sweep_hb

__all__ = ["write_report", "write_figures"]

CURVE_POINTS = 160
_BASE, _EXT, _MEAS = COLORS[0], COLORS[1], "#222222"


def _curve(space, theta, block):
    """Model amplitude along a dense grid of the sweep's range (same direction), µm."""
    f = np.linspace(block.frequency_Hz.min(), block.frequency_Hz.max(), CURVE_POINTS)
    if block.direction == "down":
        f = f[::-1]
    p = space.pack(theta[:len(space.names)])
    r = sweep_hb(p, block.drive_peak, f, block.direction, harmonics=5)
    return r.frequency_Hz, r.amplitude_m * 1e6


def _fig_levels(d, out: Path):
    st = d.plot_data["setup"]
    prob = st.prob
    base, sel = d.plot_data["baseline"], d.plot_data["selected"]
    n = len(st.level_labels)
    ncols = 2 if n > 1 else 1
    nrows = int(math.ceil(n / ncols))
    with styled():
        fig, axes = new_figure(nrows, ncols, height_in=2.6 * nrows)
        for lv in range(n):
            ax = axes[lv // ncols, lv % ncols]
            for i, b in enumerate(prob.sweeps):
                if b.level != lv:
                    continue
                f = b.frequency_Hz[b.valid]
                mk = "o" if b.direction == "up" else "s"
                ax.plot(f, b.amplitude_m * 1e6, mk, ms=3.2, mfc=_MEAS if b.direction == "up" else "none",
                        mec=_MEAS, ls="none", label=f"measured {b.direction}")
                ls = "-" if b.direction == "up" else "--"
                fb, ab = _curve(base.space, base.fit.theta, b)
                ax.plot(fb, ab, ls, color=_BASE, lw=1.2, label=f"linear {b.direction}")
                if sel.effects:
                    fe, ae = _curve(sel.space, sel.fit.theta, b)
                    ax.plot(fe, ae, ls, color=_EXT, lw=1.2, label=f"extended {b.direction}")
            ax.set_title(st.level_labels[lv])
            ax.set_xlabel("frequency [Hz]")
            ax.set_ylabel("amplitude [µm]")
            if lv == 0:
                ax.legend(loc="upper left", fontsize=7)
        for k in range(n, nrows * ncols):
            axes[k // ncols, k % ncols].set_visible(False)
        name = "+".join(d.selected) or "nothing selected"
        return save_figure(fig, out, "levels", f"Measured sweeps vs the linear model (blue) and the selected "
                           f"extension ({name}, red), per drive level", subdir="figures")


def _fig_residuals(d, out: Path):
    st = d.plot_data["setup"]
    prob = st.prob
    noise = d.plot_data["noise"]
    with styled():
        fig, axes = new_figure(1, 2, height_in=3.0, sharey=True)
        for ax, s, title in ((axes[0, 0], d.plot_data["baseline"], "linear model"),
                             (axes[0, 1], d.plot_data["selected"], "selected model")):
            for i, b in enumerate(prob.sweeps):
                r = s.fit.raw.blocks[("amp", i)] / noise["amp"]
                ax.plot(b.frequency_Hz[b.valid], r, "o" if b.direction == "up" else "s", ms=2.5,
                        color=COLORS[b.level % len(COLORS)], mfc="none" if b.direction == "down" else None,
                        label=st.level_labels[b.level] if b.direction == "up" else None)
            ax.axhline(0, color="k", lw=0.6)
            ax.set_title(title)
            ax.set_xlabel("frequency [Hz]")
        axes[0, 0].set_ylabel("amplitude residual [noise σ]")
        axes[0, 1].tick_params(labelleft=True)
        axes[0, 1].set_ylabel("amplitude residual [noise σ]")
        axes[0, 0].legend(fontsize=7)
        return save_figure(fig, out, "residuals", "Amplitude residuals (model − measured) in units of the "
                           "estimated noise, per level (● up, ○ down)", subdir="figures")


def _peaks(f, a):
    i = int(np.nanargmax(a))
    return f[i], a[i]


def _fig_features(d, out: Path):
    st = d.plot_data["setup"]
    prob = st.prob
    base, sel = d.plot_data["baseline"], d.plot_data["selected"]
    rows = []
    for lv in range(len(st.level_labels)):
        i, b = next(((i, b) for i, b in enumerate(prob.sweeps) if b.level == lv and b.direction == "up"),
                    next((i, b) for i, b in enumerate(prob.sweeps) if b.level == lv))
        fv = b.frequency_Hz[b.valid]
        fm, am = _peaks(fv, b.amplitude_m)
        fb, ab = _peaks(*_curve(base.space, base.fit.theta, b))
        fe, ae = _peaks(*_curve(sel.space, sel.fit.theta, b))
        rows.append((st.level_drives[lv], fm, am * 1e6, fb, ab, fe, ae))
    r = np.array(rows)
    lab = d.levels[0] if d.levels else ""
    unit = "A" if "mA" in lab else ("N" if "mN" in lab else "m/s²")
    with styled():
        fig, axes = new_figure(1, 2, height_in=3.0)
        ax = axes[0, 0]
        ax.plot(r[:, 2], r[:, 1], "o", color=_MEAS, label="measured")
        ax.plot(r[:, 4], r[:, 3], "-", color=_BASE, label="linear model")
        if sel.effects:
            ax.plot(r[:, 6], r[:, 5], "-", color=_EXT, label="extended")
        ax.set_xlabel("peak amplitude [µm]")
        ax.set_ylabel("peak frequency [Hz]")
        ax.set_title("backbone")
        ax.legend(fontsize=7)
        ax = axes[0, 1]
        ax.loglog(r[:, 0], r[:, 2], "o", color=_MEAS, label="measured")
        ax.loglog(r[:, 0], r[:, 4], "-", color=_BASE, label="linear model")
        if sel.effects:
            ax.loglog(r[:, 0], r[:, 6], "-", color=_EXT, label="extended")
        ax.set_xlabel(f"drive (peak) [{unit}]")
        ax.set_ylabel("peak amplitude [µm]")
        ax.set_title("linearity")
        ax.legend(fontsize=7)
        return save_figure(fig, out, "features", "Discrepancy features: resonance frequency against amplitude "
                           "(backbone) and peak amplitude against drive (linearity)", subdir="figures")


def _fig_ringdown(d, out: Path):
    st = d.plot_data["setup"]
    prob = st.prob
    if not prob.ringdowns:
        return None
    base, sel = d.plot_data["baseline"], d.plot_data["selected"]
    with styled():
        fig, axes = new_figure(1, 1, height_in=3.0)
        ax = axes[0, 0]
        for j, rd in enumerate(prob.ringdowns):
            ax.semilogy(rd.t_s * 1e3, np.abs(rd.extrema_m) * 1e6, "o", ms=3, color=_MEAS, label="measured extrema")
            for s, col, lab in ((base, _BASE, "linear model"), (sel, _EXT, "extended")):
                if s is sel and not sel.effects:
                    continue
                r = s.fit.raw.blocks[("rd", j)]
                pred = rd.extrema_m * (1 + r)
                ax.semilogy(rd.t_s * 1e3, np.abs(pred) * 1e6, "-", color=col, label=lab)
        ax.set_xlabel("time [ms]")
        ax.set_ylabel("|extremum| [µm]")
        ax.legend(fontsize=7)
        return save_figure(fig, out, "ringdown", "Ring-down envelope (half-cycle extrema), measured vs models",
                           subdir="figures")


def _fig_static(d, out: Path):
    st = d.plot_data["setup"]
    prob = st.prob
    if not prob.statics:
        return None
    base, sel = d.plot_data["baseline"], d.plot_data["selected"]
    with styled():
        fig, axes = new_figure(1, 1, height_in=3.0)
        ax = axes[0, 0]
        for j, s_ in enumerate(prob.statics):
            z = s_.displacement_m
            ax.plot(z * 1e6, s_.force_N * 1e3, "o", ms=3, color=_MEAS, label="measured")
            for s, col, lab in ((base, _BASE, "linear model"), (sel, _EXT, "extended")):
                if s is sel and not sel.effects:
                    continue
                pred = s_.force_N + s.fit.raw.blocks[("st", j)]
                o = np.argsort(z)
                ax.plot(z[o] * 1e6, pred[o] * 1e3, "-", color=col, label=lab)
        ax.set_xlabel("displacement [µm]")
        ax.set_ylabel("force [mN]")
        ax.legend(fontsize=7)
        return save_figure(fig, out, "static", "Static force–displacement curve, measured vs models", subdir="figures")


def write_figures(d, out: Path) -> list:
    """Save the figures of a :class:`resonator.diagnosis.diagnose.Diagnosis` into ``out``; their FigureRecords.

    Also used by `fwnav reproduce`, which places them in its own report.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    figs = []
    if d.plot_data is not None:
        for make in (_fig_levels, _fig_residuals, _fig_features, _fig_ringdown, _fig_static):
            rec = make(d, out)
            if rec is not None:
                figs.append(rec)
    return figs


def write_report(d, out: Path) -> Path:
    """Write the figures and ``index.html`` of a :class:`resonator.diagnosis.diagnose.Diagnosis` into ``out``."""
    out = Path(out)
    figs = write_figures(d, out)
    e = html.escape
    rows = []
    for c in (d.baseline,) + tuple(d.candidates):
        g = d.baseline.heldout_rms_error_m / c.heldout_rms_error_m if c.heldout_rms_error_m > 0 else 1.0
        mark = " ★" if tuple(c.labels) == tuple(d.selected) and (c.effects or not d.selected) else ""
        rows.append(f"<tr><td>{e(' + '.join(c.labels) or 'linear baseline')}{mark}</td><td>{c.n_params}</td>"
                    f"<td>{c.bic:.1f}</td><td>{c.heldout_rms_error_m * 1e6:.3g}</td><td>{g:.3g}</td></tr>")
    params = "".join(f"<li>{e(k)} = {v['value']:.4g} ± {v['uncertainty']:.2g} {e(v.get('unit', ''))}</li>"
                     for k, v in d.selected_candidate.params.items())
    disc = "".join(f"<li{' class=sig' if x.get('significant') else ''}>{e(str(x.get('text', '')))}</li>"
                   for x in d.discrepancies)
    levels = "".join(f"<li>{e(lv)}: gain {g:.3g}</li>" for lv, g in zip(d.levels, d.gain_per_level))
    figures = "".join(f"<figure><a href='{e(f.file)}'><img src='{e(f.file)}' alt='{e(f.name)}' "
                      f"style='max-width:100%'></a><figcaption>{e(f.caption)}</figcaption></figure>" for f in figs)
    warn = "".join(f"<li>{e(w)}</li>" for w in d.warnings)
    amb = (f"<p><b>Ambiguous with:</b> {e(', '.join(d.ambiguous_with))} — {e(d.separating_measurement)}</p>"
           if d.ambiguous_with else "")
    page = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>fwnav diagnosis</title>
<style>body{{font-family:sans-serif;max-width:60em;margin:1em auto;padding:0 1em;line-height:1.4}}
table{{border-collapse:collapse}}td,th{{border:1px solid #bbb;padding:2px 8px;text-align:right}}
td:first-child{{text-align:left}}li.sig{{font-weight:bold}}figure{{margin:1em 0}}</style></head><body>
<h1>Diagnosis of the measured data</h1>
<p><b>Selected:</b> {e(', '.join(d.selected) or 'nothing — no extension earns its parameters')}.
<b>Gain</b> (held-out rms error, linear / selected): {d.gain:.3g}.</p>
<p><b>Cause:</b> {e(d.cause)}</p>{amb}
<h2>Parameters of the selected model</h2><ul>{params}</ul>
<h2>Gain per drive level</h2><ul>{levels}</ul>
<h2>What the linear model gets wrong</h2><ul>{disc}</ul>
<h2>Candidates</h2><table><tr><th>effects</th><th>parameters</th><th>BIC</th><th>held-out rms [µm]</th>
<th>gain</th></tr>{''.join(rows)}</table>
<h2>Figures</h2>{figures}
<h2>Data warnings</h2><ul>{warn or '<li>none</li>'}</ul>
</body></html>
"""
    path = out / "index.html"
    path.write_text(page, encoding="utf-8")
    return path
