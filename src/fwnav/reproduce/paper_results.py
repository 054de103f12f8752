"""The paper's Sections IV-V (:mod:`resonator.paper`), computed once for the sections 4-7 of
`fwnav reproduce` that show them.
"""

from __future__ import annotations

from resonator import paper
from fwnav.reproduce.context import _Context, _is_builtin


def _paper_results(ctx: _Context):
    """Fig. 8, Fig. 10 and Section V of :mod:`resonator.paper`, computed once for four sections."""
    if ctx.paper is None:
        dev = ctx.device.require("mechanics")
        model = paper.paper_model(dev, ctx.tables.get("per_turn"))  # the paper's linear, constant-k_em model
        with ctx.progress.step("Fig. 8 analog: linear sweeps"):
            fig8 = paper.fig8(model)
        with ctx.progress.step("Fig. 10 analog: linear vs Duffing, up and down"):
            fig10 = paper.fig10(model, cubic_stiffness_N_per_m3=_fig10_knl(ctx))
        with ctx.progress.step("Section V: power ledger and the reading of P_u"):
            s5 = paper.section5(model)
        ctx.paper = (paper, model, fig8, fig10, s5)
    return ctx.paper


def _fig10_knl(ctx: _Context) -> float:
    """k_nl of the Fig. 10 Duffing model: the paper's (Section IV) for the prototype, else the device's own."""
    if _is_builtin(ctx.device):
        return paper.PAPER_CUBIC_STIFFNESS_N_PER_M3
    return float(ctx.device.require("mechanics").mechanics.cubic_stiffness_N_per_m3)
