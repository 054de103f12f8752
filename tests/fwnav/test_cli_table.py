"""`fwnav table build|show|list|clear` through fwnav.cli.main."""

from __future__ import annotations

import json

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
    for needle in ("table:", "peak |k_em|", "k_em at rest", "R_b = 75 mOhm", "sliding average"):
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
