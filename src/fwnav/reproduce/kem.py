"""Section 1 of `fwnav reproduce`: the k_em(s) tables, per turn against the paper's sliding average."""

from __future__ import annotations

import time

import numpy as np

from emfield.cache import get_table, table_path
from emfield.coupling import SLIDING_RADII
from emfield.table import table_spec
from fwnav import _figures as figures
from fwnav.report import FigureBlock, Quantity, Section, Table, Text
from fwnav.report import quantity as _q
from fwnav.reproduce.context import SECTION_TITLES, _Context, _is_builtin


def _rest_quantity(dev, given: frozenset = frozenset()) -> Quantity:
    """The rest offset: the paper does not state it; every Section V power figure depends on it."""
    rest = float(dev.mechanics.rest_offset_m) if dev.mechanics is not None else 0.0
    label = "rest offset s_rest (magnet centre − coil centre)"
    if _is_builtin(dev):
        return _q("device.rest_offset_mm", label, rest, "mm", "assumed",
                  note="not stated in the paper; chosen where |k_em| peaks, as its constant-k_em model presumes")
    if "mechanics.rest_offset_m" in given:
        return _q("device.rest_offset_mm", label, rest, "mm", "given", note=f"from the device file {dev.source}")
    return _q("device.rest_offset_mm", label, rest, "mm", "assumed",
              note=f"not in the device file {dev.source}: the default 0")


def _step_kem(ctx: _Context) -> Section:
    dev = ctx.device.require("magnet", "coil")
    cached = table_path(table_spec(dev, method="per_turn"), ctx.config.cache_dir).is_file()
    with ctx.progress.step("k_em(s) table, per turn " + ("(from the cache)" if cached else "(building)")):
        t0 = time.perf_counter()
        per_turn = get_table(dev, method="per_turn", cache_dir=ctx.config.cache_dir)
        build_s = time.perf_counter() - t0
    sliding = {}
    for radius in SLIDING_RADII:  # "inner" (the paper's R) first
        with ctx.progress.step(f"k_em(s) table, sliding average (R = {radius})"):
            sliding[radius] = get_table(dev, method="sliding_average", sliding_radius=radius,
                                         cache_dir=ctx.config.cache_dir)
    ctx.tables = {"per_turn": per_turn, **{f"sliding_{r}": t for r, t in sliding.items()}}
    s = np.asarray(per_turn.z_m)
    rest = float(dev.mechanics.rest_offset_m) if dev.mechanics is not None else 0.0
    kem_pt = np.asarray(per_turn.kem_N_per_A)
    # k_em is odd about the coil centre: report the extremum on the side of the rest position.
    side = s * (1.0 if rest >= 0.0 else -1.0) >= 0.0
    i_peak = int(np.flatnonzero(side)[np.argmax(np.abs(kem_pt[side]))])
    peak = float(kem_pt[i_peak])
    rest_pt = float(per_turn.kem_at(np.array([rest]))[0])

    rows = [(
        Text("kem.per_turn.method", "method", "per turn (fwnav default): Σ 2π r_i B̄_r,i", "computed"),
        _q("kem.per_turn.rest_mN_per_A", "k_em at the rest offset, per turn", rest_pt, "mN/A", "computed"),
        _q("kem.per_turn.peak_mN_per_A", "extremum of k_em on the rest side, per turn", peak, "mN/A", "computed"),
        _q("kem.per_turn.peak_at_mm", "s of the extremum, per turn", float(s[i_peak]), "mm", "computed"),
        None, None,
    )]
    curves = {"per turn": kem_pt}
    diff_quantities = {}
    for radius, tab in sliding.items():
        kem_sa = np.asarray(tab.kem_at(s))
        rest_sa = float(tab.kem_at(np.array([rest]))[0])
        j = int(np.flatnonzero(side)[np.argmax(np.abs(kem_sa[side]))])
        rel_rest = (rest_sa - rest_pt) / rest_pt
        max_diff = float(np.max(np.abs(kem_sa - kem_pt)))
        label = ("sliding average, R = inner radius (paper)" if radius == "inner"
                 else "sliding average, R = mean turn radius")
        curves[label] = kem_sa
        k = f"kem.sliding_{radius}"
        diff_quantities[radius] = (
            _q(f"{k}.rest_rel_diff_pct", f"k_em at rest, {label}, relative to per turn", rel_rest, "%", "computed"),
            _q(f"{k}.max_abs_diff_mN_per_A", f"largest |k_em difference| over the table, {label}", max_diff,
               "mN/A", "computed"),
        )
        rows.append((
            Text(f"{k}.method", "method", label, "computed"),
            _q(f"{k}.rest_mN_per_A", f"k_em at the rest offset, {label}", rest_sa, "mN/A", "computed"),
            _q(f"{k}.peak_mN_per_A", f"extremum of k_em on the rest side, {label}", float(kem_sa[j]), "mN/A",
               "computed"),
            _q(f"{k}.peak_at_mm", f"s of the extremum, {label}", float(s[j]), "mm", "computed"),
            *diff_quantities[radius],
        ))
    rest_q = _rest_quantity(dev, ctx.given)
    fig = figures.plot_kem(s, curves, "per turn", rest)
    rec = figures.save_figure(fig, ctx.out_dir, "kem", "k_em(s) per turn and the sliding average; differences below")
    d_inner = diff_quantities["inner"]
    return Section("kem", SECTION_TITLES["kem"], blocks=(
        ("The coupling k_em(s) is the axial force on the magnet per ampere of coil current, as a function of "
         "s = magnet centre − coil centre. fwnav computes it per turn (each turn at its own radius and height, "
         "B_r averaged over the wire cross-section); the paper used B_r at a fixed radial distance, averaged "
         "over the coil height (a sliding average) times 2πRn. At the rest offset ", rest_q,
         " the paper's sliding average (R = inner radius) differs from the per-turn value by ", d_inner[0],
         "; the largest difference over the whole table is ", d_inner[1], ". The difference is not small: "
         "it changes the force gain, hence every amplitude and power below (which use the per-turn value)."),
        Table("kem-table", ("k_em(s) by method (extremum on the side of the rest position; k_em is odd in s); "
                           "differences are against the per-turn table.",),
              ("method", "k_em at rest", "extremum of k_em", "at s", "rel. difference at rest", "max |difference|"),
              tuple(rows)),
        FigureBlock(rec, ("k_em(s) by method (top) and the sliding averages minus the per-turn table (bottom); the "
                          "dotted line is the rest offset.",)),
        ("Per-turn table: ", Text("kem.per_turn.cache", "table origin",
                                  "loaded from the cache" if cached else "built in this run (now cached)"), " (",
         _q("kem.per_turn.get_s", "time to obtain the per-turn table", build_s, "s", "computed"), ") at ",
         Text("kem.per_turn.path", "table file", str(getattr(per_turn, "path", "")) or "(not stored)"), "."),
    ))
