"""`fwnav table build|show|list|clear` through fwnav.cli.main."""

from __future__ import annotations

import errno
import json
import os
from pathlib import Path

import pytest

from emfield.table import SCHEMA_VERSION
from fwnav.cli import main

SMALL = ["--points", "201", "--quadrature", "2"]


def test_build_prints_and_writes_json_and_plot(tmp_path, capsys):
    out_json = tmp_path / "t.json"
    png = tmp_path / "k.png"
    rc = main(["table", "build", "--cache-dir", str(tmp_path), *SMALL, "--json", str(out_json), "--plot", str(png)])
    assert rc == 0
    text = capsys.readouterr().out
    for needle in ("table:", "peak |k_em|", "k_em at rest", "R_b = 75 mΩ", "sliding average"):
        assert needle in text
    data = json.loads(out_json.read_text())
    for key in ("path", "peak_abs_kem_N_per_A", "peak_s_m", "kem_at_rest_N_per_A", "R_b_ohm",
                "sliding_vs_per_turn_at_rest", "sliding_vs_per_turn_at_peak"):
        assert key in data
    assert data["path"] in text and data["path"].startswith(str(tmp_path))
    assert data["R_b_ohm"] == 0.075
    assert png.stat().st_size > 1000


def test_build_with_device_file_and_options(tmp_path, capsys):
    dev = tmp_path / "d.toml"
    dev.write_text("[magnet]\ndiameter_m = 1.5e-3\nheight_m = 0.5e-3\npolarization_T = 1.4\n"
                   "[coil]\ninner_radius_m = 1.0e-3\nwire_radius_m = 40e-6\nturns = 8\nlayers = 2\n")
    rc = main(["table", "build", str(dev), "--cache-dir", str(tmp_path), "--method", "sliding_average",
               "--z-range", "-2e-3", "2e-3", *SMALL])
    assert rc == 0
    out = capsys.readouterr().out
    assert "sliding_average" in out and "k_em at rest" not in out  # no [mechanics]: no rest offset


def test_show_list_clear(tmp_path, capsys):
    assert main(["table", "build", "--cache-dir", str(tmp_path), *SMALL]) == 0
    path = next(tmp_path.glob("kem_*.h5"))
    capsys.readouterr()
    assert main(["table", "show", str(path)]) == 0
    out = capsys.readouterr().out
    assert f"schema_version: {SCHEMA_VERSION}" in out and "geometry_json" in out
    assert main(["table", "list", "--cache-dir", str(tmp_path)]) == 0
    assert path.name in capsys.readouterr().out
    assert main(["table", "clear", "--cache-dir", str(tmp_path)]) == 0
    assert "removed 1 table file" in capsys.readouterr().out
    assert not list(tmp_path.glob("kem_*.h5"))


@pytest.mark.parametrize(
    "argv,needle",
    [
        (["table", "build", "missing.toml"], "no such device file"),
        (["table", "build", "--quadrature", "0"], "quadrature"),
        (["table", "build", "--z-range", "1e-3", "-1e-3"], "ZMIN < ZMAX"),
        (["table", "build", "--points", "3"], "points"),
        (["table", "build", "--points", "40"], "use at least"),
        (["table", "show", "nothing.h5"], "no such table file"),
    ],
)
def test_bad_input_exit_2(tmp_path, capsys, argv, needle):
    rc = main([*argv, "--cache-dir", str(tmp_path)] if argv[1] == "build" else argv)
    assert rc == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err


def test_show_rejects_foreign_file(tmp_path, capsys):
    bad = tmp_path / "x.h5"
    bad.write_bytes(b"garbage")
    assert main(["table", "show", str(bad)]) == 2
    assert "not a valid fwnav k_em table" in capsys.readouterr().err


def _peak_line(text: str) -> str:
    return next(line for line in text.splitlines() if line.startswith("peak |k_em|"))


def test_build_and_show_give_one_peak_answer(tmp_path, capsys):
    """The same peak (both symmetric locations, with the sign of k_em at each) from build, show and the API."""
    assert main(["table", "build", "--cache-dir", str(tmp_path), *SMALL, "--json", str(tmp_path / "b.json")]) == 0
    built = capsys.readouterr().out
    path = next(tmp_path.glob("kem_*.h5"))
    assert main(["table", "show", str(path), "--json", str(tmp_path / "s.json")]) == 0
    shown = capsys.readouterr().out
    assert _peak_line(built) == _peak_line(shown)
    b, s = (json.loads((tmp_path / n).read_text()) for n in ("b.json", "s.json"))
    from emfield import read_table_file

    s_pk, k_pk = read_table_file(path).peak()
    assert b["peak_s_m"] == s["peak_s_m"] == s_pk and b["peak_kem_N_per_A"] == s["peak_kem_N_per_A"] == k_pk
    lo, hi = b["peak_s_all_m"]
    assert f"s = {lo * 1e3:+.4g} mm" in _peak_line(built) and f"s = {hi * 1e3:+.4g} mm" in _peak_line(built)


def test_z_range_without_the_rest_offset_gives_no_k_em_at_rest(tmp_path, capsys):
    rc = main(["table", "build", "--cache-dir", str(tmp_path), "--quadrature", "1", "--z-range", "-2e-4", "2e-4"])
    assert rc == 0
    cap = capsys.readouterr()
    out, err = cap.out, cap.err
    assert "k_em at rest (s =" not in out and "mN/A, dk_em/ds" not in out
    # warnings go to stderr (issue 23 item 18), stdout keeps the report
    assert "warning:" not in out
    assert "warning: the rest offset s = 0.55 mm lies outside the table" in err
    assert err.count("warning: |k_em| is largest at the edge") == 1


def test_clear_on_a_read_only_cache_exits_2(tmp_path, capsys, monkeypatch):
    assert main(["table", "build", "--cache-dir", str(tmp_path), *SMALL]) == 0
    capsys.readouterr()

    def refuse(self, missing_ok=False):
        raise PermissionError(errno.EROFS, os.strerror(errno.EROFS), str(self))

    monkeypatch.setattr(Path, "unlink", refuse)
    assert main(["table", "clear", "--cache-dir", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "cannot remove" in err and "Read-only file system" in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1


def test_absurd_coil_is_refused_with_an_estimate(tmp_path, capsys):
    dev = tmp_path / "big.toml"
    dev.write_text("[magnet]\ndiameter_m = 1.5e-3\nheight_m = 0.5e-3\npolarization_T = 1.4\n"
                   "[coil]\ninner_radius_m = 1.0e-3\nwire_radius_m = 5e-6\nturns = 100000\nlayers = 100\n")
    assert main(["table", "build", str(dev), "--cache-dir", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "would take long" in err and "--allow-long" in err and "field evaluations" in err
    assert not list(tmp_path.glob("kem_*"))
