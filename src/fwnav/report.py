"""Edge: the one-page report of `fwnav reproduce` (``report.html`` + ``summary.json`` + ``figures.json``).

The pipeline (:mod:`fwnav.reproduce`) produces a document made of :class:`Section` objects
whose content is built from :class:`Quantity` (a number with its unit and source), :class:`Text`
(a named result in words), :class:`Table`, paragraphs (sequences of str / Quantity / Text) and
figures. This module renders that document:

* ``report.html`` — one self-contained page laid out by ``templates/report.html.j2`` (Jinja2;
  this module only hands it data, :func:`page_data`): inline CSS, no script, no external font or
  URL, the figures embedded as data URIs (``figures_dir`` also keeps them as PNG files). Every
  number is emitted as ``<span class="q" data-key="KEY">TEXT</span>`` followed by its unit and a
  source badge (P paper, D derived from the paper's values, C computed, M measured, A assumed, G given
  in the device file);
* ``summary.json`` — every quantity and text item on the page under the same keys (display value,
  unit, the exact text shown, SI value and unit, source, label), the section status, figures,
  timings and provenance;
* ``figures.json`` — the axis labels each figure had when it was saved (checked by the tests).
"""

from __future__ import annotations

import base64
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Iterator, Sequence, Union

from emfield.units import format_number, parse_number, scale_for  # the one number formatter (re-exported)
from fwnav._figures import FigureRecord
from resonator.csvwriter import atomic_write_text

__all__ = [
    "SOURCES",
    "DISPLAY_UNITS",
    "Quantity",
    "Text",
    "Range",
    "Table",
    "FigureBlock",
    "Section",
    "Document",
    "ReportFiles",
    "quantity",
    "exact_digits",
    "format_number",
    "parse_number",
    "render_html",
    "page_data",
    "template_environment",
    "plain_text",
    "summary_dict",
    "write_report",
    "SUMMARY_SCHEMA_VERSION",
]

SUMMARY_SCHEMA_VERSION = 2
TEMPLATE = "report.html.j2"
SOURCES = {
    "paper": ("P", "stated in the paper (Bontemps et al.)"),
    "derived": ("D", "derived from the paper's stated values (not printed in the paper)"),
    "computed": ("C", "computed by fwnav in this run"),
    "measured": ("M", "from the measurement set (data files)"),
    "assumed": ("A", "assumed: neither in the paper nor measured; the results depend on it"),
    "given": ("G", "given in this run's device file"),
}
# Display unit -> (SI unit, factor): value_SI = value_display * factor.
DISPLAY_UNITS: dict[str, tuple[str, float]] = {
    "": ("1", 1.0),
    "×": ("1", 1.0),  # a ratio
    "σ": ("1", 1.0),  # in units of the noise
    "%": ("1", 1e-2),
    "m": ("m", 1.0),
    "mm": ("m", 1e-3),
    "µm": ("m", 1e-6),
    "nm": ("m", 1e-9),
    "kg": ("kg", 1.0),
    "mg": ("kg", 1e-6),
    "Hz": ("Hz", 1.0),
    "s": ("s", 1.0),
    "ms": ("s", 1e-3),
    "A": ("A", 1.0),
    "mA": ("A", 1e-3),
    "V": ("V", 1.0),
    "mV": ("V", 1e-3),
    "µV": ("V", 1e-6),
    "W": ("W", 1.0),
    "mW": ("W", 1e-3),
    "µW": ("W", 1e-6),
    "nW": ("W", 1e-9),
    "kΩ": ("Ω", 1e3),
    "Ω": ("Ω", 1.0),
    "mΩ": ("Ω", 1e-3),
    "Ω·m": ("Ω·m", 1.0),
    "H": ("H", 1.0),
    "µH": ("H", 1e-6),
    "nH": ("H", 1e-9),
    "T": ("T", 1.0),
    "mT": ("T", 1e-3),
    "N": ("N", 1.0),
    "mN": ("N", 1e-3),
    "µN": ("N", 1e-6),
    "N/A": ("N/A", 1.0),
    "mN/A": ("N/A", 1e-3),
    "N/m": ("N/m", 1.0),
    "N/m²": ("N/m²", 1.0),
    "N/m³": ("N/m³", 1.0),
    "N·s/m": ("N·s/m", 1.0),
    "N·s²/m²": ("N·s²/m²", 1.0),
    "rad": ("rad", 1.0),
    "°": ("rad", math.pi / 180.0),
    "J": ("J", 1.0),
    "mJ": ("J", 1e-3),
    "µJ": ("J", 1e-6),
    "nJ": ("J", 1e-9),
    "m/s²": ("m/s²", 1.0),
}
@dataclass(frozen=True)
class Quantity:
    """A number shown on the page: value in its display unit, its source and what it is.

    Build with :func:`quantity` (from an SI value). ``text`` is exactly what the page shows.

    Parameters
    ----------
    key : str
        Unique dotted key (also the key in summary.json), e.g. ``"table1.r60.ours_mOhm"``.
    label : str
        What the number is, in words.
    value : float
        Value in ``unit``.
    unit : str
        Display unit (a key of :data:`DISPLAY_UNITS`; any other string is taken as an SI unit).
    source : str
        ``"paper"``, ``"computed"`` or ``"measured"``.
    digits : int
        Significant digits shown.
    note : str
        Where it comes from exactly / how it was obtained.
    """

    key: str
    label: str
    value: float
    unit: str
    source: str
    digits: int = 3
    note: str = ""

    def __post_init__(self) -> None:
        if self.source not in SOURCES:
            raise ValueError(f"{self.key}: source must be one of {sorted(SOURCES)}, got {self.source!r}")
        if not isinstance(self.unit, str):
            raise ValueError(f"{self.key}: unit must be a string, got {self.unit!r}")
        if not math.isfinite(float(self.value)):
            raise ValueError(f"{self.key}: value is not finite ({self.value!r})")

    @property
    def text(self) -> str:
        """The number as displayed (without the unit)."""
        return format_number(self.value, self.digits)

    @property
    def si_unit(self) -> str:
        """SI unit of the value (a unit outside :data:`DISPLAY_UNITS` is taken as SI itself)."""
        return DISPLAY_UNITS.get(self.unit, (self.unit, 1.0))[0]

    @property
    def si_value(self) -> float:
        return float(self.value) * DISPLAY_UNITS.get(self.unit, (self.unit, 1.0))[1]

    def to_dict(self) -> dict[str, Any]:
        return {
            "label": self.label,
            "value": float(self.value),
            "unit": self.unit,
            "text": self.text,
            "digits": self.digits,
            "source": self.source,
            "si_value": self.si_value,
            "si_unit": self.si_unit,
            "note": self.note,
        }


def exact_digits(value: float, max_digits: int = 6) -> int:
    """Fewest significant digits that show ``value`` exactly (a quoted number such as 18.7 or 0.00045)."""
    v = float(value)
    for d in range(1, max_digits + 1):
        if math.isclose(float(f"{v:.{d}g}"), v, rel_tol=1e-9, abs_tol=0.0):
            return d
    return max_digits


def quantity(key: str, label: str, si_value: float, unit: str, source: str, digits: int | None = None,
             note: str = "") -> Quantity:
    """A :class:`Quantity` from an SI value (``si_value`` in the SI unit of the display ``unit``).

    ``digits=None`` shows a paper value exactly as quoted (:func:`exact_digits`) and anything else
    with 3 significant digits.
    """
    value = float(si_value) / DISPLAY_UNITS.get(unit, (unit, 1.0))[1]
    if source != "paper" and unit in DISPLAY_UNITS and value != 0.0 and not 1e-3 <= abs(value) < 1e3:
        # the display unit was chosen for the paper's sizes: another device's 6470 µW reads 6.47 mW
        # (a paper value stays as the paper prints it; the key is the quantity's identifier and stays)
        si, _ = DISPLAY_UNITS[unit]
        factor, better = scale_for(float(si_value), si)
        if DISPLAY_UNITS.get(better, (None, None)) == (si, factor):
            unit, value = better, float(si_value) / factor
    if digits is None:
        digits = exact_digits(value) if source == "paper" else 3
    return Quantity(key, label, value, unit, source, digits, note)


@dataclass(frozen=True)
class Text:
    """A named result in words (a selected model, a sentence from the diagnosis).

    Parameters
    ----------
    key : str
        Unique key (summary.json ``texts``).
    label : str
        What it is.
    text : str
        The words shown.
    source : str
        ``"paper"``, ``"computed"`` or ``"measured"``.
    badge : bool
        Show the source badge after the text (for results; names and definitions need none).
    absent : bool
        The text stands for a number that does not exist ("no jump"); summary.json adds ``"value": null``.
    """

    key: str
    label: str
    text: str
    source: str = "computed"
    badge: bool = False
    absent: bool = False  # stands for a number that does not exist (no jump): summary.json value null

    def to_dict(self) -> dict[str, Any]:
        out = {"label": self.label, "text": self.text, "source": self.source}
        if self.absent:
            out["value"] = None
        return out


@dataclass(frozen=True)
class Range:
    """A closed interval of two quantities of the same unit, shown ``[lo – hi] unit``."""

    lo: Quantity
    hi: Quantity


Cell = Union[Quantity, Text, Range, str, None]
Fragment = Union[str, Quantity, Text]


@dataclass(frozen=True)
class Table:
    """A table of cells; a header row and a caption.

    Parameters
    ----------
    key : str
        Identifier (HTML id).
    caption : sequence of fragments
        Caption above the table.
    columns : tuple of str
        Column headings.
    rows : tuple of tuples of cells
        Body rows; a cell is a Quantity, Text, Range, plain string or None (empty).
    """

    key: str
    caption: tuple[Fragment, ...]
    columns: tuple[str, ...]
    rows: tuple[tuple[Cell, ...], ...]


@dataclass(frozen=True)
class FigureBlock:
    """A figure on the page: the saved file and its caption fragments."""

    record: FigureRecord
    caption: tuple[Fragment, ...]


@dataclass(frozen=True)
class Section:
    """One section of the page.

    Parameters
    ----------
    key : str
        Identifier (HTML anchor).
    title : str
        Heading.
    status : str
        ``"ok"``, ``"missing"`` (a part of fwnav not available in this build) or ``"failed"``.
    message : str
        Why it is missing or failed (empty when ok).
    blocks : tuple
        Content in order: paragraphs (tuple of fragments), Table, FigureBlock.
    """

    key: str
    title: str
    status: str = "ok"
    message: str = ""
    blocks: tuple = ()

    def items(self) -> Iterator[Quantity | Text]:
        """Every Quantity and Text in this section, in page order."""
        for block in self.blocks:
            yield from _block_items(block)


def _fragment_items(fragments: Iterable[Fragment]) -> Iterator[Quantity | Text]:
    for f in fragments:
        if isinstance(f, (Quantity, Text)):
            yield f


def _block_items(block) -> Iterator[Quantity | Text]:
    if isinstance(block, Table):
        yield from _fragment_items(block.caption)
        for row in block.rows:
            for cell in row:
                if isinstance(cell, (Quantity, Text)):
                    yield cell
                elif isinstance(cell, Range):
                    yield cell.lo
                    yield cell.hi
    elif isinstance(block, FigureBlock):
        yield from _fragment_items(block.caption)
    else:
        yield from _fragment_items(block)


@dataclass(frozen=True)
class Document:
    """The whole page: title, lead paragraph, sections, provenance (plain strings), warnings for the reader."""

    title: str
    lead: tuple[Fragment, ...]
    sections: tuple[Section, ...]
    provenance: dict = field(default_factory=dict)
    warnings: tuple[str, ...] = ()

    def items(self) -> list[Quantity | Text]:
        """Every Quantity and Text of the page; a key used twice must carry the same content."""
        seen: dict[str, Quantity | Text] = {}
        out: list[Quantity | Text] = []
        for item in list(_fragment_items(self.lead)) + [i for s in self.sections for i in s.items()]:
            prev = seen.get(item.key)
            if prev is None:
                seen[item.key] = item
                out.append(item)
            elif prev != item:
                raise ValueError(f"report key {item.key!r} used for two different items")
        return out

    def figures(self) -> list[FigureRecord]:
        return [b.record for s in self.sections for b in s.blocks if isinstance(b, FigureBlock)]


@dataclass(frozen=True)
class ReportFiles:
    """Paths written by :func:`write_report`."""

    html_path: Path
    summary_path: Path
    figures_path: Path


# ------------------------------------------------------------------------------------------
# rendering
# ------------------------------------------------------------------------------------------

def _fragment_data(f) -> dict[str, Any]:
    """One fragment or table cell as plain data for the template."""
    if f is None:
        return {"kind": "empty"}
    if isinstance(f, Quantity):
        letter, meaning = SOURCES[f.source]
        return {"kind": "quantity", "key": f.key, "text": f.text, "unit": f.unit, "source": f.source,
                "letter": letter, "meaning": meaning,
                "title": f"{f.label} ({meaning}){': ' + f.note if f.note else ''}"}
    if isinstance(f, Range):
        return {"kind": "range", "lo": _fragment_data(f.lo), "hi": _fragment_data(f.hi)}
    if isinstance(f, Text):
        letter, meaning = SOURCES[f.source]
        return {"kind": "text", "key": f.key, "text": f.text, "source": f.source, "badge": f.badge,
                "letter": letter, "meaning": meaning, "title": f"{f.label} ({meaning})"}
    return {"kind": "str", "text": str(f)}


def _figure_src(record: FigureRecord, base: Path | None) -> str:
    if base is None:
        return record.file
    return "data:image/png;base64," + base64.b64encode((base / record.file).read_bytes()).decode("ascii")


def _block_data(block, base: Path | None) -> dict[str, Any]:
    if isinstance(block, Table):
        return {"kind": "table", "key": block.key, "caption": [_fragment_data(f) for f in block.caption],
                "columns": list(block.columns), "rows": [[_fragment_data(c) for c in row] for row in block.rows]}
    if isinstance(block, FigureBlock):
        r = block.record
        return {"kind": "figure", "name": r.name, "src": _figure_src(r, base), "width": r.width_px,
                "height": r.height_px, "alt": r.caption, "caption": [_fragment_data(f) for f in block.caption]}
    return {"kind": "paragraph", "fragments": [_fragment_data(f) for f in block]}


def page_data(doc: Document, embed_from: str | Path | None = None) -> dict[str, Any]:
    """The document as the plain data the template lays out (documented at the top of the template)."""
    base = Path(embed_from) if embed_from is not None else None
    doc.items()  # raises on a key used for two different numbers
    return {
        "title": doc.title,
        "sub": " · ".join(f"{k}: {v}" for k, v in doc.provenance.items() if k in ("device", "generated_utc", "fwnav")),
        "lead": [_fragment_data(f) for f in doc.lead],
        "warnings": list(doc.warnings),
        "sources": [{"name": n, "letter": letter, "meaning": meaning} for n, (letter, meaning) in SOURCES.items()],
        "sections": [{"key": s.key, "title": s.title, "status": s.status, "message": s.message,
                      "blocks": [_block_data(b, base) for b in s.blocks]} for s in doc.sections],
    }


def template_environment():
    """The Jinja2 environment of fwnav's pages (``fwnav/templates``; HTML autoescaped)."""
    import jinja2

    return jinja2.Environment(loader=jinja2.PackageLoader("fwnav", "templates"), autoescape=True,
                              trim_blocks=True, lstrip_blocks=True, undefined=jinja2.StrictUndefined)


def plain_text(fragments: Sequence[Fragment]) -> str:
    """Fragments as plain text (numbers with their units), for a terminal."""
    out = []
    for f in fragments:
        if isinstance(f, Quantity):
            out.append(f"{f.text} {f.unit}".rstrip())
        elif isinstance(f, Text):
            out.append(f.text)
        else:
            out.append(str(f))
    return "".join(out)


def render_html(doc: Document, embed_from: str | Path | None = None) -> str:
    """The page as one HTML string (templates/report.html.j2; no script, no external resource).

    Parameters
    ----------
    doc : Document
        The content.
    embed_from : str, Path or None
        A folder: the figure files are read from it and embedded as base64 data URIs (one file
        that works on its own). None: figures are linked by their relative paths.
    """
    return template_environment().get_template(TEMPLATE).render(doc=page_data(doc, embed_from))


def summary_dict(doc: Document, extra: dict | None = None, figures: Sequence[FigureRecord] | None = None) -> dict[str, Any]:
    """Everything on the page, machine-readable (the content of summary.json)."""
    quantities: dict[str, Any] = {}
    texts: dict[str, Any] = {}
    section_of = {}
    for s in doc.sections:
        for item in s.items():
            section_of.setdefault(item.key, s.key)
    for item in doc.items():
        entry = item.to_dict()
        entry["section"] = section_of.get(item.key, "lead")
        (quantities if isinstance(item, Quantity) else texts)[item.key] = entry
    out = {
        "schema_version": SUMMARY_SCHEMA_VERSION,
        "title": doc.title,
        "status": "complete" if all(s.status == "ok" for s in doc.sections) else "incomplete",
        "sections": [{"key": s.key, "title": s.title, "status": s.status, "message": s.message}
                     for s in doc.sections],
        "quantities": quantities,
        "texts": texts,
        "figures": [r.to_dict() for r in (doc.figures() if figures is None else figures)],
        "provenance": doc.provenance,
    }
    if extra:
        out.update(extra)
    return out


def write_report(doc: Document, out_dir: str | Path, extra: dict | None = None,
                 figures_dir: str | None = None) -> ReportFiles:
    """Write ``report.html`` (figures embedded), ``summary.json`` and ``figures.json`` into ``out_dir``.

    Parameters
    ----------
    doc : Document
        The page content.
    out_dir : str or Path
        Output folder (created); the figures are expected under it already (their record paths).
    extra : dict or None
        Additional top-level entries for summary.json.
    figures_dir : str or None
        Folder under ``out_dir`` that keeps the figures as PNG files (``<name>.png``); None = the
        figure files are removed once embedded, and report.html is the one file to keep.
    """
    import dataclasses

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    html_path = out / "report.html"
    summary_path = out / "summary.json"
    figures_path = out / "figures.json"
    page = render_html(doc, out)
    records = doc.figures()
    moved = {}
    for r in records:
        src = out / r.file
        if figures_dir is not None:
            dest = out / figures_dir / f"{r.name}.png"
            dest.parent.mkdir(parents=True, exist_ok=True)
            src.replace(dest)
            moved[r.name] = dest.relative_to(out).as_posix()
        else:
            src.unlink(missing_ok=True)
    for folder in sorted({(out / r.file).parent for r in records}, key=lambda p: -len(p.parts)):
        while folder != out and folder.is_dir() and not any(folder.iterdir()):
            folder.rmdir()
            folder = folder.parent
    records = [dataclasses.replace(r, file=moved.get(r.name)) for r in records]
    summary = summary_dict(doc, extra, records)
    atomic_write_text(html_path, page)
    atomic_write_text(summary_path, json.dumps(summary, indent=2, ensure_ascii=False) + "\n")
    atomic_write_text(figures_path, json.dumps([r.to_dict() for r in records], indent=2, ensure_ascii=False) + "\n")
    return ReportFiles(html_path, summary_path, figures_path)
