"""emfield.device: TOML parsing, validation and the built-in paper prototype."""

from __future__ import annotations

import math

import pytest

from emfield import Coil, Device, DeviceError, InputError, Magnet, Mechanics, load_device, paper_prototype

GOOD = """\
[magnet]
diameter_m = 1.5e-3
height_m = 0.5e-3
polarization_T = 1.4

[coil]
inner_radius_m = 1.0e-3
wire_radius_m = 60e-6
turns = 8
layers = 1
resistance_ohm = 0.075

[mechanics]
mass_kg = 6.78e-6
stiffness_N_per_m = 19.1
damping_N_s_per_m = 0.00085
cubic_stiffness_N_per_m3 = 0.0
rest_offset_m = 0.55e-3
"""


def _write(tmp_path, text, name="dev.toml"):
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def _replace(line_from, line_to):
    assert line_from in GOOD
    return GOOD.replace(line_from, line_to)


def test_paper_prototype_values():
    d = paper_prototype()
    assert d.magnet == Magnet(1.5e-3, 0.5e-3, 1.4)
    assert d.coil.inner_radius_m == 1.0e-3 and d.coil.wire_radius_m == 60e-6
    assert (d.coil.turns, d.coil.layers, d.coil.resistance_ohm) == (8, 1, 0.075)
    assert d.coil.insulation_m == 0.0 and d.coil.resistivity_ohm_m == 1.68e-8 and d.coil.inductance_H is None
    m = d.mechanics
    assert (m.mass_kg, m.stiffness_N_per_m, m.damping_N_s_per_m) == (6.78e-6, 19.1, 0.00085)
    assert m.cubic_stiffness_N_per_m3 == 0.0 and m.rest_offset_m == 0.55e-3
    assert load_device(None) == d


def test_good_file_roundtrip(tmp_path):
    d = load_device(_write(tmp_path, GOOD))
    assert d.magnet == paper_prototype().magnet
    assert d.coil == paper_prototype().coil
    assert d.source.endswith("dev.toml")


def test_optional_keys_and_sections(tmp_path):
    text = "[magnet]\ndiameter_m = 1e-3\nheight_m = 1e-3\npolarization_T = 1.2\n"
    d = load_device(_write(tmp_path, text))
    assert d.coil is None and d.mechanics is None
    d.require("magnet")
    with pytest.raises(DeviceError, match=r"needs section\(s\) \[coil\], \[mechanics\]") as ei:
        d.require("magnet", "coil", "mechanics")
    assert "dev.toml" in str(ei.value)
    extra = GOOD.replace("layers = 1\n", "layers = 1\ninsulation_m = 2e-6\nresistivity_ohm_m = 1.7e-8\n"
                         "inductance_H = 3e-8\n")
    c = load_device(_write(tmp_path, extra)).coil
    assert (c.insulation_m, c.resistivity_ohm_m, c.inductance_H) == (2e-6, 1.7e-8, 3e-8)
    no_r = GOOD.replace("resistance_ohm = 0.075\n", "")
    assert load_device(_write(tmp_path, no_r)).coil.resistance_ohm is None


def test_missing_file(tmp_path):
    with pytest.raises(DeviceError, match="no such device file"):
        load_device(tmp_path / "nope.toml")
    with pytest.raises(DeviceError, match="directory"):
        load_device(tmp_path)


def test_syntax_error_names_line(tmp_path):
    p = _write(tmp_path, GOOD.replace("height_m = 0.5e-3", "height_m = = 0.5e-3"))
    with pytest.raises(DeviceError, match=r"dev\.toml: TOML syntax error.*line 3"):
        load_device(p)


@pytest.mark.parametrize(
    "old,new,pattern",
    [
        ("diameter_m = 1.5e-3", "diameter_mm = 1.5e-3", r"\[magnet\] diameter_mm: unknown key \(did you mean 'diameter_m'\?\)"),
        ("turns = 8", "turn = 8", r"\[coil\] turn: unknown key \(did you mean 'turns'\?\)"),
        ("[mechanics]", "[mechanic]", r"unknown section \[mechanic\] \(did you mean 'mechanics'\?\)"),
        ("polarization_T = 1.4", "polarization_T = \"1.4\"", r"\[magnet\] polarization_T: expected a polarization.*'1\.4' \(str\)"),
        ("turns = 8", "turns = 8.0", r"\[coil\] turns: expected an integer >= 1, got 8\.0 \(float\)"),
        ("layers = 1", "layers = true", r"\[coil\] layers: expected an integer >= 1, got True \(bool\)"),
        ("mass_kg = 6.78e-6", "mass_kg = [1]", r"\[mechanics\] mass_kg: expected a mass in kilograms, > 0"),
        # A mass slip gets the lengths' kind of hint (the issue's user wrote 110 for 110 mg).
        ("mass_kg = 6.78e-6", "mass_kg = 110",
         r"\[mechanics\] mass_kg: expected a mass in kilograms, > 0 and <= 1 kg, got 110 kg: this looks like "
         r"milligrams written as kilograms \(did you mean 110e-6, 110 mg\?\)"),
        ("mass_kg = 6.78e-6", "mass_kg = 6.78", r"mass_kg: .*milligrams written as kilograms \(did you mean 6\.78e-6"),
        ("mass_kg = 6.78e-6", "mass_kg = 0", r"\[mechanics\] mass_kg: expected a mass in kilograms, > 0 .*got 0$"),
        ("height_m = 0.5e-3", "height_m = 0.0", r"\[magnet\] height_m: expected a length in metres, > 0"),
        ("wire_radius_m = 60e-6", "wire_radius_m = -60e-6", r"\[coil\] wire_radius_m: expected a length.*got -6e-05"),
        ("stiffness_N_per_m = 19.1", "stiffness_N_per_m = nan", r"\[mechanics\] stiffness_N_per_m: .*non-finite nan"),
        ("damping_N_s_per_m = 0.00085", "damping_N_s_per_m = inf", r"damping_N_s_per_m: .*non-finite inf"),
        ("damping_N_s_per_m = 0.00085", "damping_N_s_per_m = 0", r"damping_N_s_per_m: expected a finite number > 0, got 0"),
        ("turns = 8", "turns = 0", r"\[coil\] turns: expected an integer >= 1, got 0"),
        ("resistance_ohm = 0.075", "resistance_ohm = -1.0", r"resistance_ohm: expected a finite number > 0"),
        ("polarization_T = 1.4", "polarization_T = 14000", r"polarization_T: expected a polarization in tesla"),
        ("diameter_m = 1.5e-3", "diameter_m = 1.5", r"\[magnet\] diameter_m: .*millimetres written as metres"),
        ("inner_radius_m = 1.0e-3", "inner_radius_m = 1.0", r"\[coil\] inner_radius_m: .*millimetres written as metres"),
        ("rest_offset_m = 0.55e-3", "rest_offset_m = 0.55", r"rest_offset_m: .*millimetres written as metres"),
        ("inner_radius_m = 1.0e-3", "inner_radius_m = 0.75e-3", r"\[coil\] inner_radius_m: expected larger than the magnet radius 0\.00075"),
        ("inner_radius_m = 1.0e-3", "inner_radius_m = 0.5e-3", r"\[coil\] inner_radius_m: expected larger than the magnet radius"),
        ("layers = 1", "layers = 3", r"\[coil\] layers: expected a divisor of turns = 8"),
        ("height_m = 0.5e-3\n", "", r"\[magnet\] height_m: missing required key"),
        # Cross-checks: a wire bigger than the bore, a winding metres tall; wire sizes are µm.
        ("wire_radius_m = 60e-6", "wire_radius_m = 0.04",
         r"\[coil\] wire_radius_m: expected a wire radius smaller than the bore .*did you mean 0\.04e-3, 40 µm\?"),
        ("wire_radius_m = 60e-6", "wire_radius_m = 0.06", r"\[coil\] wire_radius_m: .*smaller than the bore"),
        ("wire_radius_m = 60e-6", "wire_radius_m = 40",
         r"\[coil\] wire_radius_m: .*micrometres written as metres \(did you mean 40e-6, 40 µm\?\)"),
        ("turns = 8", "turns = 100000000000000000000", r"\[coil\] turns: the winding's height .* exceeds 0\.1 m"),
        ("turns = 8", "turns = 1000000", r"\[coil\] turns: the winding's height .*= 120 m exceeds"),
    ],
)
def test_bad_input_one_clear_message(tmp_path, old, new, pattern):
    p = _write(tmp_path, _replace(old, new))
    with pytest.raises(DeviceError, match=pattern) as ei:
        load_device(p)
    msg = str(ei.value)
    assert msg.startswith(str(p)), msg
    assert "\n" not in msg
    assert isinstance(ei.value, InputError)


def test_section_not_a_table(tmp_path):
    with pytest.raises(DeviceError, match=r"\[magnet\] must be a table"):
        load_device(_write(tmp_path, "magnet = 3\n"))


def test_direct_construction_is_validated():
    with pytest.raises(DeviceError, match=r"Magnet\(\.\.\.\): \[magnet\] diameter_m"):
        Magnet(diameter_m=-1e-3, height_m=1e-3, polarization_T=1.0)
    with pytest.raises(DeviceError, match="divisor"):
        Coil(inner_radius_m=1e-3, wire_radius_m=1e-4, turns=5, layers=2)
    with pytest.raises(DeviceError, match="mass_kg"):
        Mechanics(mass_kg=math.inf, stiffness_N_per_m=1.0, damping_N_s_per_m=1.0)
    with pytest.raises(DeviceError, match="larger than the magnet radius"):
        Device(magnet=Magnet(3e-3, 1e-3, 1.0), coil=Coil(1e-3, 1e-4, 4, 1))
    with pytest.raises(DeviceError, match="needs section"):
        Device().require("coil")


def test_geometry_json_is_canonical_and_field_only():
    a = paper_prototype()
    b = Device(magnet=a.magnet, coil=Coil(1.0e-3, 60e-6, 8, 1, resistance_ohm=1.0), mechanics=None)
    assert a.geometry_json() == b.geometry_json()  # resistance and mechanics do not change the field
    c = Device(magnet=a.magnet, coil=Coil(1.0e-3, 60e-6, 8, 2))
    assert c.geometry_json() != a.geometry_json()


def test_utf8_bom_is_accepted(tmp_path):
    p = tmp_path / "bom.toml"
    p.write_bytes(b"\xef\xbb\xbf" + GOOD.encode("utf-8"))
    d = load_device(p)
    ref = load_device(_write(tmp_path, GOOD, "plain.toml"))
    assert (d.magnet, d.coil, d.mechanics) == (ref.magnet, ref.coil, ref.mechanics)


@pytest.mark.parametrize("key,value", [("mass_kg", "1e-300"), ("stiffness_N_per_m", "1e300"),
                                       ("stiffness_N_per_m", "1e-300")])
def test_extreme_mechanics_is_one_clear_error_not_an_overflow(tmp_path, key, value):
    line = next(x for x in GOOD.splitlines() if x.startswith(key))
    # the key that is off is the one blamed (the stiffness cases used to blame mass_kg)
    with pytest.raises(DeviceError, match=rf"dev.toml: \[mechanics\] {key}: .*natural frequency .* outside 0\.001 \.\. 1e\+08 Hz"):
        load_device(_write(tmp_path, _replace(line, f"{key} = {value}")))


def test_huge_mass_is_the_mass_bound_without_a_meaningless_hint(tmp_path):
    with pytest.raises(DeviceError, match=r"\[mechanics\] mass_kg: expected a mass in kilograms, > 0 and <= 1 kg, "
                                          r"got 1e\+300 kg$"):
        load_device(_write(tmp_path, _replace("mass_kg = 6.78e-6", "mass_kg = 1e300")))


def test_mass_bound_also_guards_direct_construction():
    with pytest.raises(DeviceError, match=r"Mechanics\(\.\.\.\): \[mechanics\] mass_kg: .*did you mean 110e-6, 110 mg"):
        Mechanics(mass_kg=110.0, stiffness_N_per_m=400.0, damping_N_s_per_m=1e-3)


def test_prototype_natural_frequency_is_inside_the_plausible_band():
    m = paper_prototype().mechanics
    assert 1e-3 < math.sqrt(m.stiffness_N_per_m / m.mass_kg) / (2 * math.pi) < 1e8


def test_public_value_check_names_the_key_and_the_unit_slip():
    """emfield.device.check_value / VALUE_KINDS / did_you_mean: the one value check of device and SPACE files."""
    from emfield.device import VALUE_KINDS, check_value, did_you_mean
    from emfield.errors import DeviceError

    assert check_value("f.toml", "coil", "turns", "count", 8) == 8
    assert check_value("f.toml", "magnet", "height_m", "length", 1.5e-3) == 1.5e-3
    with pytest.raises(DeviceError, match=r"^f\.toml: \[magnet\] height_m: expected a length in metres.*"
                                          r"got 1\.5 m: this looks like millimetres written as metres"):
        check_value("f.toml", "magnet", "height_m", "length", 1.5)
    with pytest.raises(DeviceError, match=r"\[coil\] turns: expected an integer >= 1, got 2\.5 \(float\)"):
        check_value("f.toml", "coil", "turns", "count", 2.5)
    assert set(VALUE_KINDS) >= {"length", "length0", "offset", "mass", "positive", "finite", "count", "tesla"}
    assert did_you_mean("turn", ["turns", "layers"]) == " (did you mean 'turns'?)"
    assert did_you_mean("zzz", ["turns", "layers"]) == ""
