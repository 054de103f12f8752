"""Section 6 of `fwnav reproduce`: the Fig. 11 analog (power per Bond Graph element over a cycle)."""

from __future__ import annotations

import numpy as np

from fwnav import _figures as figures
from fwnav.report import FigureBlock, Section, Table, Text
from fwnav.report import quantity as _q
from fwnav.reproduce.context import SECTION_TITLES, _Context
from fwnav.reproduce.efficiency import _snap
from fwnav.reproduce.paper_results import _paper_results


def _step_fig11(ctx: _Context) -> Section:
    _, _, _, _, s5 = _paper_results(ctx)
    return _fig11_section(ctx, s5.ledger, (" (the paper's linear model at the displacement peak, the operating point "
                                           "of the Section V table)",))


_ELECTRICAL_ELEMENTS = ("source", "R_b", "L", "MGY")
_MECHANICAL_ELEMENTS = ("MGY", "mass", "spring_k", "spring_knl", "spring_k2", "R_eq", "c2", "Fc")
_ELEMENT_WORDS = {
    "source": "source S_f (U·i)", "R_b": "coil resistance R_b (Joule)", "L": "coil inductance L",
    "MGY": "gyrator MGY (k_em·ż·i)", "mass": "mass I (m·z̈·ż)", "spring_k": "spring C, k·z·ż",
    "spring_knl": "spring C, k_nl·z³·ż", "spring_k2": "spring C, k2·z²·ż", "R_eq": "damping R_eq (R_eq·ż²)",
    "c2": "quadratic damping c2·|ż|³", "Fc": "Coulomb friction Fc·tanh(ż/v_s)·ż",
}


def _last_cycle(ledger) -> slice:
    t = np.asarray(ledger.time_s)
    period = 1.0 / ledger.frequency_Hz
    start = int(np.searchsorted(t, t[-1] - period * (1.0 + 1e-9)))
    return slice(max(0, start), t.size)


def _snap_mean(mean_W: float, source_W: float) -> tuple:
    value, note = _snap(mean_W, source_W)
    return value, "µW", "computed", None, note


def _fig11_section(ctx: _Context, ledger, context: tuple) -> Section:
    """Fig. 11 analog from a :class:`resonator.power.PowerLedger` (instantaneous and mean powers)."""
    cyc = _last_cycle(ledger)
    present = [n for n in ledger.power_W if np.any(np.asarray(ledger.power_W[n]) != 0.0) or n in ("source", "MGY")]
    groups = {
        "electromagnetic side: source → R_b, L, MGY": [n for n in _ELECTRICAL_ELEMENTS if n in present],
        "mechanical side: MGY → mass, springs, dampers": [n for n in _MECHANICAL_ELEMENTS if n in present],
    }
    fig = figures.plot_power_cycle(np.asarray(ledger.time_s)[cyc], {n: np.asarray(ledger.power_W[n])[cyc] for n in present},
                             groups)
    rec_cycle = figures.save_figure(fig, ctx.out_dir, "fig11_cycle", "instantaneous power per element over one cycle")
    means = {_ELEMENT_WORDS.get(e.name, e.name): _snap(e.mean_W, ledger.power_source_W)[0]
             for e in ledger.elements if e.name in present}
    rec_bars = figures.save_figure(figures.plot_power_bars(means), ctx.out_dir, "fig11_bars",
                             "cycle-mean power per Bond Graph element")
    rows = []
    for e in ledger.elements:
        if e.name not in present:
            continue
        k = f"fig11.{e.name}"
        rows.append((
            Text(f"{k}.element", "element", _ELEMENT_WORDS.get(e.name, e.name)),
            Text(f"{k}.kind", "Bond Graph type", e.kind),
            _q(f"{k}.mean_uW", f"cycle-mean power, {e.name}", *_snap_mean(e.mean_W, ledger.power_source_W)),
            _q(f"{k}.rms_uW", f"rms power, {e.name}", e.rms_W, "µW", "computed"),
            _q(f"{k}.amplitude_uW", f"half peak-to-peak power, {e.name}", e.amplitude_W, "µW", "computed"),
            _q(f"{k}.stored_nJ", f"mean stored energy, {e.name}", e.stored_energy_mean_J, "nJ", "computed")
            if e.stored_energy_mean_J else None,
        ))
    drive = (_q("fig11.current_rms_mA", "rms drive current of the ledger", ledger.current_rms_A, "mA", "computed"),
             _q("fig11.frequency_Hz", "drive frequency of the ledger", ledger.frequency_Hz, "Hz", "computed", digits=4))
    return Section("fig11", SECTION_TITLES["fig11"], blocks=(
        ("Power into every element of the Bond Graph (positive = the element receives power; the source's is the "
         "power it delivers), from the time-domain steady state at ", drive[0], " and ", drive[1], *context,
         ". Energy closure over the recorded cycles |∫P_a − ΔE_stored − ∫P_diss| / ∫|P_a| = ",
         _q("fig11.closure_residual", "energy closure residual of the ledger", ledger.closure_residual, "",
            "computed", digits=2), "."),
        FigureBlock(rec_cycle, ("Instantaneous power over one drive cycle: electromagnetic side (top: the source "
                                "feeds the Joule loss and the gyrator) and mechanical side (bottom: the gyrator feeds "
                                "the mass and the springs, which only exchange energy, and the damping).",)),
        FigureBlock(rec_bars, ("Cycle means: the inertial and elastic elements average to zero; the input splits "
                               "into the Joule loss and the mechanical damping.",)),
        Table("fig11-table", ("Power per element (instantaneous power statistics over the recorded cycles).",),
              ("element", "type", "cycle mean", "rms", "half peak-to-peak", "mean stored energy"), tuple(rows)),
    ))
