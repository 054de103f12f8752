"""Section 4 of `fwnav reproduce`: the Fig. 8 analog (linear response)."""

from __future__ import annotations

from fwnav import _figures as figures
from fwnav._words import slug
from fwnav.report import FigureBlock, Section, Table
from fwnav.report import quantity as _q
from fwnav.reproduce.context import SECTION_TITLES, _Context, _is_builtin
from fwnav.reproduce.paper_results import _paper_results


def _step_fig8(ctx: _Context) -> Section:
    paper, model, fig8, _, _ = _paper_results(ctx)
    sw = fig8.sweep
    up = sw.directions.index("up")
    labels = [f"{i * 1e3:g} mA rms" for i in sw.current_rms_A]
    fig = figures.plot_amplitude_sweeps(sw.frequency_Hz, [sw.amplitude_m[a, up] for a in range(len(labels))], labels,
                                  marker_Hz=fig8.natural_frequency_Hz, marker_label="f1 = √(k/m)/2π")
    rec = figures.save_figure(fig, ctx.out_dir, "fig8", "linear model: amplitude vs frequency for several currents")
    rows = tuple(
        (_q(f"fig8.level_{slug(labels[a])}.current_mA", "rms drive current", float(i), "mA", "computed"),
         _q(f"fig8.level_{slug(labels[a])}.peak_um", f"peak amplitude at {labels[a]}", float(sw.amplitude_m[a, up].max()), "µm",
            "computed"),
         _q(f"fig8.level_{slug(labels[a])}.peak_Hz", f"frequency of the peak at {labels[a]}", float(fig8.peak_frequency_Hz[a]), "Hz",
            "computed", digits=5))
        for a, i in enumerate(sw.current_rms_A)
    )
    return Section("fig8", SECTION_TITLES["fig8"], blocks=(
        ("The paper's linear model (" + ("Table 2 values" if _is_builtin(ctx.device) else "the device's mechanics")
         + ", constant k_em at rest = ",
         _q("fig8.kem_rest_mN_per_A", "constant k_em of the linear model (per-turn table at rest)",
            model.kem_rest_N_per_A, "mN/A", "computed"),
         ") driven by sinusoidal currents, time-domain steady state at every frequency. Its resonance "
         "f1 = √(k/m)/2π = ", _q("fig8.f1_Hz", "undamped natural frequency of the linear model",
                                 fig8.natural_frequency_Hz, "Hz", "computed", digits=4),
         *((" (paper: ", _q("fig8.paper_f1_Hz", "paper's resonance", fig8.paper_resonance_Hz, "Hz", "paper"), ")")
           if _is_builtin(ctx.device) else ()),
         "; the displacement peaks at the damped peak for every current — the peak frequencies differ by ",
         _q("fig8.peak_spread_Hz", "spread of the peak frequencies over the currents", fig8.peak_spread_Hz, "Hz",
            "computed", digits=2),
         ": independent of the amplitude, as the paper states."),
        FigureBlock(rec, ("Fig. 8 analog: magnet displacement amplitude (half peak-to-peak) vs drive frequency for "
                          "each rms current; the dotted line is f1.",)),
        Table("fig8-table", ("Peak of each curve.",), ("current", "peak amplitude", "at frequency"), rows),
    ))
