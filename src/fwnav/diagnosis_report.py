"""Edge, private to the diagnosis: the ``--report DIR`` figures and HTML page of `fwnav diagnose`.

Files (PNG under ``figures/``):

* ``levels.png`` — measured sweeps (dots: up ●, down ○) against the linear baseline (blue) and
  the selected extension (orange), one panel per drive level: the paper's Fig. 10, generalised;
* ``residuals.png`` — residuals of both models in noise units per level;
* ``features.png`` — backbone (peak frequency vs peak amplitude) and linearity (peak amplitude vs
  drive), measured against both models;
* ``ringdown.png`` / ``static.png`` when those data are present;
* ``index.html`` — laid out by ``templates/diagnosis.html.j2``: the cause, the held-out error
  ratio, the discrepancy sentences, the candidate table and the figures (relative links, no
  external resources).

Figures go through :func:`fwnav._figures.save_figure` (every axis has a label with its unit).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from fwnav._figures import COLORS, diagnosis_curve, diagnosis_levels_figure, new_figure, save_figure, styled
from fwnav._words import (FEATURE_LABELS, backbone_words, decision_words, diagnosis_words, discrepancy_words,
                          effect_words, level_words, param_label)

__all__ = ["write_report", "write_figures"]

_BASE, _EXT, _MEAS = COLORS[0], COLORS[1], "#222222"


def _fig_levels(d, out: Path):
    name = effect_words(d.selected) or "nothing selected"
    return save_figure(diagnosis_levels_figure(d), out, "levels", f"Measured sweeps vs the linear model (blue) and "
                       f"the selected extension ({name}, orange; down sweeps dashed), per drive level",
                       subdir="figures")


def _fig_residuals(d, out: Path):
    setup = d.plot_data["setup"]
    prob = setup.prob
    noise = d.plot_data["noise"]
    with styled():
        fig, axes = new_figure(1, 2, height_in=3.4, sharey=True)
        for ax, s, title in ((axes[0, 0], d.plot_data["baseline"], "linear model"),
                             (axes[0, 1], d.plot_data["selected"], "selected model")):
            for i, b in enumerate(prob.sweeps):
                r = s.fit.raw.blocks[("amp", i)] / noise["amp"]
                ax.plot(b.frequency_Hz[b.valid], r, "o" if b.direction == "up" else "s", ms=2.5,
                        color=COLORS[b.level % len(COLORS)], mfc="none" if b.direction == "down" else None,
                        label=setup.level_labels[b.level] if b.direction == "up" else None)
            ax.axhline(0, color="k", lw=0.6)
            ax.set_title(title)
            ax.set_xlabel("frequency [Hz]")
        axes[0, 0].set_ylabel("amplitude residual [noise σ]")
        axes[0, 1].tick_params(labelleft=True)
        axes[0, 1].set_ylabel("amplitude residual [noise σ]")
        handles, labels = axes[0, 0].get_legend_handles_labels()
        fig.legend(handles, labels, loc="outside lower center", ncols=min(len(labels), 5), fontsize=8)
        return save_figure(fig, out, "residuals", "Amplitude residuals (model − measured) in units of the "
                           "estimated noise, per level (● up, ○ down)", subdir="figures")


def _peaks(f, a):
    i = int(np.nanargmax(a))
    return f[i], a[i]


def _model_peak(d, model, block):
    """Peak (frequency, amplitude in µ of the response unit) of a model at the block's level: the top of its
    stable branches when the sweeps were scored on them, else of the path a sweep follows."""
    if d.sweep_score == "branches":
        br = d.branches(block.level, model)
        a = np.where(br.stable, br.amplitude_m, -np.inf)
        i = int(np.argmax(a))
        return br.frequency_Hz[i], br.amplitude_m[i] * 1e6
    return _peaks(*diagnosis_curve(d, model, block))


def _fig_features(d, out: Path):
    setup = d.plot_data["setup"]
    prob = setup.prob
    base, sel = d.plot_data["baseline"], d.plot_data["selected"]
    rows = []
    for lv in range(len(setup.level_labels)):
        i, b = next(((i, b) for i, b in enumerate(prob.sweeps) if b.level == lv and b.direction == "up"),
                    next((i, b) for i, b in enumerate(prob.sweeps) if b.level == lv))
        fv = b.frequency_Hz[b.valid]
        fm, am = _peaks(fv, b.amplitude_m)
        fb, ab = _model_peak(d, "baseline", b)
        fe, ae = _model_peak(d, "selected", b)
        rows.append((setup.level_drives[lv], fm, am * 1e6, fb, ab, fe, ae))
    r = np.array(rows)
    lab = d.levels[0] if d.levels else ""
    # The page states currents as rms mA: so does this axis (the fit works with the peak in SI).
    declared = next(((f.get("units") or {}).get("drive_unit") for f in d.data
                     if (f.get("units") or {}).get("drive_unit")), None)
    if declared:   # the levels in the file's declared drive unit (generator volts), not an SI m/s²
        unit, scale = f"{declared} peak", 1.0
    else:
        unit, scale = ("mA rms", 1e3 / math.sqrt(2.0)) if "mA" in lab else (("N peak", 1.0) if "mN" in lab
                                                                              else ("m/s² peak", 1.0))
    r[:, 0] *= scale
    with styled():
        fig, axes = new_figure(1, 2, height_in=3.0)
        ax = axes[0, 0]
        ax.plot(r[:, 2], r[:, 1], "o", color=_MEAS, label="measured")
        ax.plot(r[:, 4], r[:, 3], "-", color=_BASE, label="linear model")
        if sel.effects:
            ax.plot(r[:, 6], r[:, 5], "-", color=_EXT, label="extended")
        ax.set_xlabel(f"peak amplitude [µ{response_unit(d)}]")
        ax.set_ylabel("peak frequency [Hz]")
        ax.set_title("backbone")
        ax.legend(fontsize=7, loc="upper left")
        ax = axes[0, 1]
        ax.loglog(r[:, 0], r[:, 2], "o", color=_MEAS, label="measured")
        ax.loglog(r[:, 0], r[:, 4], "-", color=_BASE, label="linear model")
        if sel.effects:
            ax.loglog(r[:, 0], r[:, 6], "-", color=_EXT, label="extended")
        ax.set_xlabel(f"drive [{unit}]")
        ax.set_ylabel(f"peak amplitude [µ{response_unit(d)}]")
        ax.set_title("linearity")
        _plain_log_ticks(ax)
        ax.legend(fontsize=7, loc="upper left")
        return save_figure(fig, out, "features", "Discrepancy features: resonance frequency against amplitude "
                           "(backbone) and peak amplitude against drive (linearity)", subdir="figures")


def _plain_log_ticks(ax, which: str = "xy") -> None:
    """Log axes with a few plain-number labels: matplotlib's minor labels overlap on short decades."""
    from matplotlib.ticker import LogLocator, NullFormatter, ScalarFormatter

    for axis in [a for name, a in (("x", ax.xaxis), ("y", ax.yaxis)) if name in which]:
        axis.set_major_locator(LogLocator(base=10.0, subs=(1.0, 2.0, 5.0)))
        fmt = ScalarFormatter()
        fmt.set_scientific(False)
        axis.set_major_formatter(fmt)
        axis.set_minor_formatter(NullFormatter())


def _fig_ringdown(d, out: Path):
    setup = d.plot_data["setup"]
    prob = setup.prob
    if not prob.ringdowns:
        return None
    base, sel = d.plot_data["baseline"], d.plot_data["selected"]
    with styled():
        fig, axes = new_figure(1, 1, height_in=3.0)
        ax = axes[0, 0]
        for j, rd in enumerate(prob.ringdowns):
            ax.semilogy(rd.t_s * 1e3, np.abs(rd.extrema_m) * 1e6, "o", ms=3, color=_MEAS,
                        label="measured extrema" if j == 0 else None)
            for s, col, lab in ((base, _BASE, "linear model"), (sel, _EXT, "extended")):
                if s is sel and not sel.effects:
                    continue
                r = s.fit.raw.blocks[("rd", j)]
                pred = rd.extrema_m * (1 + r)
                # The models may coincide: the linear one wide and pale underneath stays visible.
                wide = s is base
                # one line through the maxima, one through the minima: the two envelopes. A single line
                # through all |extrema| zigzags between them wherever the signal has an offset.
                for k, side in enumerate((pred > 0, pred < 0)):
                    ax.semilogy(rd.t_s[side] * 1e3, np.abs(pred[side]) * 1e6, "-" if k == 0 else "--", color=col,
                                label=lab if (j == 0 and k == 0) else None, lw=3.2 if wide else 1.3,
                                alpha=0.55 if wide else 1.0, zorder=1 if wide else 2)
        ax.set_xlabel("time [ms]")
        ax.set_ylabel(f"|extremum| [µ{response_unit(d)}]")
        _plain_log_ticks(ax, "y")
        ax.legend(fontsize=7, loc="upper right")
        return save_figure(fig, out, "ringdown", "Ring-down envelopes (half-cycle extrema; maxima solid, minima "
                           "dashed), measured vs the linear model (wide, pale blue) and the extension (orange)",
                           subdir="figures")


def _fig_static(d, out: Path):
    setup = d.plot_data["setup"]
    prob = setup.prob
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
        ax.set_xlabel(f"displacement [µ{response_unit(d)}]")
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


def _number(value: float, unit: str = "") -> tuple[str, str]:
    """(text, unit) in the page's format: the engineering prefix of the one formatter (emfield.units)."""
    from emfield.units import format_number, scale_for

    if unit in ("", "1"):
        return format_number(float(value)), ""
    factor, shown = scale_for(float(value), unit)
    return format_number(float(value) / factor), shown


def _uncertainty(value: float, unit: str) -> str:
    from emfield.units import format_sigma, scale_for

    factor, shown = scale_for(float(value), unit)
    return f"{format_sigma(float(value) / factor)} {shown if shown not in ('', '1') else ''}".strip()


def response_unit(d) -> str:
    """The declared sensor unit of the amplitudes (``# response_unit = strain``), else "m"."""
    return d.response_unit


def _param_rows(d) -> list[dict]:
    """The selected model's parameters; in sensor units the mass is only nominal, so the mass-scaled
    ones are shown per unit mass (k_nl/m in 1/(s²·strain²)) and the mass and the force gain not at all."""
    from resonator.diagnosis.common.parameters import PARAMETERS, per_mass

    unit_r = response_unit(d)
    params = d.selected_candidate.params
    mass = params.get("mass_kg", {}).get("value")
    rows = []
    for name, v in params.items():
        _, label = param_label(name)
        unit = str(v.get("unit", ""))
        value, unc = float(v["value"]), v.get("uncertainty")
        if unit_r != "m":
            if name in ("mass_kg", "gain"):
                continue
            scaled = per_mass(name, value, float(unc if unc is not None else math.nan), mass, unit_r)
            if scaled is not None:
                symbol, value, unc, unit = scaled
                label = f"{label} per unit mass, {symbol}"
        elif name == "gain" and unit == "kg":   # a base-acceleration drive: the gain is the moving mass
            label = PARAMETERS["base_gain_kg"].label
        elif name == "gain_per_mass" and unit == "1":
            label += " (dimensionless for a base acceleration)"
        text, shown = _number(value, unit)
        if unc is None or not np.isfinite(float(unc)):
            unc_text = ""
        elif float(unc) == 0.0:
            unc_text = "fixed at the device's value"
        else:
            unc_text = _uncertainty(float(unc), unit)
        rows.append({"label": label, "value": text, "unit": shown, "uncertainty": unc_text})
    return rows


def page_data(d) -> dict:
    """What the diagnosis page shows, as plain data for ``templates/diagnosis.html.j2``."""
    from emfield.units import format_number
    params = _param_rows(d)
    candidates = []
    for c in (d.baseline,) + tuple(d.candidates):
        ratio = d.baseline.heldout_rms_error_m / c.heldout_rms_error_m if c.heldout_rms_error_m > 0 else 1.0
        candidates.append({"label": effect_words(c.labels) or "linear baseline", "n_params": c.n_params,
                           "bic": format_number(c.bic, 4), "heldout_um": format_number(c.heldout_rms_error_m * 1e6),
                           "ratio": format_number(ratio),
                           "decision": (decision_words({"labels": c.labels, "decision": c.decision}).split(": ", 1)[-1]
                                        if c.decision else "the reference of every candidate"),
                           "selected": tuple(c.labels) == tuple(d.selected) and bool(c.effects or not d.selected)})
    return {
        "selected": effect_words(d.selected) if d.selected else "nothing — no extension earns its parameters",
        "error_ratio": format_number(d.gain),
        "cause": diagnosis_words(d.cause),
        "ambiguous": (f"{effect_words(d.ambiguous_with)} — {d.separating_measurement}" if d.ambiguous_with else ""),
        "params": params,
        "levels": [{"label": lv, "ratio": format_number(g)} for lv, g in zip(d.levels, d.gain_per_level)],
        "discrepancies": [{"label": FEATURE_LABELS.get(str(x.get("feature")), str(x.get("feature", ""))),
                           "significant": bool(x.get("significant")), "words": discrepancy_words(x)}
                          for x in d.discrepancies],
        "candidates": candidates,
        "response_micro": "µ" + response_unit(d),
        "backbone": backbone_words(d.backbone) if d.backbone else "",
        "level_findings": [level_words(f) for f in d.level_findings if f["significant"]],
        "warnings": list(d.warnings),
    }


def write_report(d, out: Path) -> Path:
    """Write the figures and ``index.html`` of a :class:`resonator.diagnosis.diagnose.Diagnosis` into ``out``."""
    from fwnav.report import template_environment

    out = Path(out)
    data = page_data(d)
    data["figures"] = [{"file": f.file, "name": f.name, "caption": f.caption} for f in write_figures(d, out)]
    path = out / "index.html"
    path.write_text(template_environment().get_template("diagnosis.html.j2").render(**data), encoding="utf-8")
    return path
