"""The steps of `fwnav reproduce` in order, its inputs, its result and the report it writes."""

from __future__ import annotations

import dataclasses
import datetime as _dt
import json
import logging
import os
import platform
import re
import sys
import time
import traceback
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from emfield import coupling as em_coupling
from emfield.cache import get_table, table_path
from emfield.coupling import SLIDING_RADII, effective_resistance_ohm
from emfield.device import load_device
from emfield.errors import InputError
from emfield.inductance import inductance_report
from emfield.table import table_spec
from fwnav._jit import COMMAND_GROUPS, ensure_compiled
from fwnav.diagnosis_report import write_figures
from resonator import paper
from resonator.diagnosis.diagnose import diagnose
from resonator.diagnosis.measured import read_measured_set
from resonator.hb import sweep_hb
from resonator.results import result_repr
from resonator.model import Model
from resonator.paper import PAPER_RESONANCE_HZ
from fwnav import _figures as figures
from fwnav._outputs import check_output_folder, output_folder, writing
from fwnav._words import (FEATURE_LABELS, diagnosis_words, discrepancy_words, effect_words, param_label, slug,
                          unicode_text)
from fwnav.progress import Progress, StepRecord
from fwnav.report import (
    Document,
    FigureBlock,
    Quantity,
    Range,
    ReportFiles,
    Section,
    Table,
    Text,
    summary_dict,
    write_report,
)
from fwnav.report import quantity as _q

__all__ = [
    "ReproduceConfig",
    "ReproduceResult",
    "reproduce",
    "PAPER_TABLE2",
    "DEFAULT_OUT_DIR",
    "example_data_paths",
]

log = logging.getLogger(__name__)

DEFAULT_OUT_DIR = Path("results")
# Cycle means below this fraction of the input power are integration round-off of a true zero.
ROUND_OFF_FRACTION = 1e-6
EXAMPLE_DATA_DIR = "example"  # under fwnav/data/: the bundled synthetic measurement set
_ANSI_ESCAPE = re.compile(r"\x1b\[[0-9;]*m")  # numba colours its error messages
MAX_ERROR_CHARS = 400  # of an internal error message shown on the page (the traceback has it all)
# Paper, Table 2: (theoretical range or None, measured range, used value) in SI units.
PAPER_TABLE2: dict[str, tuple[tuple[float, float] | None, tuple[float, float], float]] = {
    "stiffness_N_per_m": ((17.0, 37.8), (18.7, 19.6), 19.1),
    "mass_kg": ((6.16e-6, 7.04e-6), (5.97e-6, 6.85e-6), 6.78e-6),
    "damping_N_s_per_m": (None, (0.00045, 0.001), 0.00085),
}
PAPER_MEAN_MASS_KG = 6.29e-6  # Section III.B.2: mean of the 13 weighed samples
SECTION_TITLES = {
    "kem": "1. Electromagnetic coupling k_em(s): per turn vs the paper's sliding average",
    "table1": "2. Table 1 — coil resistance",
    "table2": "3. Table 2 — mechanical values and the first resonance",
    "fig8": "4. Fig. 8 analog — linear response",
    "fig10": "5. Fig. 10 analog — linear vs Duffing, up and down sweeps",
    "fig11": "6. Fig. 11 analog — power flow per Bond Graph element",
    "efficiency": "7. Section V — efficiency, ours next to the paper's",
    "diagnosis": "8. Diagnosis of the measurement set",
    "provenance": "9. Provenance",
}


@dataclass(frozen=True)
class ReproduceConfig:
    """What `fwnav reproduce` runs on and where it writes.

    Parameters
    ----------
    device_path : Path or None
        Device TOML; None = the built-in paper prototype.
    data_paths : tuple of Path or None
        Measured CSV files to diagnose; None = the bundled (synthetic) example set.
    out_dir : Path
        Output folder. It is built in a temporary folder next to it and renamed into place at the
        end: an interrupted run leaves the previous report as it was, and files of earlier runs go.
    cache_dir : Path or None
        k_em table cache; None = the default (``FWNAV_CACHE`` or ``cache/``).
    figures_dir : str or None
        Folder under ``out_dir`` that also receives the figures as PNG files; None = only inside
        report.html (which embeds them in every case: one file that works on its own).
    """

    device_path: Path | None = None
    data_paths: tuple[Path, ...] | None = None
    out_dir: Path = DEFAULT_OUT_DIR
    cache_dir: Path | None = None
    figures_dir: str | None = None


@dataclass(frozen=True)
class ReproduceResult:
    """Everything `fwnav reproduce` computed.

    Parameters
    ----------
    config : ReproduceConfig
        The inputs.
    document : Document
        The page (sections with every Quantity and Text).
    files : ReportFiles
        report.html, summary.json, figures.json.
    steps : tuple of StepRecord
        Duration of every step, s.
    elapsed_s : float
        Wall-clock time of the whole run, s.
    status : str
        ``"complete"`` (every section ok), ``"incomplete"`` (some part missing in this build),
        ``"input_error"`` (a section cannot be computed for this input; see ``message``) or
        ``"failed"`` (a section raised an internal error).
    message : str
        One line: what is missing or failed, or what was written when complete.
    """

    config: ReproduceConfig
    document: Document
    files: ReportFiles
    steps: tuple[StepRecord, ...]
    elapsed_s: float
    status: str
    message: str

    def __repr__(self) -> str:
        sections = self.document.sections
        ok = sum(1 for sec in sections if sec.status == "ok")
        return result_repr(self, sections_ok=f"{ok}/{len(sections)}", elapsed_s=float(self.elapsed_s),
                           report=str(self.files.html_path))

    @property
    def success(self) -> bool:
        """True when every section was computed (status "complete"), as scipy's OdeResult.success."""
        return self.status == "complete"

    @property
    def quantities(self) -> dict[str, Quantity]:
        """Every number of the page by key."""
        return {q.key: q for q in self.document.items() if isinstance(q, Quantity)}

    @property
    def texts(self) -> dict[str, Text]:
        """Every named text result of the page by key."""
        return {t.key: t for t in self.document.items() if isinstance(t, Text)}

    def value(self, key: str) -> float:
        """SI value of the quantity ``key``."""
        return self.quantities[key].si_value

    @property
    def sections(self) -> dict[str, Section]:
        return {s.key: s for s in self.document.sections}

    def to_dict(self) -> dict[str, Any]:
        """The content of summary.json plus the run's status, files and step durations (JSON-ready)."""
        out = summary_dict(self.document)
        out.update({
            "run": {"status": self.status, "success": self.success, "message": self.message,
                    "elapsed_s": self.elapsed_s,
                    "files": {k: str(v) for k, v in dataclasses.asdict(self.files).items()},
                    "steps": [dataclasses.asdict(r) for r in self.steps]},
        })
        return out

    def to_json(self, indent: int | None = 2) -> str:
        """:meth:`to_dict` as JSON text."""
        return json.dumps(self.to_dict(), indent=indent, ensure_ascii=False)


class _Missing(Exception):
    """A part of fwnav that this section needs is not available in this build."""


@dataclass
class _Context:
    config: ReproduceConfig
    progress: Progress
    out_dir: Path
    device: Any = None
    tables: dict = field(default_factory=dict)
    paper: Any = None  # result of resonator.paper, shared by Fig. 8/10/11 and the efficiency table
    data_paths: tuple[Path, ...] = ()
    measured: Any = None  # resonator.diagnosis.measured.MeasuredSet, or _Missing when that module is absent
    given: frozenset = frozenset()  # "section.key" written in the device file (badged "given")


def example_data_paths() -> tuple[Path, ...]:
    """The bundled synthetic example measurement set (``fwnav/data/example/*.csv``)."""
    folder = Path(str(resources.files("fwnav").joinpath("data", EXAMPLE_DATA_DIR)))
    return tuple(sorted(folder.glob("*.csv"))) if folder.is_dir() else ()


def _data_paths(config: ReproduceConfig) -> tuple[Path, ...]:
    if config.data_paths is None:
        return example_data_paths()
    for p in config.data_paths:
        if not Path(p).is_file():
            what = "is a directory, not a CSV data file" if Path(p).is_dir() else "no such data file"
            raise InputError(f"--data {p}: {what}")
    return tuple(Path(p) for p in config.data_paths)


def _read_measured(ctx: _Context):
    if not ctx.data_paths:
        return _Missing("the bundled example measurement set (fwnav/data/example/*.csv) is not in this build")
    return read_measured_set(ctx.data_paths, ctx.device)


def _is_builtin(device) -> bool:
    """The device is the built-in paper prototype (its numbers are the paper's)."""
    return str(device.source).startswith("<built-in")


def _given_keys(path) -> frozenset:
    """The "section.key" names the user wrote in the device file (the file was already validated)."""
    if path is None:
        return frozenset()
    import tomllib

    data = tomllib.loads(Path(path).read_text(encoding="utf-8-sig"))
    return frozenset(f"{sec}.{key}" for sec, table in data.items() if isinstance(table, dict) for key in table)


def _device_source(ctx: _Context, key: str) -> str:
    """Badge of a device value: the paper's for the prototype, "given" when written, else "assumed" (a default)."""
    if _is_builtin(ctx.device):
        return "paper"
    return "given" if key in ctx.given else "assumed"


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


# ------------------------------------------------------------------------------------------
# 1. k_em tables
# ------------------------------------------------------------------------------------------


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


# ------------------------------------------------------------------------------------------
# 2./3. Tables 1 and 2
# ------------------------------------------------------------------------------------------


def _device_table1_blocks(ctx: _Context) -> list:
    """Table 1 for the device's own coil: its winding and its resistance from the wire, two lengths."""
    coil = ctx.device.require("coil").coil
    src = lambda key: _device_source(ctx, f"coil.{key}")  # noqa: E731
    inner = em_coupling.coil_resistance_ohm(coil, turn_radius="inner")
    true = em_coupling.coil_resistance_ohm(coil, turn_radius="centre")
    return [
        ("Coil resistance R_b = ρ·ℓ/(π a²) of this device's coil: n = ",
         _q("table1.device.turns", "turns of the device's coil", float(coil.turns), "", src("turns"), digits=9),
         " turns in ", _q("table1.device.layers", "layers of the device's coil", float(coil.layers), "",
                          src("layers"), digits=9),
         " layer(s), inner radius R_in = ",
         _q("table1.device.inner_radius_mm", "inner (bore) radius R_in of the device's coil", coil.inner_radius_m,
            "mm", src("inner_radius_m")),
         ", wire radius a = ",
         _q("table1.device.wire_radius_um", "wire radius a of the device's coil", coil.wire_radius_m, "µm",
            src("wire_radius_m")),
         ", resistivity ",
         _q("table1.resistivity_ohm_m", "wire resistivity", coil.resistivity_ohm_m, "Ω·m",
            src("resistivity_ohm_m"), note="emfield default for copper unless given"),
         ". With the wire length at the true turn radii R_b = ",
         _q("table1.device.true_radius_mOhm", "resistance, wire length at the true turn radii", true, "mΩ",
            "computed"),
         "; with every turn at R_in (the paper's way of counting the length) it would be ",
         _q("table1.device.inner_radius_mOhm", "resistance, wire length n·2π·R_in", inner, "mΩ", "computed"),
         "."),
    ]


def _step_table1(ctx: _Context) -> Section:
    if not _is_builtin(ctx.device):
        blocks = _device_table1_blocks(ctx)
        blocks += _resistance_sentence(ctx)
        return Section("table1", "2. Coil resistance (the paper's Table 1, for this device's coil)",
                       blocks=tuple(blocks))
    coupling = em_coupling
    comparison = coupling.table1_comparison()
    rows = []
    for r in comparison.rows:
        tag = f"r{round(r.wire_radius_m * 1e6):d}um"
        rows.append((
            _q(f"table1.{tag}.wire_radius_um", "wire radius", r.wire_radius_m, "µm", "paper"),
            _q(f"table1.{tag}.paper_theoretical_mOhm", "paper, theoretical resistance", r.paper_theoretical_ohm,
               "mΩ", "paper"),
            Range(_q(f"table1.{tag}.paper_measured_min_mOhm", "paper, measured resistance (min)",
                     r.paper_measured_min_ohm, "mΩ", "paper"),
                  _q(f"table1.{tag}.paper_measured_max_mOhm", "paper, measured resistance (max)",
                     r.paper_measured_max_ohm, "mΩ", "paper")),
            _q(f"table1.{tag}.ours_paper_length_mOhm", "ours, wire length n·2π·R_in (the paper's)",
               r.ours_inner_radius_ohm, "mΩ", "computed"),
            _q(f"table1.{tag}.ours_true_radius_mOhm",
               "ours, wire length at the true turn radius R_in + a", r.ours_true_radius_ohm, "mΩ",
               "computed"),
            _q(f"table1.{tag}.true_vs_paper_pct", "true-radius resistance relative to the paper's theoretical value",
               r.ours_true_radius_ohm / r.paper_theoretical_ohm - 1.0, "%", "computed", digits=2),
        ))
    turns = _q("table1.turns", "turns of the Table 1 coils", float(coupling.PAPER_TABLE1_TURNS), "", "paper")
    radius = _q("table1.inner_radius_mm", "inner (bore) radius R_in of the Table 1 coils",
                coupling.PAPER_TABLE1_RADIUS_M, "mm", "paper")
    blocks: list = [
        ("Coil resistance R_b = ρ·ℓ/(π a²) of a single-layer coil of n = ", turns, " turns, inner radius R_in = ",
         radius, ", wire radius a and resistivity ",
         _q("table1.resistivity_ohm_m", "wire resistivity (copper)", comparison.resistivity_ohm_m, "Ω·m",
            "computed", note="emfield default for copper"),
         ". The paper's theoretical values follow from a wire length ℓ = n·2π·R_in; with the true turn "
         "radius R_in + a the wire is a few percent longer."),
        Table("table1-table", ("Table 1: paper (theoretical, measured range) and ours, two wire lengths.",),
              ("wire radius", "paper theoretical", "paper measured", "ours, ℓ = n·2π·R_in (paper's length)",
               "ours, ℓ = n·2π·(R_in + a)", "true vs paper theoretical"),
              tuple(rows)),
    ]
    blocks += _resistance_sentence(ctx)
    return Section("table1", SECTION_TITLES["table1"], blocks=tuple(blocks))


def _resistance_sentence(ctx: _Context) -> list:
    """R_b used by the simulations and the inductance the paper neglects (any device with a coil)."""
    blocks: list = []
    dev = ctx.device
    if dev.coil is not None:
        used = effective_resistance_ohm(dev.coil)
        declared = dev.coil.resistance_ohm is not None
        sentence: list = [
            "Resistance R_b used by the simulations below: ",
            _q("table1.device_resistance_mOhm", "coil resistance R_b used in the model", used, "mΩ",
               _device_source(ctx, "coil.resistance_ohm") if declared else "computed",
               note="[coil] resistance_ohm when given, else computed from the wire length"),
            " (declared in the device file)." if declared else " (computed from the wire length).",
        ]
        if dev.mechanics is not None:
            f1 = float(np.sqrt(dev.mechanics.stiffness_N_per_m / dev.mechanics.mass_kg) / (2 * np.pi))
            ind = inductance_report(dev.coil, used, f1)
            sentence += [
                " The paper neglects the coil inductance; computed from the turn geometry it is L = ",
                _q("table1.inductance_nH", "coil inductance L (self + mutual terms)", ind.inductance_H, "nH",
                   "computed"),
                ", so at the resonance ωL/R_b = ",
                _q("table1.omega_L_over_R", "ωL/R_b at f1", ind.omega_L_over_R, "", "computed"),
                " — negligible indeed." if ind.omega_L_over_R < 0.1 else ".",
            ]
        blocks.append(tuple(sentence))
    return blocks


def _step_table2(ctx: _Context) -> Section:
    paper_resonance_Hz = PAPER_RESONANCE_HZ
    dev = ctx.device.require("mechanics")
    mech = dev.mechanics
    units = {"stiffness_N_per_m": ("N/m", "k_eq"), "mass_kg": ("mg", "m_eq"), "damping_N_s_per_m": ("N·s/m", "R_eq")}
    if not _is_builtin(dev):
        return _device_table2(ctx, units)
    rows = []
    for name, (theo, meas, used) in PAPER_TABLE2.items():
        unit, sym = units[name]
        ours = float(getattr(mech, name))
        rows.append((
            Text(f"table2.{name}.symbol", "parameter", f"{sym} [{unit}]", "paper"),
            Range(_q(f"table2.{name}.theoretical_min", f"{sym} theoretical (min)", theo[0], unit, "paper"),
                  _q(f"table2.{name}.theoretical_max", f"{sym} theoretical (max)", theo[1], unit, "paper"))
            if theo is not None else None,
            Range(_q(f"table2.{name}.measured_min", f"{sym} measured (min)", meas[0], unit, "paper"),
                  _q(f"table2.{name}.measured_max", f"{sym} measured (max)", meas[1], unit, "paper")),
            _q(f"table2.{name}.used", f"{sym} used in the paper's model", used, unit, "paper"),
            _q(f"table2.{name}.device", f"{sym} in this run's device file", ours, unit,
               "paper" if _is_builtin(dev) else "computed", note=f"from {dev.source}"),
        ))
    model = Model(mass_kg=mech.mass_kg, stiffness_N_per_m=mech.stiffness_N_per_m,
                  damping_N_s_per_m=mech.damping_N_s_per_m)
    f1 = model.natural_frequency_Hz
    f1_mean_mass = float(np.sqrt(mech.stiffness_N_per_m / PAPER_MEAN_MASS_KG) / (2 * np.pi))
    xi = mech.damping_N_s_per_m / (2.0 * np.sqrt(mech.stiffness_N_per_m * mech.mass_kg))
    return Section("table2", SECTION_TITLES["table2"], blocks=(
        Table("table2-table", ("Table 2: the paper's theoretical, measured and used values, and this run's device.",),
              ("parameter", "paper theoretical", "paper measured", "paper used", "this run"), tuple(rows)),
        ("First resonance from the device values, f1 = √(k_eq/m_eq)/2π = ",
         _q("table2.f1_Hz", "first resonance f1 from k_eq and m_eq of the device", f1, "Hz", "computed", digits=4),
         " (paper: ", _q("table2.paper_f1_Hz", "paper's resonance (Section IV)", paper_resonance_Hz, "Hz", "paper"),
         "). With the paper's mean weighed mass ",
         _q("table2.paper_mean_mass_mg", "mean weighed mass (Section III.B.2)", PAPER_MEAN_MASS_KG, "mg", "paper"),
         " instead of the used value it would be ",
         _q("table2.f1_mean_mass_Hz", "f1 with the mean weighed mass", f1_mean_mass, "Hz", "computed", digits=4),
         ". Damping ratio ξ = R_eq/(2√(k m)) = ",
         _q("table2.damping_ratio", "damping ratio ξ (paper eq. 7)", xi, "", "computed"),
         ", quality factor Q = 1/(2ξ) = ",
         _q("table2.quality_factor", "quality factor Q", model.quality_factor, "", "computed"), "."),
    ))


def _device_table2(ctx: _Context, units: dict) -> Section:
    """Table 2 for another device: its own mechanical values and f1, no paper column."""
    mech = ctx.device.mechanics
    rows = tuple(
        (Text(f"table2.{name}.symbol", "parameter", f"{sym} [{unit}]", "computed"),
         _q(f"table2.{name}.device", f"{sym} in this run's device file", float(getattr(mech, name)), unit,
            _device_source(ctx, f"mechanics.{name}"), note=f"from {ctx.device.source}"))
        for name, (unit, sym) in units.items())
    model = Model(mass_kg=mech.mass_kg, stiffness_N_per_m=mech.stiffness_N_per_m,
                  damping_N_s_per_m=mech.damping_N_s_per_m)
    xi = mech.damping_N_s_per_m / (2.0 * np.sqrt(mech.stiffness_N_per_m * mech.mass_kg))
    return Section("table2", "3. Mechanical values and the first resonance (the paper's Table 2, for this device)",
                   blocks=(
        Table("table2-table", ("The device's mechanical values.",), ("parameter", "this device"), rows),
        ("First resonance from the device values, f1 = √(k_eq/m_eq)/2π = ",
         _q("table2.f1_Hz", "first resonance f1 from k_eq and m_eq of the device", model.natural_frequency_Hz, "Hz",
            "computed", digits=4),
         ". Damping ratio ξ = R_eq/(2√(k m)) = ",
         _q("table2.damping_ratio", "damping ratio ξ (paper eq. 7)", xi, "", "computed"),
         ", quality factor Q = 1/(2ξ) = ",
         _q("table2.quality_factor", "quality factor Q", model.quality_factor, "", "computed"), "."),
    ))


# ------------------------------------------------------------------------------------------
# 4.-7. the paper's Sections IV-V (resonator.paper): Fig. 8, Fig. 10, Section V, Fig. 11
# ------------------------------------------------------------------------------------------

# Section V row units (as resonator.paper gives them, SI) -> display unit.
_S5_DISPLAY = {"A": "mA", "Hz": "Hz", "ohm": "mΩ", "W": "µW", "V": "mV", "1": "%"}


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


def _fig10_knl(ctx: _Context) -> float:
    """k_nl of the Fig. 10 Duffing model: the paper's (Section IV) for the prototype, else the device's own."""
    if _is_builtin(ctx.device):
        return paper.PAPER_CUBIC_STIFFNESS_N_PER_M3
    return float(ctx.device.require("mechanics").mechanics.cubic_stiffness_N_per_m3)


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

    (:func:`resonator.hb.sweep_hb`, the diagnosis' fast path: its kernels are compiled once for both.)
    """
    with ctx.progress.step("Fig. 10: harmonic-balance sweeps (cross-check)"):
        hb = sweep_hb(model, current_rms_A * np.sqrt(2.0), frequency_Hz, direction="both")
    if hb.status != "ok":
        return ("Harmonic-balance cross-check: ", Text("fig10.hb_status", "harmonic-balance status",
                                                       f"{hb.status}: {hb.message}"), ".")
    parts: list = ["Harmonic-balance cross-check (5 harmonics, following the branch of a slow sweep on the same "
                   "frequency grid): "]
    step = float(np.max(np.diff(np.sort(frequency_Hz))))
    for direction in ("up", "down"):
        sel = (hb.sweep == direction) & hb.jumped
        if np.any(sel):
            parts += [f"the {direction} sweep jumps at ",
                      _q(f"fig10.hb_{direction}_jump_Hz", f"first frequency after the {direction}-sweep jump (HB)",
                         float(hb.frequency_Hz[sel][0]), "Hz", "computed", digits=4), "; "]
    parts += ["the time-domain jumps above agree to within the frequency step ",
              _q("fig10.frequency_step_Hz", "frequency step of the sweeps", step, "Hz", "computed"), "."]
    return tuple(parts)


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


def _step_fig11(ctx: _Context) -> Section:
    _, _, _, _, s5 = _paper_results(ctx)
    return _fig11_section(ctx, s5.ledger, (" (the paper's linear model at the displacement peak, the operating point "
                                           "of the Section V table)",))


# ------------------------------------------------------------------------------------------
# 6. Fig. 11: power per Bond Graph element
# ------------------------------------------------------------------------------------------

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


# ------------------------------------------------------------------------------------------
# 8. diagnosis
# ------------------------------------------------------------------------------------------

# Display unit for the SI units of fitted parameters and discrepancy features.
_DISPLAY_OF_SI = {"kg": "mg", "m": "µm", "N": "µN", "s": "ms", "1": "", "N/A": "mN/A"}
_DIAG_DATA_SOURCE = "measured"


def _q_ext(key: str, label: str, value: float, unit: str, source: str, digits: int | None = None) -> Quantity:
    """A quantity given by another module in ``unit``: SI units get a readable display unit."""
    unit = str(unit or "")
    if unit in _DISPLAY_OF_SI:
        return _q(key, label, float(value), _DISPLAY_OF_SI[unit], source, digits)
    return Quantity(key, label, float(value), unit, source, 3 if digits is None else digits)


def _param_rows(prefix: str, params: dict, source: str, device) -> list[tuple]:
    rows = []
    for name, entry in params.items():
        slug, label = param_label(name)
        k = f"{prefix}.{slug}"
        unit = str(entry.get("unit", ""))
        unc = entry.get("uncertainty")
        src = source
        if unc is None or not np.isfinite(float(unc)):
            unc_cell = None
        elif float(unc) == 0.0:
            # Held at the device's value, not fitted: the paper's for the prototype, else an input.
            src = "paper" if _is_builtin(device) else "given"
            unc_cell = Text(f"{k}.uncertainty", f"uncertainty of the {label}", "fixed at the device's value", src)
        else:
            unc_cell = _q_ext(f"{k}.uncertainty", f"1σ uncertainty of the {label}", float(unc), unit, source)
        rows.append((
            Text(f"{k}.label", "parameter", label, src),
            _q_ext(f"{k}.value", label, float(entry["value"]), unit, src),
            unc_cell,
        ))
    return rows


def _comment_header(path: str, max_chars: int = 400) -> str:
    """The ``#`` comment lines at the top of a data file (where a generator labels synthetic data)."""
    lines = []
    try:
        with open(path, encoding="utf-8-sig") as fh:
            for line in fh:
                if not line.startswith("#"):
                    break
                lines.append(line.lstrip("#").strip())
    except OSError:
        return ""
    text = " ".join(lines)
    return text if len(text) <= max_chars else text[:max_chars - 1] + "…"


def _step_diagnosis(ctx: _Context) -> Section:
    if isinstance(ctx.measured, _Missing):
        raise ctx.measured
    table = ctx.tables.get("per_turn")
    with ctx.progress.step("diagnosis of the measurement set"):
        result = diagnose(ctx.measured, ctx.device, table=table,
                          progress=lambda text: ctx.progress.debug(f"    diagnosis: {text}"))
    src = _DIAG_DATA_SOURCE
    files = tuple(
        (Text(f"diagnosis.data.{slug(Path(d['path']).name)}.path", "data file", Path(d["path"]).name, src),
         Text(f"diagnosis.data.{slug(Path(d['path']).name)}.kind", "kind of data", str(d["kind"]), src),
         _q(f"diagnosis.data.{slug(Path(d['path']).name)}.rows", "rows", float(d["rows"]), "", src, digits=9),
         Text(f"diagnosis.data.{slug(Path(d['path']).name)}.header", "comment lines at the top of the file",
              _comment_header(d["path"]), src))
        for d in result.data
    )
    blocks: list = []
    synthetic = ctx.config.data_paths is None
    blocks.append((
        "Data: " + ("the bundled example measurement set — synthetic, generated by a script in the repository "
                    "from the full model with a hidden effect and noise, mirroring the paper's Fig. 9/10 "
                    "experiment; it is labelled synthetic and is not a real measurement. " if synthetic else
                    "the files given with --data. "),
        "The diagnosis fits the paper's linear model, measures what it gets wrong, fits candidate extensions "
        "with the branch-following harmonic balance, selects out of sample and reports the gain.",
    ))
    blocks.append(Table("diag-data", ("Measurement files and what their own header says about them.",),
                        ("file", "kind", "rows", "file header"), files))
    disc_rows = []
    for d in result.discrepancies:
        sigma = d.get("sigma")
        feature = str(d["feature"])
        label = FEATURE_LABELS.get(feature, feature.replace("_", " "))
        k = f"diagnosis.discrepancies.{feature}"
        disc_rows.append((
            Text(f"{k}.label", "feature", label, src),
            _q_ext(f"{k}.value", label, float(d["value"]), unicode_text(str(d.get("unit", ""))), src),
            _q(f"{k}.sigma", f"size of the {label} against the noise", float(sigma), "σ", src)
            if sigma is not None and np.isfinite(float(sigma)) else None,
            Text(f"{k}.significant", "significant against the noise", "yes" if d["significant"] else "no", src),
            Text(f"{k}.text", "what it means", discrepancy_words(d), src),
        ))
    blocks.append(Table("diag-discrepancies", ("What the linear baseline gets wrong, with the size against the "
                                               "noise (σ = noise units).",),
                        ("feature", "value", "size", "significant", "in words"), tuple(disc_rows)))
    blocks.append(Table("diag-baseline", ("Baseline (linear model, constant coupling) fitted to all the data.",),
                        ("parameter", "value", "± 1σ"),
                        tuple(_param_rows("diagnosis.baseline.params", result.baseline.params, src, ctx.device))))
    base_ho = result.baseline.heldout_rms_error_m
    cand_rows = [(
        Text("diagnosis.baseline.label", "candidate", "baseline (linear)", "computed"),
        _q("diagnosis.baseline.heldout_rms_um", "held-out rms amplitude error of the baseline", base_ho, "µm",
           "computed"),
        _q("diagnosis.baseline.heldout_error_ratio", "held-out error ratio of the baseline to itself", 1.0, "×",
           "computed"),
        _q("diagnosis.baseline.bic", "BIC of the baseline", result.baseline.bic, "", "computed"),
        _q("diagnosis.baseline.n_params", "fitted parameters of the baseline", float(result.baseline.n_params), "",
           "computed", digits=9),
    )]
    for c in sorted(result.candidates, key=lambda c: c.heldout_rms_error_m):
        tag = "+".join(c.effects)
        cand_rows.append((
            Text(f"diagnosis.candidate.{tag}.label", "candidate", effect_words(c.labels) or tag, "computed"),
            _q(f"diagnosis.candidate.{tag}.heldout_rms_um", f"held-out rms amplitude error, {tag}",
               c.heldout_rms_error_m, "µm", "computed"),
            _q(f"diagnosis.candidate.{tag}.heldout_error_ratio",
               f"held-out error ratio, baseline ÷ {' + '.join(c.labels) or tag}",
               base_ho / c.heldout_rms_error_m if c.heldout_rms_error_m > 0 else 1.0, "×", "computed"),
            _q(f"diagnosis.candidate.{tag}.bic", f"BIC, {tag}", c.bic, "", "computed"),
            _q(f"diagnosis.candidate.{tag}.n_params", f"fitted parameters, {tag}", float(c.n_params), "",
               "computed", digits=9),
        ))
    selected = Text("diagnosis.selected", "selected extension",
                    effect_words(result.selected) if result.selected else "nothing (no extension earns its parameters)",
                    "computed", badge=True)
    gain = _q("diagnosis.heldout_error_ratio", "held-out error ratio: rms error of the baseline ÷ that of the "
              "selected model", result.gain, "×", "computed")
    blocks.append(("Selected: ", selected, ". Held-out error ratio (baseline ÷ selected) ", gain, ". Cause: ",
                   Text("diagnosis.cause", "cause, in one sentence", diagnosis_words(result.cause), "computed",
                        badge=True), ""))
    if result.ambiguous_with:
        blocks.append(("Equally good: ", Text("diagnosis.ambiguous_with", "candidates that explain the data as well",
                                              ", ".join(result.ambiguous_with)), ". ",
                       Text("diagnosis.separating_measurement", "measurement that would separate them",
                            result.separating_measurement), ""))
    blocks.append(Table("diag-candidates", ("Candidate extensions, best held-out error first (error ratio = "
                                            "baseline held-out rms error ÷ the candidate's; > 1 is better).",),
                        ("candidate", "held-out rms error", "error ratio", "BIC", "fitted parameters"),
                        tuple(cand_rows)))
    if result.selected:
        blocks.append(Table("diag-selected", ("Selected model, fitted to all the data.",),
                            ("parameter", "value", "± 1σ"),
                            tuple(_param_rows("diagnosis.selected_model.params", result.selected_candidate.params, src,
                                              ctx.device))))
    level_rows = tuple(
        (Text(f"diagnosis.levels.{slug(lv)}.label", "drive level", str(lv), src),
         _q(f"diagnosis.levels.{slug(lv)}.baseline_heldout_um", f"held-out rms error of the baseline at {lv}",
            result.baseline.heldout_rms_per_level_m[i], "µm", "computed"),
         _q(f"diagnosis.levels.{slug(lv)}.selected_heldout_um", f"held-out rms error of the selected model at {lv}",
            result.selected_candidate.heldout_rms_per_level_m[i], "µm", "computed"),
         _q(f"diagnosis.levels.{slug(lv)}.heldout_error_ratio", f"held-out error ratio at {lv}", g, "×",
            "computed"))
        for i, (lv, g) in enumerate(zip(result.levels, result.gain_per_level))
    )
    if level_rows:
        blocks.append(Table("diag-levels", ("Held-out error per drive level (each level predicted by a model fitted "
                                            "without it).",),
                            ("drive level", "baseline error", "selected error", "error ratio"), level_rows))
    status, message = "ok", ""
    try:
        blocks += _diagnosis_figures(ctx, result)
    except _Missing as exc:
        status, message = "missing", f"The diagnosis figures are not available in this build: {exc}."
    if result.warnings:
        blocks.append(("Warnings while reading the data: ",
                       Text("diagnosis.warnings", "data warnings", " | ".join(result.warnings), src), ""))
    if result.status != "ok":
        blocks.append(("Diagnosis status: ", Text("diagnosis.status", "diagnosis status",
                                                  f"{result.status} — {result.message}"), ""))
    return Section("diagnosis", SECTION_TITLES["diagnosis"], status, message, tuple(blocks))


def _diagnosis_figures(ctx: _Context, result) -> list:
    """The diagnosis' own figures (saved through the shared label check) under ``diagnosis/``."""
    folder = Path("diagnosis")
    with ctx.progress.step("diagnosis figures"):
        records = write_figures(result, ctx.out_dir / folder)
    blocks = []
    for rec in records:
        # Their paths are relative to their folder; the page links them from the report folder.
        rec = dataclasses.replace(rec, name=f"diagnosis_{rec.name}",
                                  file=(folder / Path(rec.file)).as_posix())
        blocks.append(FigureBlock(rec, (rec.caption,)))
    return blocks


# ------------------------------------------------------------------------------------------
# provenance
# ------------------------------------------------------------------------------------------


def _versions() -> dict[str, str]:
    from importlib.metadata import PackageNotFoundError, version

    out = {"python": platform.python_version()}
    for dist in ("fwnav", "numpy", "scipy", "magpylib", "numba", "matplotlib", "h5py"):
        try:
            out[dist] = version(dist)
        except PackageNotFoundError:
            out[dist] = "not installed"
    return out


def _provenance(ctx: _Context, started_utc: str) -> dict[str, Any]:
    dev = ctx.device
    return {
        "fwnav": _versions()["fwnav"],
        "generated_utc": started_utc,
        "device": str(dev.source) if dev is not None else "",
        "device_sections": dev.to_dict() if dev is not None else {},
        "data": ([str(p) for p in ctx.config.data_paths] if ctx.config.data_paths
                 else "bundled example set (synthetic, fwnav/data/example)"),
        "cache_dir": str(ctx.config.cache_dir) if ctx.config.cache_dir else "default",
        "versions": _versions(),
        "platform": platform.platform(),
        "command": " ".join(sys.argv) if sys.argv else "",
    }


def _provenance_section(prov: dict[str, Any], steps: Sequence[StepRecord], total_s: float) -> Section:
    rows = tuple((Text(f"provenance.package.{k}", "package", k), Text(f"provenance.version.{k}", f"{k} version", v))
                 for k, v in prov["versions"].items())
    dev_rows = []
    for sec, values in prov["device_sections"].items():
        for key, val in values.items():
            dev_rows.append((Text(f"provenance.device.{sec}.{key}.key", "device key", f"[{sec}] {key}"),
                             Text(f"provenance.device.{sec}.{key}.value", f"[{sec}] {key}", repr(val))))
    step_rows = tuple(
        (Text(f"provenance.steps.{i + 1}.name", "step", r.name),
         _q(f"provenance.steps.{i + 1}.duration_s", f"duration of: {r.name}", r.duration_s, "s", "computed", digits=2))
        for i, r in enumerate(steps)
    )
    return Section("provenance", SECTION_TITLES["provenance"], blocks=(
        ("Generated ", Text("provenance.generated_utc", "generation time (UTC)", prov["generated_utc"]),
         " from the device ", Text("provenance.device_file", "device source", prov["device"]),
         " and the data: ", Text("provenance.data", "measured data",
                                ", ".join(prov["data"]) if isinstance(prov["data"], list) else prov["data"]),
         " on ", Text("provenance.platform", "platform", prov["platform"]), ". Total run time ",
         _q("provenance.total_s", "wall-clock time of the whole run", total_s, "s", "computed", digits=3), "."),
        Table("prov-versions", ("Software versions.",), ("package", "version"), rows),
        Table("prov-device", ("Device description used.",), ("key", "value"), tuple(dev_rows)),
        Table("prov-steps", ("Duration of every step.",), ("step", "duration"), step_rows),
    ))


# ------------------------------------------------------------------------------------------
# the pipeline
# ------------------------------------------------------------------------------------------

_STEPS: tuple[tuple[str, Callable[[_Context], Section]], ...] = (
    ("kem", _step_kem),
    ("table1", _step_table1),
    ("table2", _step_table2),
    ("fig8", _step_fig8),
    ("fig10", _step_fig10),
    ("fig11", _step_fig11),
    ("efficiency", _step_efficiency),
    ("diagnosis", _step_diagnosis),
)


# (key of a quantity/text already on the page, sentence before it, sentence after it)
_LEAD_ITEMS = (
    ("table2.f1_Hz", "First resonance f1 = √(k/m)/2π from the device's mechanics: ", ""),
    ("kem.sliding_inner.rest_rel_diff_pct",
     "; the paper's sliding-average k_em overestimates the per-turn value at rest by ", ""),
    ("efficiency.current_mA", "; at ", " rms"),
    ("efficiency.ours.joule_share_pct", " the coil's Joule loss takes ", ""),
    ("efficiency.paper.joule_share_pct", " of the losses (paper ", ")"),
    ("efficiency.best.eta_t_pct", "; the best-fitting reading of the paper's useful power gives η_t = ", ""),
    ("efficiency.paper.eta_t_pct", " (paper ", ")"),
    ("diagnosis.selected", "; the diagnosis of the measurement set selects ", ""),
    ("diagnosis.heldout_error_ratio", ", whose held-out error is smaller than the baseline's by ", ""),
)


def _lead(sections: Sequence[Section], device=None) -> tuple:
    """The box at the top: what this page is, the headline numbers, and what is missing."""
    items = {i.key: i for s in sections for i in s.items()}
    if device is None or _is_builtin(device):
        parts: list = ["A rebuild of Bontemps et al., \"Modeling and evaluation of power transmission of flapping "
                       "wing nano air vehicle\", from the device description alone, and a diagnosis of a "
                       "measurement set. "]
    else:
        parts = [f"The analyses of Bontemps et al. (k_em, coil resistance, resonance, linear and Duffing sweeps, the "
                 f"Bond Graph power ledger) applied to the device {device.source}, with its own numbers, and a "
                 "diagnosis of a measurement set. "]
    first = True
    for key, before, after in _LEAD_ITEMS:
        if key in items:
            parts += [before.lstrip("; ") if first else before, items[key], after]
            first = False
    if not first:
        parts.append(". ")
    missing = [s.title for s in sections if s.status != "ok"]
    if missing:
        parts.append("Not available in this run: " + "; ".join(missing) + ".")
    else:
        parts.append("Every section of the report was computed in this run.")
    return tuple(parts)


# What every run writes into --out (checked against the user's files before the work).
REPORT_FILES = ("report.html", "summary.json", "figures.json")


def reproduce(config: ReproduceConfig | None = None, progress: Progress | None = None) -> ReproduceResult:
    """Run every step of `fwnav reproduce` and write the report.

    Parameters
    ----------
    config : ReproduceConfig or None
        Inputs and output folder; None = defaults (paper prototype, bundled example data, ``results/``).
    progress : Progress or None
        Progress reporter; None = silent.

    Returns
    -------
    ReproduceResult
        The page content, the files written, step durations and a status.

    Raises
    ------
    InputError
        Bad device file, bad measured data, or an output folder that cannot be written (checked
        before any long step). A section that cannot be computed for a valid input is reported
        in the page and in ``status`` instead.
    """
    config = config or ReproduceConfig()
    progress = progress or Progress(quiet=True)
    start = time.perf_counter()
    started_utc = _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M:%S UTC")
    out_dir = Path(config.out_dir)
    inputs = (config.device_path, *(config.data_paths or ()))
    check_output_folder(out_dir, "--out", inputs, REPORT_FILES)
    figures_dir = _figures_subdir(config.figures_dir)
    with output_folder("--out", out_dir, "reproduce") as build_dir:
        doc, files_in_build, failures, input_failures, sections = _run_steps(config, progress, build_dir, start,
                                                                             started_utc, figures_dir)
    files = ReportFiles(*(out_dir / p.relative_to(build_dir) for p in dataclasses.astuple(files_in_build)))
    missing = [s.key for s in sections if s.status == "missing"]
    if failures:
        status, message = "failed", "; ".join(failures)
    elif input_failures:
        status = "input_error"
        message = "; ".join(f"section(s) {', '.join(keys)}: {msg}" for msg, keys in input_failures.items())
    elif missing:
        status, message = "incomplete", "not available in this build: " + ", ".join(missing)
    else:
        status = "complete"
        message = (f"every section computed ({len(sections)} sections) in {time.perf_counter() - start:.1f} s; "
                   f"report {files.html_path}")
    return ReproduceResult(config, doc, files, tuple(progress.records), time.perf_counter() - start, status, message)


def _device_warnings(ctx: _Context) -> tuple[str, ...]:
    """What a reader of a custom device's page must know before trusting it."""
    dev = ctx.device
    if dev is None or _is_builtin(dev):
        return ()
    out = []
    if ctx.config.data_paths is None:
        out.append("The bundled measurement set was generated for the paper prototype, not for this device "
                   f"({dev.source}): Section 8 diagnoses that set and says nothing about this device. Give your own "
                   "measurements with --data.")
    if ctx.paper is not None and not isinstance(ctx.paper, Exception) and dev.coil is not None:
        _, _, fig8, fig10, _ = ctx.paper
        coil_h = dev.coil.height_m
        for name, res in (("Fig. 8", fig8.sweep), ("Fig. 10", fig10.duffing)):
            stroke = float(np.nanmax(res.amplitude_m))
            if stroke > coil_h:
                out.append(f"{name}: a stroke of {stroke * 1e3:.3g} mm exceeds the coil height {coil_h * 1e3:.3g} mm, "
                           "but the paper's linear model holds k_em at its rest value (constant coupling): the "
                           "magnet leaves the coil and those amplitudes are not physical.")
    return tuple(out)


def _figures_subdir(value: str | os.PathLike | None) -> str | None:
    """The --figures-dir folder as a relative path under --out (the page links into it)."""
    if value is None:
        return None
    rel = Path(value)
    if rel.is_absolute() or ".." in rel.parts or not rel.parts:
        raise InputError(f"--figures-dir {value}: expected a folder name under --out, such as figures")
    return rel.as_posix()


def _run_steps(config, progress, out_dir: Path, start: float, started_utc: str, figures_dir: str | None):
    ctx = _Context(config=config, progress=progress, out_dir=out_dir)
    with progress.step("device and measured data"):
        ctx.device = load_device(config.device_path)
        ctx.given = _given_keys(config.device_path)
        # Read (and so validate) the data before any long step: bad input fails in a second.
        ctx.data_paths = _data_paths(config)
        ctx.measured = _read_measured(ctx)
    # after the input checks (bad input fails in a second), before the sections and their worker processes
    ensure_compiled(COMMAND_GROUPS["reproduce"], progress)
    sections: list[Section] = []
    failures: list[str] = []
    input_failures: dict[str, list[str]] = {}  # message -> sections
    with progress.step("report sections", total=len(_STEPS)) as bar:
        for key, fn in _STEPS:
            try:
                sections.append(fn(ctx))
            except InputError as exc:
                # The input was valid but this part cannot be computed for it (a device without a
                # coil, a sweep that escapes): say so in the section, keep the others.
                input_failures.setdefault(str(exc), []).append(key)
                sections.append(Section(key, SECTION_TITLES[key], "failed",
                                        f"This section cannot be computed for this input: {exc}"))
            except _Missing as exc:
                log.warning("%s: %s", SECTION_TITLES[key], exc)
                sections.append(Section(key, SECTION_TITLES[key], "missing", f"Not available in this build: {exc}."))
            except Exception as exc:  # noqa: BLE001 - one failing section must not hide the others
                traceback.print_exc()
                text = " ".join(_ANSI_ESCAPE.sub("", str(exc)).split())[:MAX_ERROR_CHARS]
                failures.append(f"{key}: {type(exc).__name__}: {text}")
                sections.append(Section(key, SECTION_TITLES[key], "failed",
                                        f"This section failed with an internal error ({type(exc).__name__}: "
                                        f"{text}); please report it."))
            bar.advance()
    prov = _provenance(ctx, started_utc)
    with progress.step("report"):
        total_s = time.perf_counter() - start
        sections.append(_provenance_section(prov, tuple(progress.records), total_s))
        doc = Document(
            title="fwnav reproduce — FWNAV actuator and resonator (Bontemps et al.)",
            lead=_lead(sections, ctx.device),
            sections=tuple(sections),
            provenance={k: v for k, v in prov.items() if k != "device_sections"},
            warnings=_device_warnings(ctx),
        )
        with writing("--out", out_dir):  # a full disk: one clear error, the previous report kept
            files = write_report(doc, out_dir, figures_dir=figures_dir)
    return doc, files, failures, input_failures, sections
