"""What every section of `fwnav reproduce` shares: the inputs, the result, the run's context and the
device's badges (paper, given, assumed).
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from emfield.errors import InputError
from resonator.diagnosis.measured import read_measured_set
from resonator.results import result_repr
from fwnav.progress import Progress, StepRecord
from fwnav.report import Document, Quantity, ReportFiles, Section, Text, summary_dict

DEFAULT_OUT_DIR = Path("results")


EXAMPLE_DATA_DIR = "example"  # under fwnav/data/: the bundled synthetic measurement set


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
