"""fwnav.progress: a line per step longer than the threshold, bars for counted steps, quiet/verbose."""

from __future__ import annotations

import io

import pytest

from fwnav.progress import Progress


def _lines(stream: io.StringIO) -> list[str]:
    return [line.strip() for line in stream.getvalue().replace("\r", "\n").splitlines() if line.strip()]


def test_only_long_steps_get_a_line_with_their_duration(monkeypatch):
    import types

    import fwnav.progress

    now = [100.0]    # a clock the test moves: a pause of the machine cannot make "quick" long
    monkeypatch.setattr(fwnav.progress, "time", types.SimpleNamespace(perf_counter=lambda: now[0]))
    out = io.StringIO()
    prog = Progress(stream=out, threshold_s=0.05)
    with prog.step("quick"):
        pass
    with prog.step("long"):
        now[0] += 0.06
    lines = _lines(out)
    assert not any(line.startswith("quick") for line in lines)
    long_lines = [line for line in lines if line.startswith("long:")]
    assert len(long_lines) == 1 and long_lines[0].endswith(" s")
    assert [r.name for r in prog.records] == ["quick", "long"]
    assert prog.records[1].duration_s >= 0.05 and prog.total_s >= prog.records[1].duration_s


def test_counted_step_shows_a_bar_and_reports_its_count():
    out = io.StringIO()
    prog = Progress(stream=out, threshold_s=0.0)
    with prog.step("items", total=4) as bar:
        for _ in range(3):
            bar.advance()
        bar(4, 4)  # the callback form sets the absolute count
    text = out.getvalue()
    assert "items:" in text and "/4 [" in text  # the tqdm bar was drawn
    assert any(line.startswith("items: ") and "(4 items)" in line for line in _lines(out))
    assert prog.records[-1].count == 4


def test_quiet_prints_nothing_and_still_records():
    out = io.StringIO()
    prog = Progress(quiet=True, verbose=True, stream=out, threshold_s=0.0)
    with prog.step("a", total=2) as bar:
        bar.advance(2)
    prog.info("hello")
    prog.debug("detail")
    assert out.getvalue() == ""
    assert prog.records[0].count == 2
    assert not prog.verbose  # quiet wins


def test_verbose_announces_steps_and_prints_debug():
    out = io.StringIO()
    prog = Progress(verbose=True, stream=out)
    with prog.step("a"):
        prog.debug("inside")
    lines = _lines(out)
    assert lines[0] == "... a" and "inside" in lines and lines[-1].startswith("a: ")


def test_lines_printed_while_a_bar_is_active_are_not_lost():
    out = io.StringIO()
    prog = Progress(stream=out, threshold_s=0.0)
    with prog.step("outer", total=1) as bar:
        with prog.step("inner"):
            pass
        bar.advance()
    lines = _lines(out)
    assert any(line.startswith("inner: ") for line in lines)
    assert any(line.startswith("outer: ") for line in lines)


@pytest.mark.slow
def test_a_long_step_without_count_shows_its_running_time_on_a_terminal():
    import time

    class Terminal(io.StringIO):
        def isatty(self):
            return True

    out = Terminal()
    prog = Progress(stream=out, threshold_s=0.05)
    with prog.step("build"):
        time.sleep(0.7)
    text = out.getvalue()
    assert "  build: 0 s …" in text or "  build: 1 s …" in text
    last = text.split("\x1b[2K")[-1].strip()                  # running line cleared, then the duration
    assert last.startswith("build: ") and last.endswith(" s")
    assert 0.7 <= float(last.removeprefix("build: ").removesuffix(" s")) < 0.7 + 10.0  # a loaded machine sleeps long
    piped = io.StringIO()
    with Progress(stream=piped, threshold_s=0.05).step("build"):
        time.sleep(0.6)
    assert "…" not in piped.getvalue()  # no running line in a log file
