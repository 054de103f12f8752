"""Public API misuse is one clear TypeError naming the function and the argument (issue 23 item 19),
and the device file's cross-key errors name the file and the right key (item 18)."""

from __future__ import annotations

import pytest

import emfield
from emfield import Coil, Device, Mechanics, load_device, paper_prototype, parse_device
from emfield.errors import ArgumentTypeError, DeviceError, InputError, check_type

PROTOTYPE_TEXT = (emfield.device.resources.files("emfield") / "data" / "paper_prototype.toml").read_text("utf-8")


def _device_file(tmp_path, key, value):
    import re

    text, n = re.subn(rf"^{key} = [^#\n]*", f"{key} = {value} ", PROTOTYPE_TEXT, flags=re.M)
    assert n == 1
    p = tmp_path / "dev.toml"
    p.write_text(text, encoding="utf-8")
    return p


def test_argument_type_error_is_both_a_type_error_and_an_input_error():
    with pytest.raises(ArgumentTypeError) as err:
        check_type("f", "x", "a", (int, float), "a number")
    assert isinstance(err.value, TypeError) and isinstance(err.value, InputError)
    assert str(err.value) == "f: x expected a number, got str 'a'"
    with pytest.raises(TypeError, match="got bool True"):
        check_type("f", "x", True, int, "an integer")    # bool is no number here
    assert check_type("f", "x", 3, int, "an integer") == 3


@pytest.mark.parametrize("call, pattern", [
    (lambda: parse_device("x"), r"^parse_device: data expected a mapping of sections .* got str 'x'"),
    (lambda: parse_device({}, source=3), r"^parse_device: source expected a str"),
    (lambda: emfield.get_table(str), r"^get_table: device expected an emfield\.Device"),
    (lambda: emfield.build_table(None), r"^build_table: device expected an emfield\.Device .* got NoneType None"),
    (lambda: emfield.compute_coupling("dev.toml", [0.0]), r"^coupling_nodes: device expected an emfield\.Device"),
    (lambda: emfield.coil_resistance_ohm("coil"), r"^coil_resistance_ohm: coil expected an emfield\.Coil"),
    (lambda: emfield.wire_length_m(None), r"^wire_length_m: coil expected an emfield\.Coil"),
    (lambda: emfield.effective_resistance_ohm(paper_prototype()), r"^effective_resistance_ohm: coil expected an "
                                                                   r"emfield\.Coil \(device\.coil\), got Device"),
    (lambda: Device(magnet="x"), r"^Device\(\.\.\.\): magnet expected an emfield\.Magnet or None, got str 'x'"),
    (lambda: Device(coil=paper_prototype().magnet), r"^Device\(\.\.\.\): coil expected an emfield\.Coil or None, "
                                                    r"got Magnet"),
    (lambda: Device(source=None), r"^Device\(\.\.\.\): source expected a str"),
])
def test_api_misuse_is_a_type_error_naming_the_argument(call, pattern):
    with pytest.raises(TypeError, match=pattern):
        call()


def test_good_arguments_still_work():
    d = paper_prototype()
    assert emfield.coil_resistance_ohm(d.coil) > 0 and Device(d.magnet, d.coil, d.mechanics).coil == d.coil
    assert parse_device(d.to_dict()).mechanics == d.mechanics


@pytest.mark.parametrize("key, value, unit", [("mass_kg", "1e-30", "kg"), ("stiffness_N_per_m", "1e-20", "N/m")])
def test_implausible_natural_frequency_names_the_file_and_the_key_that_is_off(tmp_path, key, value, unit):
    p = _device_file(tmp_path, key, value)
    with pytest.raises(DeviceError) as err:
        load_device(p)
    text = str(err.value)
    assert text.startswith(f"{p}: [mechanics] {key}: got {float(value):g} {unit}, outside the typical")
    assert "Mechanics(...)" not in text and "natural frequency" in text


def test_both_keys_named_when_neither_is_off_alone(tmp_path):
    # 1e-12 kg with 1e6 N/m: each inside its typical range, together 1.6e8 Hz
    text = PROTOTYPE_TEXT.replace("mass_kg = 6.78e-6", "mass_kg = 1e-12").replace(
        "stiffness_N_per_m = 19.1", "stiffness_N_per_m = 1e6")
    p = tmp_path / "dev.toml"
    p.write_text(text, encoding="utf-8")
    with pytest.raises(DeviceError, match=r"dev\.toml: \[mechanics\] mass_kg, stiffness_N_per_m: mass_kg = 1e-12 and "
                                          r"stiffness_N_per_m = 1e\+06 give the natural frequency .* 1\.59e\+08 Hz"):
        load_device(p)


def test_direct_construction_is_named_as_such():
    with pytest.raises(DeviceError, match=r"^Mechanics\(\.\.\.\): \[mechanics\] mass_kg: got 1e-30 kg"):
        Mechanics(mass_kg=1e-30, stiffness_N_per_m=19.1, damping_N_s_per_m=1e-3)
    assert Coil(inner_radius_m=1e-3, wire_radius_m=60e-6, turns=8, layers=1).turns == 8


def test_device_file_reading_is_bounded(tmp_path, monkeypatch):
    import os

    if os.path.exists("/dev/zero"):
        with pytest.raises(DeviceError, match=r"^/dev/zero: is not a regular file .* expected a device file"):
            load_device("/dev/zero")
    p = tmp_path / "dev.toml"
    p.write_text(PROTOTYPE_TEXT, encoding="utf-8")
    monkeypatch.setattr(emfield.device, "MAX_TOML_FILE_BYTES", p.stat().st_size - 1)
    with pytest.raises(DeviceError, match=r"dev\.toml: \d+ bytes; a device file has at most"):
        load_device(p)
    monkeypatch.setattr(emfield.device, "MAX_TOML_FILE_BYTES", p.stat().st_size)
    assert load_device(p).mechanics == paper_prototype().mechanics
