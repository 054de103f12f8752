"""`fwnav reproduce` end to end on the paper prototype, into a temporary folder.

The report is checked from the outside: the HTML is parsed (every linked file exists and is a
PNG that decodes; no external resource; every number on the page carries a ``data-key`` whose
text and value match summary.json), figures.json gives the axis labels each figure had when it
was saved (every numeric axis has a unit in [brackets]), and the exit codes are those of the CLI.
One run of the pipeline is shared by the module (it is the expensive part).
"""

from __future__ import annotations

import importlib
import json
import math
import re
from html.parser import HTMLParser
from pathlib import Path

import matplotlib.image as mpimg
import numpy as np
import pytest

from fwnav import cli
R = importlib.import_module("fwnav.reproduce.pipeline")  # the module whose _STEPS the run reads
from fwnav.reproduce.context import ReproduceConfig, _Context, _given_keys
from fwnav.reproduce.efficiency import _s5_row
from fwnav.reproduce.fig10 import _jump_item
from fwnav.reproduce.kem import _rest_quantity
from fwnav.reproduce.paper_results import _fig10_knl
from fwnav._figures import UNIT_PATTERN
from fwnav.report import parse_number

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
REPORT_SECTIONS = ("kem", "table1", "table2", "fig8", "fig10", "fig11", "efficiency", "diagnosis", "provenance")


class _PageParser(HTMLParser):
    """Collects <img src>, every href/src, tags used, the text of each data-key element, and the
    visible text that is outside any data-key element (where no number with a unit may hide)."""

    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.images: list[str] = []
        self.urls: list[str] = []
        self.tags: set[str] = set()
        self.keyed: list[tuple[str, str, str]] = []  # (key, class, text)
        self.section_ids: list[str] = []
        self.unkeyed_text: list[str] = []
        self._stack: list[list] = []  # open data-key elements: [key, class, tag, text parts]
        self._in_head = 0

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        self.tags.add(tag)
        if tag in ("style", "title"):
            self._in_head += 1
        if tag == "img":
            self.images.append(a.get("src", ""))
        for name in ("src", "href"):
            if name in a:
                self.urls.append(a[name])
        if tag == "section" and "id" in a:
            self.section_ids.append(a["id"])
        if "data-key" in a:
            self._stack.append([a["data-key"], a.get("class", ""), tag, []])

    def handle_endtag(self, tag):
        if tag in ("style", "title"):
            self._in_head -= 1
        if self._stack and self._stack[-1][2] == tag:
            key, cls, _, parts = self._stack.pop()
            self.keyed.append((key, cls, "".join(parts)))

    def handle_data(self, data):
        for entry in self._stack:
            entry[3].append(data)
        if not self._stack and not self._in_head:
            self.unkeyed_text.append(data)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce_out")
    cache = tmp_path_factory.mktemp("reproduce_cache")
    code = cli.main(["--quiet", "reproduce", "--out", str(out), "--cache-dir", str(cache)])
    page = (out / "report.html").read_text(encoding="utf-8")
    parser = _PageParser()
    parser.feed(page)
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    figures = json.loads((out / "figures.json").read_text(encoding="utf-8"))
    return {"code": code, "out": out, "cache": cache, "page": page, "parser": parser,
            "summary": summary, "figures": figures}


@pytest.mark.slow
def test_exit_code_and_status(run):
    assert run["code"] == 0
    assert run["summary"]["status"] == "complete", run["summary"]["sections"]
    assert [s["key"] for s in run["summary"]["sections"]] == list(REPORT_SECTIONS)
    assert all(s["status"] == "ok" for s in run["summary"]["sections"])
    assert run["parser"].section_ids == list(REPORT_SECTIONS)


@pytest.mark.slow
def test_every_figure_is_an_embedded_png_of_at_least_150_dpi(run):
    import base64
    import io

    images = run["parser"].images
    assert len(images) >= 6  # k_em, Fig. 8, Fig. 10, Fig. 11 (cycle + bars), diagnosis
    for src in images:
        assert src.startswith("data:image/png;base64,"), src[:40]
        data = base64.b64decode(src.split(",", 1)[1])
        assert data[:8] == PNG_SIGNATURE
        pixels = mpimg.imread(io.BytesIO(data))
        assert pixels.ndim == 3 and pixels.shape[0] > 100 and pixels.shape[1] > 100
        assert float(np.std(pixels)) > 0.01, "blank figure"
        assert pixels.shape[1] >= 7.6 * 150 - 1  # the 7.6 in wide figures at >= 150 dpi
    # One file to keep: nothing else but the machine-readable summaries next to it.
    # (and the manifest of what fwnav wrote there, so that it never replaces a user's file)
    assert sorted(p.name for p in run["out"].iterdir()) == [".fwnav-manifest.json", "figures.json", "report.html",
                                                            "summary.json"]


@pytest.mark.slow
def test_page_is_self_contained(run):
    parser = run["parser"]
    assert "script" not in parser.tags and "link" not in parser.tags and "iframe" not in parser.tags
    for url in parser.urls:
        assert not re.match(r"^[a-z]+:", url) or url.startswith("data:image/png"), url
        if not url.startswith("#") and not url.startswith("data:"):
            assert (run["out"] / url).exists(), url
    assert "url(" not in run["page"] and "@import" not in run["page"]


@pytest.mark.slow
def test_figures_have_labelled_axes_with_units(run):
    figures = run["figures"]
    assert len(figures) == len(run["parser"].images) and all(f["file"] is None for f in figures)
    for fig in figures:
        assert fig["axes"], fig["name"]
        assert fig["caption"].strip(), fig["name"]
        for ax in fig["axes"]:
            for axis in ("x", "y"):
                label = ax[f"{axis}label"]
                if ax[f"{axis}_categorical"]:
                    assert label.strip(), (fig["name"], axis)
                elif label:
                    assert UNIT_PATTERN.search(label), (fig["name"], axis, label)
            assert ax["ylabel"].strip(), fig["name"]
        assert any(ax["xlabel"].strip() for ax in fig["axes"]), fig["name"]


@pytest.mark.slow
def test_summary_matches_the_numbers_on_the_page(run):
    summary = run["summary"]
    quantities, texts = summary["quantities"], summary["texts"]
    seen = set()
    for key, cls, text in run["parser"].keyed:
        seen.add(key)
        if "q" in cls.split():
            assert key in quantities, key
            entry = quantities[key]
            assert text == entry["text"], (key, text, entry["text"])
            # The shown number is the stored value rounded to the stated significant digits.
            rounded = float(f"{entry['value']:.{entry['digits']}g}")
            assert parse_number(text) == pytest.approx(rounded, rel=1e-12, abs=1e-300), key
            assert entry["source"] in ("paper", "derived", "computed", "measured", "assumed")
            assert math.isclose(entry["si_value"], entry["value"] * _factor(entry), rel_tol=1e-12)
        else:
            assert key in texts, key
            assert text == texts[key]["text"], key
    assert seen == set(quantities) | set(texts)


# A number followed by a physical unit, e.g. "4.6 µW", "60 mA", "267 Hz", "12 %".
_NUMBER_WITH_UNIT = re.compile(r"\d(?:[\d.,]*\d)?(?:×10[⁰¹²³⁴⁵⁶⁷⁸⁹⁻]+)?\s*"
                               r"(?:[mµn]?(?:A|V|W|Ω|H|N/A|N|m|s|J|T)|Hz|mg|kg|%|°)(?![\w/])")


@pytest.mark.slow
def test_no_number_with_unit_outside_a_keyed_element(run):
    text = " ".join(run["parser"].unkeyed_text)
    leaks = [m.group(0) for m in _NUMBER_WITH_UNIT.finditer(text)]
    assert not leaks, f"numbers with units on the page without a data-key (so not in summary.json): {leaks}"


def _factor(entry):
    from fwnav.report import DISPLAY_UNITS

    return DISPLAY_UNITS.get(entry["unit"], (entry["unit"], 1.0))[1]


@pytest.mark.slow
def test_paper_values_and_physics_on_the_page(run):
    q = run["summary"]["quantities"]
    # Table 2: f1 from the used values k = 19.1 N/m, m = 6.78 mg.
    assert q["table2.f1_Hz"]["si_value"] == pytest.approx(math.sqrt(19.1 / 6.78e-6) / (2 * math.pi), rel=1e-12)
    assert q["table2.paper_f1_Hz"]["source"] == "paper"
    # Table 1: the paper's theoretical column is quoted exactly.
    assert q["table1.r60um.paper_theoretical_mOhm"]["text"] == "75"
    assert q["table1.r25um.paper_theoretical_mOhm"]["text"] == "435"


def test_bad_device_file_exits_2(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[magnet]\ndiameter_m = 1.5\nheight_m = 0.5e-3\npolarization_T = 1.4\n", encoding="utf-8")
    code = cli.main(["reproduce", "--device", str(bad), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2
    assert "diameter_m" in err and "Traceback" not in err
    assert len([line for line in err.splitlines() if "error" in line]) == 1


def test_missing_data_file_exits_2(tmp_path, capsys):
    code = cli.main(["-q", "reproduce", "--data", str(tmp_path / "nope.csv"), "--out", str(tmp_path / "o"),
                     "--cache-dir", str(tmp_path / "c")])
    err = capsys.readouterr().err
    assert code == 2
    assert "nope.csv" in err and "Traceback" not in err


def test_internal_error_exits_1_and_still_writes_the_report(tmp_path, capsys, monkeypatch):
    def broken(ctx):
        raise RuntimeError("synthetic failure")

    steps = tuple((key, broken if key == "table2" else fn) for key, fn in R._STEPS if key in ("table1", "table2"))
    monkeypatch.setattr(R, "_STEPS", steps)
    code = cli.main(["reproduce", "--out", str(tmp_path / "o"), "--cache-dir", str(tmp_path / "c")])
    err = capsys.readouterr().err
    assert code == 1
    assert "synthetic failure" in err and "report" in err
    summary = json.loads((tmp_path / "o" / "summary.json").read_text(encoding="utf-8"))
    assert {s["key"]: s["status"] for s in summary["sections"]}["table2"] == "failed"


def test_a_section_that_cannot_be_computed_exits_2_and_keeps_the_page(tmp_path, capsys, monkeypatch):
    device = tmp_path / "beam.toml"  # valid, but without magnet and coil: no k_em table
    device.write_text("[mechanics]\nmass_kg = 6.78e-6\nstiffness_N_per_m = 19.1\ndamping_N_s_per_m = 8.5e-4\n",
                      encoding="utf-8")
    monkeypatch.setattr(R, "_STEPS", tuple((k, fn) for k, fn in R._STEPS if k in ("kem", "table2")))
    code = cli.main(["reproduce", "--device", str(device), "--out", str(tmp_path / "o"),
                     "--data", str(_clean_sweep(tmp_path))])
    err = capsys.readouterr().err
    assert code == 2
    errors = [line for line in err.splitlines() if "error" in line]
    assert len(errors) == 1 and "[coil]" in errors[0] and "kem" in errors[0]
    summary = json.loads((tmp_path / "o" / "summary.json").read_text(encoding="utf-8"))
    status = {s["key"]: s["status"] for s in summary["sections"]}
    assert status["kem"] == "failed" and status["table2"] == "ok"


def _clean_sweep(folder: Path) -> Path:
    path = folder / "clean.csv"
    rows = ["frequency_Hz,force_peak_N,amplitude_m"] + [f"{f},1e-4,{1e-5 * (1 + k % 3)}" for k, f in
                                                         enumerate(range(250, 260))]
    path.write_text("\n".join(rows) + "\n", encoding="utf-8")
    return path


@pytest.mark.slow
def test_badges_say_where_each_number_comes_from(run):
    q = run["summary"]["quantities"]
    assert q["device.rest_offset_mm"]["source"] == "assumed"
    # Derived from the paper's values, not printed in it: R_b = P_a/I², P_m from the 98 % share, η_e, 267 Hz.
    for row in ("R_b", "P_m", "eta_e", "frequency"):
        assert q[f"efficiency.rows.{row}.paper"]["source"] == "derived", row
    assert q["efficiency.rows.R_b.paper"]["text"] == "80" and q["efficiency.rows.P_m.paper"]["text"] == "5.76"
    assert q["efficiency.rows.P_a.paper"]["source"] == "paper"
    # A parameter held at the device's value is not "measured".
    assert q["diagnosis.baseline.params.mass.value"]["source"] == "paper"
    assert run["summary"]["texts"]["diagnosis.baseline.params.mass.uncertainty"]["text"] == "fixed at the device's value"


@pytest.mark.slow
def test_summary_keys_are_names_and_never_both_value_and_object(run):
    summary = run["summary"]
    keys = sorted(set(summary["quantities"]) | set(summary["texts"]))
    assert not [k for k in keys if re.search(r"(row|level|discrepancy|data|step)\d", k)]
    conflicts = [k for k in keys if any(o.startswith(k + ".") for o in keys)]
    assert not conflicts, conflicts
    # The held-out error ratio and the fitted force gain have distinct names.
    assert "diagnosis.heldout_error_ratio" in summary["quantities"]
    assert "diagnosis.baseline.params.force_gain.value" in summary["quantities"]


@pytest.mark.slow
def test_page_text_for_people(run):
    parser = run["parser"]
    # The device table of the provenance quotes the device file's own keys: those stay as written.
    shown = " ".join(t for k, _, t in parser.keyed if not k.startswith("provenance.device.")) + " ".join(
        t for t in parser.unkeyed_text if "_N_" not in t)
    headers = {v["text"] for k, v in run["summary"]["texts"].items() if k.endswith(".header")}
    for h in headers:
        shown = shown.replace(h, "")
    for ascii_unit in (" uW", " um ", "mOhm", "omega", "eta_", "_N_per_m", "_misfit_", "^1.", "^2"):
        assert ascii_unit not in shown, ascii_unit
    assert "not significant" not in shown
    # Tables scroll sideways on a narrow screen instead of widening the page.
    assert run["page"].count("<div class=\"scroll\"><table") == run["page"].count("<table")


def test_rest_offset_and_derived_rows_are_badged():
    from emfield import paper_prototype

    assert _rest_quantity(paper_prototype()).source == "assumed"
    assert _s5_row("R_b")[2] == "derived" and _s5_row("P_a")[2] == "paper"


BIG_MAGNET = Path(__file__).resolve().parents[2] / "examples" / "devices" / "big_magnet.toml"


# What varies from run to run: the provenance's values, the per-turn table's build time and file.
_RUN_DEPENDENT_KEYS = ("provenance.", "kem.per_turn.get_s", "kem.per_turn.path")


def _page_text(page: str) -> str:
    """The page's words and numbers, without what varies from run to run or clone to clone (a step
    of 0.0267 s must not read as the paper's 267 Hz): the run-dependent keys, the generation time
    and the device file's path."""
    parser = _PageParser()
    parser.feed(page)
    keyed = [t for k, _, t in parser.keyed if not k.startswith(_RUN_DEPENDENT_KEYS)]
    unkeyed = [t for t in parser.unkeyed_text if "generated_utc:" not in t]
    return " ".join(" ".join(keyed + unkeyed).replace(str(BIG_MAGNET), "<device>").split())


def test_user_device_tables_state_its_own_numbers_with_given_badges(tmp_path, monkeypatch):
    # issue 20 item 2: Table 1/2 of another device: its coil and mechanics, no paper numbers
    monkeypatch.setattr(R, "_STEPS", tuple((k, fn) for k, fn in R._STEPS if k in ("table1", "table2")))
    out = tmp_path / "out"
    assert cli.main(["-q", "reproduce", "--device", str(BIG_MAGNET), "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    q = summary["quantities"]
    assert not [k for k, v in q.items() if v["source"] == "paper"]
    assert "table2.paper_mean_mass_mg" not in q and "table2.paper_f1_Hz" not in q and "table1.turns" not in q
    assert q["table1.device.turns"]["si_value"] == 40 and q["table1.device.turns"]["source"] == "given"
    assert q["table1.device.inner_radius_mm"]["si_value"] == pytest.approx(1.75e-3, rel=1e-12)
    # R_b = rho * sum(2 pi r_turn) / (pi a^2): 4 layers of 10 turns at r = 1.8, 1.9, 2.0, 2.1 mm
    r_b = 1.68e-8 * 10 * 2 * math.pi * (1.8e-3 + 1.9e-3 + 2.0e-3 + 2.1e-3) / (math.pi * 50e-6 ** 2)
    assert q["table1.device.true_radius_mOhm"]["si_value"] == pytest.approx(r_b, rel=1e-9)
    assert r_b == pytest.approx(1.048, abs=5e-4)  # the R_b
    assert q["table1.resistivity_ohm_m"]["source"] == "assumed"  # not in the file: the copper default
    assert q["table2.mass_kg.device"]["source"] == "given" and q["table2.mass_kg.device"]["si_value"] == 110e-6
    assert q["table2.f1_Hz"]["si_value"] == pytest.approx(math.sqrt(400.0 / 110e-6) / (2 * math.pi), rel=1e-12)
    text = _page_text((out / "report.html").read_text(encoding="utf-8"))
    for paper_only in ("6.29", "weighed", "8 turns", "Table 1 coils", "267", "(paper"):
        assert paper_only not in text, paper_only


def test_rest_offset_is_given_when_written_and_assumed_when_defaulted():
    from emfield import load_device

    dev = load_device(BIG_MAGNET)
    assert _rest_quantity(dev, _given_keys(BIG_MAGNET)).source == "given"
    assert _rest_quantity(dev, frozenset()).source == "assumed"  # the default 0, not the user's


def test_no_jump_is_null_and_the_words_no_jump():
    from fwnav.report import summary_dict, Document, Section

    item = _jump_item("fig10.up_jump_Hz", "frequency of the up-sweep jump", None)
    doc = Document(title="t", lead=(), sections=(Section("fig10", "Fig. 10", blocks=(("jump: ", item),)),))
    entry = summary_dict(doc)["texts"]["fig10.up_jump_Hz"]
    assert entry["value"] is None and entry["text"] == "no jump"
    assert _jump_item("fig10.up_jump_Hz", "jump", 301.25).si_value == 301.25


def test_fig10_uses_the_devices_own_cubic_stiffness(tmp_path):
    from emfield import load_device, paper_prototype

    ctx = _Context(config=ReproduceConfig(), progress=None, out_dir=tmp_path)
    ctx.device = load_device(BIG_MAGNET)
    assert _fig10_knl(ctx) == 0.0  # none in the file: not the paper's 126e6
    stiff = tmp_path / "stiff.toml"
    stiff.write_text(BIG_MAGNET.read_text(encoding="utf-8") + "cubic_stiffness_N_per_m3 = 5e9\n", encoding="utf-8")
    ctx.device = load_device(stiff)
    assert _fig10_knl(ctx) == 5e9
    ctx.device = paper_prototype()
    assert _fig10_knl(ctx) == 126e6


@pytest.mark.slow
def test_user_device_page_has_no_paper_only_sentence(tmp_path, monkeypatch):
    # issue 20 item 2 end to end, without the diagnosis of the bundled set (not this device's data)
    monkeypatch.setattr(R, "_STEPS", tuple((k, fn) for k, fn in R._STEPS if k != "diagnosis"))
    out = tmp_path / "out"
    assert cli.main(["-q", "reproduce", "--device", str(BIG_MAGNET), "--out", str(out),
                     "--cache-dir", str(tmp_path / "cache")]) == 0
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    q, t = summary["quantities"], summary["texts"]
    paper_badged = [k for k, v in q.items() if v["source"] == "paper"]
    assert paper_badged == ["efficiency.current_mA"], paper_badged  # the paper's 60 mA operating point, applied
    assert t["fig10.up_jump_Hz"]["value"] is None and t["fig10.down_jump_Hz"]["text"] == "no jump"
    assert "fig10.knl_N_per_m3" not in q
    assert q["device.rest_offset_mm"]["source"] == "given"
    assert q["kem.per_turn.rest_mN_per_A"]["si_value"] == pytest.approx(-90.7e-3, abs=0.1e-3)  # the k_em
    assert not [k for k in q if ".paper" in k or "paper_" in k]
    text = _page_text((out / "report.html").read_text(encoding="utf-8"))
    for paper_only in ("6.29", "weighed", "8 turns", "1269", "75 mΩ", "jumps down at 0", "(paper:", "(paper ", "the paper does not state",
                       "as the paper states"):
        assert paper_only not in text, paper_only


def test_custom_device_warns_that_the_bundled_data_are_not_its_own(tmp_path, monkeypatch):
    from importlib import resources

    dev = tmp_path / "heavy.toml"
    text = resources.files("emfield").joinpath("data/paper_prototype.toml").read_text(encoding="utf-8")
    dev.write_text(text.replace("mass_kg = 6.78e-6", "mass_kg = 10e-6"))
    monkeypatch.setattr(R, "_STEPS", tuple((k, fn) for k, fn in R._STEPS if k == "table2"))
    code = cli.main(["-q", "reproduce", "--device", str(dev), "--out", str(tmp_path / "out")])
    assert code == 0
    page = (tmp_path / "out" / "report.html").read_text(encoding="utf-8")
    assert "was generated for the paper prototype, not for this device" in page
    summary = json.loads((tmp_path / "out" / "summary.json").read_text(encoding="utf-8"))
    # f1 from the device's own mass, not the paper's.
    assert summary["quantities"]["table2.f1_Hz"]["si_value"] == pytest.approx(
        math.sqrt(19.1 / 10e-6) / (2 * math.pi), rel=1e-12)


@pytest.mark.slow
def test_custom_device_warns_when_the_stroke_exceeds_the_coil(tmp_path, monkeypatch):
    from importlib import resources

    dev = tmp_path / "short_coil.toml"
    text = resources.files("emfield").joinpath("data/paper_prototype.toml").read_text(encoding="utf-8")
    # A 17x lighter damping: the 80 mA Fig. 8 stroke grows to ~5.6 mm, past the 0.96 mm coil.
    dev.write_text(text.replace("damping_N_s_per_m = 0.00085", "damping_N_s_per_m = 0.00005"))
    monkeypatch.setattr(R, "_STEPS", tuple((k, fn) for k, fn in R._STEPS if k in ("kem", "fig8")))
    monkeypatch.setattr(R, "_read_measured", lambda ctx: None)
    assert cli.main(["-q", "reproduce", "--device", str(dev), "--out", str(tmp_path / "out")]) == 0
    page = (tmp_path / "out" / "report.html").read_text(encoding="utf-8")
    assert "exceeds the coil height" in page and "constant coupling" in page


_KEY_PLACEHOLDERS = (
    (r"diagnosis\.candidate\.[^.]+\.", "diagnosis.candidate.<effects>."), (r"levels\.[^.]+\.", "levels.<level>."),
    (r"level_[^.]+\.", "level_<level>."), (r"params\.[^.]+\.", "params.<parameter>."),
    (r"discrepancies\.[^.]+\.", "discrepancies.<feature>."), (r"data\.[^.]+\.", "data.<file>."),
    (r"rows\.[^.]+\.", "rows.<quantity>."), (r"provenance\.device\..*\.(key|value)$", r"provenance.device.<section>.<key>.\1"),
    (r"steps\.\d+", "steps.<n>"), (r"explanations\.\d+", "explanations.<n>"),
    (r"provenance\.(package|version)\.[^.]+", r"provenance.\1.<package>"),
)


@pytest.mark.slow
def test_docs_list_every_summary_key(run):
    doc = (Path(__file__).resolve().parents[2] / "docs" / "summary-json.md").read_text(encoding="utf-8")
    listed = {line.strip() for line in doc.split("```text\n", 1)[1].split("```", 1)[0].splitlines() if line.strip()}
    found = set()
    for key in set(run["summary"]["quantities"]) | set(run["summary"]["texts"]):
        for pattern, placeholder in _KEY_PLACEHOLDERS:
            key = re.sub(pattern, placeholder, key)
        found.add(key)
    assert found == listed, (sorted(found - listed), sorted(listed - found))


def test_reproduce_result_reads_well(tmp_path, monkeypatch):
    # issue 20 item 13: short repr with the key numbers, success/status/message, message not empty
    monkeypatch.setattr(R, "_STEPS", tuple((k, fn) for k, fn in R._STEPS if k == "table2"))
    res = R.reproduce(R.ReproduceConfig(out_dir=tmp_path / "out"))
    assert res.status == "complete" and res.success is True
    assert res.message.startswith("every section computed (2 sections)") and str(res.files.html_path) in res.message
    text = repr(res)
    assert text.startswith("ReproduceResult(status='complete', sections_ok='2/2'") and len(text) < 400
    run = res.to_dict()["run"]
    assert run["success"] is True and run["message"] == res.message
    assert json.loads(res.to_json())["run"]["status"] == "complete"
