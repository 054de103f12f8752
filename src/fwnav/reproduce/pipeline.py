"""Edge: the steps of `fwnav reproduce` in order, its inputs, its result and the report it writes."""

from __future__ import annotations

import dataclasses
import datetime as _dt
import logging
import os
import re
import time
import traceback
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from emfield.device import load_device
from emfield.errors import InputError
from fwnav._interrupt import check_interrupt, deferred_interrupt
from fwnav._jit import COMMAND_GROUPS, ensure_compiled
from fwnav._outputs import check_output_folder, output_folder, writing
from fwnav.progress import Progress
from fwnav.report import Document, ReportFiles, Section, write_report
from fwnav.reproduce.context import (
    ReproduceConfig,
    ReproduceResult,
    SECTION_TITLES,
    _Context,
    _Missing,
    _data_paths,
    _given_keys,
    _is_builtin,
    _read_measured,
)
from fwnav.reproduce.diagnosis import _step_diagnosis
from fwnav.reproduce.efficiency import _step_efficiency
from fwnav.reproduce.fig10 import _step_fig10
from fwnav.reproduce.fig11 import _step_fig11
from fwnav.reproduce.fig8 import _step_fig8
from fwnav.reproduce.kem import _step_kem
from fwnav.reproduce.provenance import _provenance, _provenance_section
from fwnav.reproduce.tables import _step_table1, _step_table2

__all__ = ["reproduce", "REPORT_FILES"]  # the package's public names: fwnav.reproduce

log = logging.getLogger(__name__)

_ANSI_ESCAPE = re.compile(r"\x1b\[[0-9;]*m")  # numba colours its error messages
MAX_ERROR_CHARS = 400  # of an internal error message shown on the page (the traceback has it all)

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
    # Ctrl-C is taken between sections: raised inside a numba call it would surface as a SystemError
    # that the section's error handler reports as a failed section (and the run would go on)
    with deferred_interrupt(), progress.step("report sections", total=len(_STEPS)) as bar:
        for key, fn in _STEPS:
            check_interrupt()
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
        check_interrupt()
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
