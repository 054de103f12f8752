"""Output folders never lose a user's file: fwnav replaces only what its manifest says it wrote,
refuses an input inside the folder and two outputs on one path, and maps output errors (closed or
full stdout) to one line with exit 2."""

from __future__ import annotations

import importlib
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from emfield.errors import InputError
from fwnav._outputs import MANIFEST_NAME, check_distinct, check_output_folder, claim_outputs, output_folder
from fwnav.cli import main

R = importlib.import_module("fwnav.reproduce.pipeline")  # the module whose _STEPS the run reads
from fwnav.reproduce import example_data_paths  # noqa: E402
EXAMPLE = example_data_paths()[0].parent
USER_BYTES = b"the user's own notes \x00\xff\n"


def _user_file(folder: Path, name: str = "important.txt") -> Path:
    folder.mkdir(exist_ok=True)
    p = folder / name
    p.write_bytes(USER_BYTES)
    return p


@pytest.fixture
def quick_steps(monkeypatch):
    """Only the Table 2 step (fast), on a device without data to diagnose."""
    monkeypatch.setattr(R, "_STEPS", tuple((k, fn) for k, fn in R._STEPS if k == "table2"))
    monkeypatch.setattr(R, "_read_measured", lambda ctx: None)


def test_build_replaces_only_its_own_files_and_removes_its_stale_ones(tmp_path):
    out = tmp_path / "d"
    user = _user_file(out)
    with output_folder("--out", out, "cmd") as stage:
        (stage / "a.txt").write_text("1")
        (stage / "sub").mkdir()
        (stage / "sub" / "b.txt").write_text("2")
    assert (out / "a.txt").read_text() == "1" and (out / "sub" / "b.txt").read_text() == "2"
    manifest = json.loads((out / MANIFEST_NAME).read_text())
    assert manifest["version"] == 1 and manifest["writers"] == {"cmd": ["a.txt", "sub/b.txt"]}
    with output_folder("--out", out, "cmd") as stage:   # the next run no longer writes sub/b.txt
        (stage / "a.txt").write_text("3")
    assert (out / "a.txt").read_text() == "3"
    assert not (out / "sub").exists()                   # its own stale file, and the folder it emptied
    assert user.read_bytes() == USER_BYTES
    assert sorted(p.name for p in out.iterdir()) == [MANIFEST_NAME, "a.txt", "important.txt"]


def test_a_users_file_on_a_name_the_build_writes_is_refused_and_nothing_moves(tmp_path):
    out = tmp_path / "d"
    user = _user_file(out, "index.html")
    with pytest.raises(InputError, match=r"index\.html exists there and was not written by fwnav"):
        with output_folder("--report", out, "diagnose") as stage:
            (stage / "a.png").write_text("figure")
            (stage / "index.html").write_text("page")
    assert user.read_bytes() == USER_BYTES
    assert sorted(p.name for p in out.iterdir()) == ["index.html"]   # no figure, no manifest, no staging


def test_another_commands_files_are_not_stale(tmp_path):
    out = tmp_path / "d"
    with output_folder("--out", out, "one") as stage:
        (stage / "x.txt").write_text("one")
    with output_folder("--out", out, "two") as stage:
        (stage / "y.txt").write_text("two")
    assert (out / "x.txt").read_text() == "one" and (out / "y.txt").read_text() == "two"


def test_a_failed_build_leaves_the_folder_as_it_was(tmp_path):
    new = tmp_path / "new"
    with pytest.raises(KeyboardInterrupt):
        with output_folder("--out", new, "cmd") as stage:
            (stage / "a.txt").write_text("1")
            raise KeyboardInterrupt
    assert not new.exists()                              # the folder it made, removed again
    old = tmp_path / "old"
    user = _user_file(old)
    with pytest.raises(RuntimeError):
        with output_folder("--out", old, "cmd") as stage:
            (stage / "a.txt").write_text("1")
            raise RuntimeError("boom")
    assert sorted(p.name for p in old.iterdir()) == ["important.txt"] and user.read_bytes() == USER_BYTES


@pytest.mark.parametrize("text", ["{not json", json.dumps({"format": "fwnav output manifest", "version": 99,
                                                           "writers": {}}),
                                  json.dumps({"format": "fwnav output manifest", "version": 1,
                                              "writers": {"x": ["../../etc/passwd"]}})])
def test_a_bad_manifest_is_refused_before_the_work(tmp_path, text):
    out = tmp_path / "d"
    out.mkdir()
    (out / MANIFEST_NAME).write_text(text)
    with pytest.raises(InputError, match=MANIFEST_NAME.replace(".", r"\.")):
        check_output_folder(out, "--out", names=("a.txt",))


def test_inputs_inside_and_duplicate_outputs_are_refused(tmp_path):
    d = tmp_path / "d"
    inp = _user_file(d, "data.csv")
    with pytest.raises(InputError, match="is inside this output folder"):
        check_output_folder(d, "--report", (inp,))
    with pytest.raises(InputError, match="is inside this output folder"):
        check_output_folder(tmp_path, "--report", (inp,))       # deeper inside counts too
    check_output_folder(tmp_path / "e", "--report", (inp,))       # beside it: fine
    with pytest.raises(InputError, match="two outputs on one path"):
        check_distinct(("--json", tmp_path / "x.json"), ("--report", Path(os.path.relpath(tmp_path / "x.json"))))
    check_distinct(("--json", tmp_path / "x.json"), ("--report", tmp_path / "r"), ("--plot", None))


def test_claimed_store_is_owned_and_user_files_block_the_claim(tmp_path):
    out = tmp_path / "d"
    claim_outputs("--out", out, "design", ("run.json", "chunks/"))
    (out / "chunks").mkdir()
    check_output_folder(out, "--out", names=("run.json", "chunks"))   # its own now
    other = tmp_path / "o"
    _user_file(other, "run.json")
    with pytest.raises(InputError, match="run.json exists there"):
        claim_outputs("--out", other, "design", ("run.json",))
    assert (other / "run.json").read_bytes() == USER_BYTES and not (other / MANIFEST_NAME).exists()


def test_diagnose_input_inside_report_folder_fails_before_reading(tmp_path, capsys, monkeypatch):
    d = tmp_path / "D"
    data = d / "data.csv"
    d.mkdir()
    data.write_bytes((EXAMPLE / "sweeps.csv").read_bytes())
    user = _user_file(d)
    before = {p.name: p.read_bytes() for p in d.iterdir()}
    measured = importlib.import_module("resonator.diagnosis.measured")
    monkeypatch.setattr(measured, "read_measured_set", lambda *a, **k: pytest.fail("read before the check"))
    assert main(["diagnose", str(data), "--report", str(d)]) == 2
    err = capsys.readouterr().err
    assert "is inside this output folder" in err and len(err.strip().splitlines()) == 1
    assert {p.name: p.read_bytes() for p in d.iterdir()} == before and user.read_bytes() == USER_BYTES


def test_diagnose_json_and_report_on_one_path(tmp_path, capsys, monkeypatch):
    measured = importlib.import_module("resonator.diagnosis.measured")
    monkeypatch.setattr(measured, "read_measured_set", lambda *a, **k: pytest.fail("read before the check"))
    x = str(tmp_path / "x.json")
    assert main(["diagnose", str(EXAMPLE / "sweeps.csv"), "--json", x, "--report", x]) == 2
    assert "two outputs on one path" in capsys.readouterr().err
    assert not Path(x).exists()


def test_diagnose_report_on_a_users_index_html_fails_before_reading(tmp_path, capsys, monkeypatch):
    d = tmp_path / "D"
    user = _user_file(d, "index.html")
    measured = importlib.import_module("resonator.diagnosis.measured")
    monkeypatch.setattr(measured, "read_measured_set", lambda *a, **k: pytest.fail("read before the check"))
    assert main(["diagnose", str(EXAMPLE / "sweeps.csv"), "--report", str(d)]) == 2
    assert "not written by fwnav" in capsys.readouterr().err
    assert user.read_bytes() == USER_BYTES


def test_reproduce_keeps_a_users_file_and_refuses_an_input_inside(tmp_path, capsys, quick_steps):
    out = tmp_path / "D"
    user = _user_file(out)
    assert main(["reproduce", "-q", "--out", str(out)]) == 0
    assert main(["reproduce", "-q", "--out", str(out)]) == 0   # its own files replaced, the user's kept
    assert user.read_bytes() == USER_BYTES
    assert {"report.html", "summary.json", "figures.json", MANIFEST_NAME} <= {p.name for p in out.iterdir()}
    data = out / "x.csv"
    data.write_bytes((EXAMPLE / "sweeps.csv").read_bytes())
    capsys.readouterr()
    assert main(["reproduce", "-q", "--data", str(data), "--out", str(out)]) == 2
    assert "is inside this output folder" in capsys.readouterr().err
    assert data.read_bytes() == (EXAMPLE / "sweeps.csv").read_bytes() and user.read_bytes() == USER_BYTES


def test_reproduce_out_dot_writes_beside_the_users_files(tmp_path, monkeypatch, quick_steps):
    """`--out .`: the folder cannot be renamed, and need not be: the files are moved into it."""
    user = _user_file(tmp_path)
    monkeypatch.chdir(tmp_path)
    assert main(["reproduce", "-q", "--out", "."]) == 0
    assert (tmp_path / "report.html").is_file() and user.read_bytes() == USER_BYTES


@pytest.mark.slow
def test_user_file_survives_a_real_diagnose_report_and_reproduce_out(tmp_path):
    """The issue's acceptance test: full runs, as a user starts them, into a folder with the user's file."""
    d = tmp_path / "D"
    user = _user_file(d)
    env = {**os.environ, "FWNAV_CACHE": str(tmp_path / "cache")}
    fwnav = [sys.executable, "-m", "fwnav.cli"]
    for argv in (["diagnose", str(EXAMPLE / "sweeps.csv"), "--report", str(d)], ["reproduce", "--out", str(d)]):
        run = subprocess.run([*fwnav, "-q", *argv], capture_output=True, text=True, env=env, timeout=900)
        assert run.returncode == 0, run.stderr
        assert user.read_bytes() == USER_BYTES
    names = {p.name for p in d.iterdir()}
    assert {"index.html", "report.html", "summary.json", "important.txt"} <= names
    writers = json.loads((d / MANIFEST_NAME).read_text())["writers"]
    assert set(writers) == {"diagnose", "reproduce"} and "important.txt" not in sum(writers.values(), [])


class _FullDisk:
    """A stdout on a full disk (what `> /dev/full` gives)."""

    def write(self, text):
        raise OSError(28, "No space left on device")

    def flush(self):
        pass

    def fileno(self):
        raise OSError(9, "no descriptor in this test")


@pytest.mark.parametrize("stdout", [None, _FullDisk()], ids=["closed", "full"])
def test_stdout_closed_or_full_is_one_line_exit_2(monkeypatch, capsys, tmp_path, stdout):
    monkeypatch.setattr(sys, "stdout", stdout)
    assert main(["table", "list", "--cache-dir", str(tmp_path)]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and "standard output" in lines[0], lines


@pytest.mark.slow
def test_reproduce_interrupted_keeps_the_previous_report(tmp_path):
    """Ctrl-C inside the report sections (a numba call among them) ends the run with the one line
    and exit 130, and the previous report in --out is left as it was (issue 23 item 16)."""
    import signal
    import time

    fwnav = str(Path(sys.executable).parent / "fwnav")
    out = tmp_path / "results"
    env = {**os.environ, "FWNAV_CACHE": str(tmp_path / "cache")}
    subprocess.run([fwnav, "-q", "reproduce", "--out", str(out)], check=True, capture_output=True, env=env)
    before = (out / "report.html").read_bytes()
    proc = subprocess.Popen([fwnav, "reproduce", "--out", str(out)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env)
    # into the sections: the progress line names the first one before the signal is sent
    deadline = time.monotonic() + 120.0
    seen = ""
    while "report sections" not in seen and time.monotonic() < deadline and proc.poll() is None:
        seen += os.read(proc.stderr.fileno(), 4096).decode(errors="replace")
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    err = seen + err
    assert proc.returncode == 130, err[-500:]
    assert err.strip().splitlines()[-1] == "fwnav: interrupted" and "Traceback" not in err
    assert (out / "report.html").read_bytes() == before
