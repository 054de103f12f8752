"""Section 7 of `fwnav reproduce`: Section V's efficiency table, ours next to the paper's."""

from __future__ import annotations

import re

from fwnav._words import slug, unicode_text
from fwnav.report import Quantity, Section, Table, Text
from fwnav.report import quantity as _q
from fwnav.reproduce.context import SECTION_TITLES, _Context, _is_builtin
from fwnav.reproduce.kem import _rest_quantity
from fwnav.reproduce.paper_results import _paper_results

# Cycle means below this fraction of the input power are integration round-off of a true zero.
ROUND_OFF_FRACTION = 1e-6


# Section V rows of resonator.paper: key, label, and where the paper column comes from. "derived": the
# paper does not print the number; it follows from the values it does print.
_S5_ROWS = {
    "current I_rms": ("current_rms", "rms current I_rms", "paper"),
    "frequency": ("frequency", "operating frequency", "derived"),
    "R_b": ("R_b", "coil resistance R_b", "derived"),
    "P_a": ("P_a", "input power P_a", "paper"),
    "U_rms": ("U_rms", "rms voltage U_rms", "paper"),
    "P_m = <F_e z'>": ("P_m", "mechanical power P_m = ⟨F_e ż⟩", "derived"),
    "P_u (active <P_I + P_C>)": ("P_u_active", "useful power P_u, active ⟨P_I + P_C⟩", "paper"),
    "P_u (rms of P_I + P_C)": ("P_u_rms", "useful power P_u, rms of P_I + P_C", "paper"),
    "P_u (amplitude of P_I + P_C)": ("P_u_amplitude", "useful power P_u, amplitude of P_I + P_C", "paper"),
    "P_u (reactive of I + C)": ("P_u_reactive", "useful power P_u, reactive power of I + C", "paper"),
    "eta_e": ("eta_e", "electromagnetic efficiency η_e", "derived"),
    "eta_t (active)": ("eta_t_active", "total efficiency η_t, active", "paper"),
    "eta_t (rms reading)": ("eta_t_rms", "total efficiency η_t, rms reading", "paper"),
    "Joule share of losses": ("joule_share", "Joule share of the losses", "paper"),
    "mechanical share (active)": ("mechanical_share_active", "mechanical share, active", "paper"),
    "mechanical share (rms reading)": ("mechanical_share_rms", "mechanical share, rms reading", "paper"),
}


def _s5_row(quantity_name: str) -> tuple[str, str, str]:
    return _S5_ROWS.get(quantity_name, (slug(quantity_name), unicode_text(quantity_name), "paper"))


# Section V row units (as resonator.paper gives them, SI) -> display unit.
_S5_DISPLAY = {"A": "mA", "Hz": "Hz", "ohm": "mΩ", "W": "µW", "V": "mV", "1": "%"}


def _snap(value: float, scale: float) -> tuple[float, str]:
    """A cycle mean that vanishes up to integration round-off is shown as the 0 it is, with a note."""
    if abs(value) <= ROUND_OFF_FRACTION * abs(scale):
        return 0.0, f"|value| ≤ {ROUND_OFF_FRACTION:g} of the input power: zero up to round-off ({value:.2e})"
    return value, ""


def _s5_quantity(key: str, label: str, value: float, unit: str, source: str, power_scale_W: float) -> Quantity:
    display = _S5_DISPLAY.get(unit, unit)
    digits = None if source == "paper" else 3
    note = ""
    if source == "computed" and unit in ("W", "1"):
        value, note = _snap(value, power_scale_W if unit == "W" else 1.0)
    return _q(key, label, value, display, source, digits=digits, note=note)


# "(paper: implied by P_a/I²)": how a definition reads next to the paper's number.
_PAPER_CLAUSE = re.compile(r" \(paper: [^)]*\)")


def _device_efficiency(ctx: _Context, s5) -> Section:
    """Section V's ledger for another device: its own numbers and definitions, no paper column."""
    led = s5.ledger
    rows = []
    for r in s5.rows:
        slug, label, _ = _s5_row(r.quantity)
        k = f"efficiency.rows.{slug}"
        rows.append((
            Text(f"{k}.quantity", "quantity", label, "computed"),
            _s5_quantity(f"{k}.ours", f"{label}, this device", r.ours, r.unit, "computed", led.power_source_W),
            Text(f"{k}.definition", "definition", unicode_text(_PAPER_CLAUSE.sub("", r.definition)), "computed"),
        ))
    return Section("efficiency", "7. Section V analysis — efficiency of this device", blocks=(
        ("At ", _q("efficiency.current_mA", "rms drive current of Section V", led.current_rms_A, "mA", "paper",
                   note="the paper's Section V operating current, applied to this device"),
         " rms and the displacement peak of the linear model, the ledger gives P_a = ",
         _q("efficiency.ours.P_a_uW", "input power P_a, ours", led.power_source_W, "µW", "computed"),
         ", η_e = ",
         _q("efficiency.ours.eta_e_pct", "electromagnetic efficiency η_e = P_m/P_a, ours", led.eta_e, "%", "computed"),
         " and a Joule share of the losses of ",
         _q("efficiency.ours.joule_share_pct", "Joule share of the losses, ours", led.joule_share, "%", "computed"),
         ". Every power figure depends on the rest offset ", _rest_quantity(ctx.device, ctx.given),
         ", which sets k_em at rest."),
        Table("efficiency-table", ("Section V quantities of this device, with their definitions (linear model, "
                                   "constant k_em at rest, time-domain steady state).",),
              ("quantity", "this device", "definition"), tuple(rows)),
        ("Energy closure of the ledger: ",
         _q("efficiency.closure", "energy closure residual (tight DOPRI5 ledger)", led.closure_residual, "",
            "computed", digits=2), "."),
    ))


def _step_efficiency(ctx: _Context) -> Section:
    paper, model, _, _, s5 = _paper_results(ctx)
    if not _is_builtin(ctx.device):
        return _device_efficiency(ctx, s5)
    rows = []
    led = s5.ledger
    for r in s5.rows:
        slug, label, paper_source = _s5_row(r.quantity)
        k = f"efficiency.rows.{slug}"
        rows.append((
            Text(f"{k}.quantity", "quantity", label, "computed"),
            _s5_quantity(f"{k}.paper", f"{label}, paper", r.paper, r.unit, paper_source, 0.0),
            _s5_quantity(f"{k}.ours", f"{label}, ours", r.ours, r.unit, "computed", s5.ledger.power_source_W),
            Text(f"{k}.definition", "definition", unicode_text(r.definition), "computed"),
            Text(f"{k}.note", "why they differ", unicode_text(r.note), "computed") if r.note else None,
        ))
    headline = (
        _q("efficiency.ours.P_a_uW", "input power P_a, ours", led.power_source_W, "µW", "computed"),
        _q("efficiency.paper.P_a_uW", "input power P_a, paper", paper.PAPER_SECTION5["P_a_W"], "µW", "paper"),
        _q("efficiency.ours.eta_e_pct", "electromagnetic efficiency η_e = P_m/P_a, ours", led.eta_e, "%", "computed"),
        _q("efficiency.ours.joule_share_pct", "Joule share of the losses, ours", led.joule_share, "%", "computed"),
        _q("efficiency.paper.joule_share_pct", "Joule share of the losses, paper", paper.PAPER_SECTION5["joule_share"],
           "%", "paper"),
        _q("efficiency.paper.eta_t_pct", "total efficiency η_t, paper", paper.PAPER_SECTION5["eta_t"], "%", "paper"),
    )
    blocks: list = [
        ("At ", _q("efficiency.current_mA", "rms drive current of Section V", s5.ledger.current_rms_A, "mA",
                   "paper"),
         " rms and the displacement peak of the linear model, our ledger gives P_a = ", headline[0],
         " (paper ", headline[1], "), η_e = ", headline[2], ", a Joule share of ", headline[3], " (paper ",
         headline[4], "). The paper's total efficiency ", headline[5],
         " uses a useful power \"P_u = P_I + P_C\" whose active (cycle-mean) value is zero in steady state; the "
         "rows below show every reading of it next to the active-power definitions. Every power figure of this "
         "section depends on the rest offset ", _rest_quantity(ctx.device, ctx.given),
         ", which sets k_em at rest; the paper does not state it."),
        Table("efficiency-table", ("Section V: the paper's numbers and ours, with the definitions (ours: linear "
                                   "model, constant k_em at rest, time-domain steady state).",),
              ("quantity", "paper", "ours", "definition", "why they differ"), tuple(rows)),
    ]
    best = s5.best_reading
    if best:
        blocks.append((
            "The reading that reproduces the paper's numbers best: P_u = ",
            Text("efficiency.best.reading", "reading of P_u that fits the paper best", str(best["reading"]),
                 "computed", badge=True),
            " of P_I + P_C at ",
            _q("efficiency.best.frequency_Hz", "frequency where our mechanical share equals the paper's 27 %",
               best["frequency_Hz"], "Hz", "computed", digits=4),
            ", where P_u = ", _q("efficiency.best.P_u_uW", "P_u in that reading", best["P_u_W"], "µW", "computed"),
            " (paper ", _q("efficiency.paper.P_u_uW", "useful power P_u, paper", paper.PAPER_SECTION5["P_u_W"], "µW",
                           "paper"), "), η_t = ",
            _q("efficiency.best.eta_t_pct", "total efficiency η_t = P_u/P_a in that reading",
                                          best["eta_t"], "%", "computed"),
            " and the Joule share ", _q("efficiency.best.joule_share_pct", "Joule share in that reading",
                                        best["joule_share"], "%", "computed"),
            "; a coupling k_em = ", _q("efficiency.best.kem_mN_per_A", "k_em that would give exactly P_u = 4.6 µW",
                                       best["kem_for_paper_P_u_N_per_A"], "mN/A", "computed"),
            " would give exactly the paper's P_u."))
    blocks.append(Table("efficiency-explanations", ("Why our numbers differ from the paper's.",), ("explanation",),
                        tuple((Text(f"efficiency.explanations.{k + 1}", "explanation", unicode_text(text)),)
                              for k, text in enumerate(s5.explanation))))
    blocks.append(("Energy closure of the ledger: ",
                   _q("efficiency.closure", "energy closure residual (tight DOPRI5 ledger)", led.closure_residual, "",
                      "computed", digits=2), ". ",
                   Text("efficiency.message", "ledger summary", s5.message), "."))
    return Section("efficiency", SECTION_TITLES["efficiency"], blocks=tuple(blocks))
