"""fwnav.report: number formatting, the document model and the self-contained page."""

from __future__ import annotations

import json
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fwnav.report import (
    Document,
    Quantity,
    Range,
    Section,
    Table,
    Text,
    exact_digits,
    format_number,
    parse_number,
    quantity,
    render_html,
    summary_dict,
    write_report,
)


@settings(deadline=None, derandomize=True, max_examples=300)
@given(st.floats(min_value=-1e12, max_value=1e12, allow_nan=False, allow_infinity=False).filter(
    lambda v: v == 0 or abs(v) > 1e-12), st.integers(min_value=1, max_value=6))
def test_parse_inverts_format_to_the_digits_shown(value, digits):
    shown = parse_number(format_number(value, digits))
    assert shown == pytest.approx(float(f"{value:.{digits}g}"), rel=1e-12, abs=0.0)


def test_format_examples():
    assert format_number(267.08, 4) == "267.1"
    assert format_number(-0.0747, 3) == "−0.0747"
    assert format_number(1.26e8, 3) == "1.26×10⁸"
    assert format_number(3.2e-5, 2) == "3.2×10⁻⁵"
    assert format_number(60.0, 9) == "60"  # counts and exact integers without trailing zeros
    with pytest.raises(ValueError):
        format_number(math.nan)


def test_paper_values_keep_their_quoted_digits():
    assert exact_digits(18.7) == 3 and exact_digits(0.00045) == 2 and exact_digits(435.0) == 3
    q = quantity("k", "stiffness", 18.7, "N/m", "paper")
    assert q.text == "18.7"
    assert quantity("r", "resistance", 0.075, "mΩ", "paper").text == "75"
    assert quantity("c", "computed", 0.0747123, "mΩ", "computed").text == "74.7"


def test_quantity_units_and_validation():
    q = quantity("p", "power", 288e-6, "µW", "paper")
    assert q.value == pytest.approx(288.0) and q.si_value == pytest.approx(288e-6) and q.si_unit == "W"
    assert Quantity("x", "odd unit", 2.0, "Hz/mm²", "computed").si_unit == "Hz/mm²"  # taken as SI
    with pytest.raises(ValueError, match="source"):
        quantity("s", "bad source", 1.0, "Hz", "guessed")
    with pytest.raises(ValueError, match="finite"):
        quantity("n", "nan", math.nan, "Hz", "computed")


def _doc() -> Document:
    a = quantity("a.f", "frequency", 267.1, "Hz", "computed", digits=4)
    lo, hi = quantity("a.lo", "low", 17.0, "N/m", "paper"), quantity("a.hi", "high", 37.8, "N/m", "paper")
    sec = Section("a", "A <section>", blocks=(
        ("f1 = ", a, " & more", Text("a.t", "a text", "<b>not bold</b>", "computed", badge=True)),
        Table("t", ("caption ", a), ("x", "range"), ((Text("a.name", "name", "k"), Range(lo, hi)),)),
    ))
    missing = Section("b", "B", status="missing", message="not in this build")
    return Document("Title", ("lead ", a), (sec, missing), {"device": "d", "fwnav": "0"})


def test_page_escapes_text_and_has_no_external_resources():
    page = render_html(_doc())
    assert "<b>not bold</b>" not in page and "&lt;b&gt;not bold&lt;/b&gt;" in page
    assert "A &lt;section&gt;" in page
    assert "<script" not in page and "http://" not in page and "https://" not in page and "<link" not in page
    assert 'data-key="a.f"' in page and 'data-key="a.lo"' in page and 'data-key="a.t"' in page
    assert "not in this build" in page and "status-missing" in page


def test_summary_holds_every_item_once(tmp_path):
    doc = _doc()
    summary = summary_dict(doc)
    assert set(summary["quantities"]) == {"a.f", "a.lo", "a.hi"}
    assert set(summary["texts"]) == {"a.t", "a.name"}
    assert summary["quantities"]["a.f"]["text"] == "267.1"
    assert summary["status"] == "incomplete"
    files = write_report(doc, tmp_path)
    assert json.loads(files.summary_path.read_text(encoding="utf-8")) == json.loads(json.dumps(summary))
    assert files.html_path.read_text(encoding="utf-8").startswith("<!DOCTYPE html>")


def test_one_key_for_two_different_numbers_is_refused():
    a = quantity("k", "one", 1.0, "Hz", "computed")
    b = quantity("k", "other", 2.0, "Hz", "computed")
    doc = Document("T", (), (Section("s", "S", blocks=((a, b),)),))
    with pytest.raises(ValueError, match="two different"):
        render_html(doc)


def test_self_contained_page_embeds_the_figures(tmp_path):
    import base64

    from fwnav import _figures as F
    from fwnav.report import FigureBlock

    with F.styled():
        fig, axes = F.new_figure()
        axes[0, 0].plot([0, 1], [1, 0])
        axes[0, 0].set_xlabel("time [s]")
        axes[0, 0].set_ylabel("power [µW]")
    rec = F.save_figure(fig, tmp_path, "f", "a figure")
    png = (tmp_path / "figures" / "f.png").read_bytes()
    doc = Document("T", (), (Section("s", "S", blocks=(FigureBlock(rec, ("caption",)),)),))
    page = write_report(doc, tmp_path).html_path.read_text(encoding="utf-8")
    uri = page.split('src="data:image/png;base64,', 1)[1].split('"', 1)[0]
    assert base64.b64decode(uri) == png
    assert not (tmp_path / "figures").exists()  # the page is the one file to keep
    F.save_figure(fig, tmp_path, "f", "a figure")
    files = write_report(doc, tmp_path, figures_dir="png")
    assert (tmp_path / "png" / "f.png").read_bytes() == png
    assert json.loads(files.summary_path.read_text())["figures"][0]["file"] == "png/f.png"
