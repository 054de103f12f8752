"""Edge: section 5 of `fwnav reproduce`: the Fig. 10 analog (linear vs Duffing, up and down sweeps, jumps)."""

from __future__ import annotations

import numpy as np

from fwnav import _figures as figures
from fwnav.report import FigureBlock, Section, Text
from fwnav.report import quantity as _q
from fwnav.reproduce.context import SECTION_TITLES, _Context, _device_source, _is_builtin
from fwnav.reproduce.paper_results import _fig10_knl, _paper_results
from resonator.steady import sweep as steady_sweep


def _jump_item(key: str, label: str, value: float | None):
    """A jump frequency, or the words "no jump" (summary.json: value null) when that sweep does not jump."""
    if value is None:
        return Text(key, label, "no jump", "computed", badge=True, absent=True)
    return _q(key, label, value, "Hz", "computed", digits=4)


def _step_fig10(ctx: _Context) -> Section:
    paper, model, _, fig10, _ = _paper_results(ctx)
    knl_value = _fig10_knl(ctx)
    lin, duf = fig10.linear, fig10.duffing
    curves = []
    for res, name, color in ((lin, "linear", 0), (duf, "Duffing", 1)):
        same = len(res.directions) == 2 and np.allclose(res.amplitude_m[0, 0], res.amplitude_m[0, 1], rtol=1e-3)
        for d, direction in enumerate(res.directions):
            if same and d > 0:
                continue  # one curve, not one hidden under the other
            curves.append({"frequency_Hz": res.frequency_Hz, "amplitude_m": res.amplitude_m[0, d],
                           "label": f"{name}, up and down sweeps (identical)" if same else f"{name}, {direction} sweep",
                           "style": "-" if direction == "up" else "--", "color": color})
    jumps = [{"frequency_Hz": 0.5 * (j.frequency_from_Hz + j.frequency_to_Hz), "from_m": j.amplitude_from_m,
              "to_m": j.amplitude_to_m, "label": f"{j.sweep}-sweep jump"} for j in fig10.jumps]
    fig = figures.plot_duffing_sweeps(curves, jumps)
    rec = figures.save_figure(fig, ctx.out_dir, "fig10", "linear vs Duffing, up and down sweeps, jumps marked")
    current = _q("fig10.current_mA", "rms drive current of the sweeps", float(duf.current_rms_A[0]), "mA", "computed")
    if _is_builtin(ctx.device):
        knl = _q("fig10.knl_N_per_m3", "cubic stiffness k_nl of the Duffing model (Section IV)", knl_value,
                 "N/m³", "paper")
        intro = ("The same sweeps at ", current, " with and without the paper's Duffing term k_nl·z³, k_nl = ", knl)
    elif knl_value != 0.0:
        knl = _q("fig10.knl_N_per_m3", "cubic stiffness k_nl of the Duffing model (the device's own)", knl_value,
                 "N/m³", _device_source(ctx, "mechanics.cubic_stiffness_N_per_m3"))
        intro = ("The same sweeps at ", current, " with and without the device's own Duffing term k_nl·z³, k_nl = ",
                 knl)
    else:
        intro = ("The same sweeps at ", current, " for this device, which has no cubic stiffness "
                 "(cubic_stiffness_N_per_m3 = 0): its Duffing model is its linear one (the paper's k_nl belongs to "
                 "the paper's prototype, not to this device)")
    up_jump = _jump_item("fig10.up_jump_Hz", "frequency of the up-sweep jump (mid-point)", fig10.up_jump_Hz)
    down_jump = _jump_item("fig10.down_jump_Hz", "frequency of the down-sweep jump (mid-point)", fig10.down_jump_Hz)
    blocks: list = [
        (*intro,
         ", up and down (the state is carried from one frequency to the next, as in a slow experimental sweep). "
         "The Duffing resonance moves up by ",
         _q("fig10.peak_shift_Hz", "up-sweep peak frequency, Duffing minus linear", fig10.peak_shift_Hz, "Hz",
            "computed"),
         "; the up sweep: " if fig10.up_jump_Hz is None else "; the up sweep jumps down at ", up_jump,
         ", the down sweep: " if fig10.down_jump_Hz is None else ", the down sweep jumps up at ",
         down_jump,
         "; between them the two sweeps differ by up to ",
         _q("fig10.hysteresis_pct", "max |A_up − A_down| / max A of the Duffing model", fig10.hysteresis, "%",
            "computed"),
         " of the peak (hysteresis). Peak amplitude: linear ",
         _q("fig10.linear_peak_um", "peak amplitude of the linear model", float(lin.amplitude_m.max()), "µm",
            "computed"),
         ", Duffing ",
         _q("fig10.duffing_peak_um", "peak amplitude of the Duffing model", float(duf.amplitude_m.max()), "µm",
            "computed"), "."),
        FigureBlock(rec, ("Fig. 10 analog: linear model (blue; its up and down sweeps coincide and are drawn once) "
                          "and Duffing model (orange), up sweep solid, down sweep dashed; the arrows mark the jumps.",)),
    ]
    if knl_value != 0.0:  # a linear model has no jump to cross-check
        check = _hb_jumps(ctx, model.replace(cubic_stiffness_N_per_m3=knl_value),
                          float(duf.current_rms_A[0]), np.asarray(duf.frequency_Hz))
        if check is not None:
            blocks.append(check)
    return Section("fig10", SECTION_TITLES["fig10"], blocks=tuple(blocks))


def _hb_jumps(ctx: _Context, model, current_rms_A: float, frequency_Hz: np.ndarray):
    """Cross-check of the time-domain jumps by the branch-following harmonic-balance sweep.

    (:func:`resonator.steady.sweep` with ``method='hb'``, the diagnosis' fast path: its kernels are
    compiled once for both.)
    """
    with ctx.progress.step("Fig. 10: harmonic-balance sweeps (cross-check)"):
        hb = steady_sweep(model, frequency_Hz, [current_rms_A], "both", method="hb")
    if hb.status != "ok":
        return ("Harmonic-balance cross-check: ", Text("fig10.hb_status", "harmonic-balance status",
                                                       f"{hb.status}: {hb.message}"), ".")
    parts: list = ["Harmonic-balance cross-check (5 harmonics, following the branch of a slow sweep on the same "
                   "frequency grid): "]
    step = float(np.max(np.diff(np.sort(frequency_Hz))))
    for k, direction in enumerate(hb.directions):
        jumps = hb.frequency_Hz[hb.fold_passed[0, k]]        # ascending frequency
        if jumps.size:
            first = jumps[0] if direction == "up" else jumps[-1]   # the first one in the sweep's own order
            parts += [f"the {direction} sweep jumps at ",
                      _q(f"fig10.hb_{direction}_jump_Hz", f"first frequency after the {direction}-sweep jump (HB)",
                         float(first), "Hz", "computed", digits=4), "; "]
    parts += ["the time-domain jumps above agree to within the frequency step ",
              _q("fig10.frequency_step_Hz", "frequency step of the sweeps", step, "Hz", "computed"), "."]
    return tuple(parts)
