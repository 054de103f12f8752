"""fwnav.design.space: SPACE files, with errors naming the key."""

from __future__ import annotations

import re

import pytest

from fwnav.design.space import SpaceError, default_space, load_space, parse_space


def test_default_space_is_about_20000_designs_around_the_prototype():
    sp = default_space()
    assert 15_000 <= sp.size <= 25_000
    assert sp.levels["polarization_T"] == (1.4,)
    assert 60e-6 in sp.levels["wire_radius_m"] and 8 in sp.levels["turns_per_layer"]
    assert set(sp.levels["material"]) == {"copper", "aluminium", "silver"}


def test_ranges_lists_and_ids_round_trip():
    sp = parse_space({"space": {"wire_radius_m": {"min": 20e-6, "max": 60e-6, "n": 5},
                                "layers": {"min": 1, "max": 3, "n": 3}, "material": ["copper", "silver"]}})
    assert sp.levels["wire_radius_m"] == pytest.approx((20e-6, 30e-6, 40e-6, 50e-6, 60e-6))
    assert sp.levels["layers"] == (1, 2, 3)
    assert sp.size == 30
    import numpy as np

    ids = np.arange(sp.size)
    assert np.array_equal(sp.encode(sp.decode(ids)), ids)


@pytest.mark.parametrize("data,needle", [
    ({"space": {"wire_radus_m": [1e-5]}}, "[space] wire_radus_m: unknown key (did you mean 'wire_radius_m'?)"),
    ({"space": {"wire_radius_m": [60e-6, 60]}}, "[space] wire_radius_m[1]: expected a length in metres"),
    ({"space": {"wire_radius_m": {"min": 1e-5, "max": 2e-5}}}, "[space] wire_radius_m: expected {min"),
    ({"space": {"turns_per_layer": [4, 4.5]}}, "[space] turns_per_layer[1]: expected an integer >= 1"),
    ({"space": {"material": ["copper", "gold"]}}, "[space] material[1]: unknown material 'gold'"),
    ({"fixed": {"coil_gap_m": 3e-4, "coil_inner_radius_m": 1e-3}}, "coil_gap_m: give either"),
    ({"target": {"amplitude_m": -1e-4}}, "[target] amplitude_m: expected a length in metres"),
    ({"constraints": {"kem_stroke_fraction_min": 1.5}}, "[constraints] kem_stroke_fraction_min: expected a fraction"),
    ({"search": {"method": "random"}}, "[search] method: expected one of grid, nsga2"),
    ({"fixed": {"rest_offset_m": "top"}}, "[fixed] rest_offset_m: expected a finite offset in metres or \"peak\""),
    ({"materials": {"gold": {"resistivity_ohm_m": 2.2e-8}}}, "[materials.gold] density_kg_per_m3: missing"),
    ({"spaec": {}}, "unknown section [spaec] (did you mean 'space'?)"),
])
def test_bad_space_names_the_key(data, needle):
    with pytest.raises(SpaceError) as exc:
        parse_space(data, "my_space.toml")
    assert str(exc.value).startswith("my_space.toml: ")
    assert needle in str(exc.value)


def test_bad_file_names_the_file_and_line(tmp_path):
    p = tmp_path / "space.toml"
    p.write_text("[space]\nwire_radius_m = [1e-5, x]\nlayers = [1]\n", encoding="utf-8")
    with pytest.raises(SpaceError, match=r"space.toml: TOML syntax error.*line"):
        load_space(p)
    with pytest.raises(SpaceError, match="no such SPACE file"):
        load_space(tmp_path / "missing.toml")


def test_extra_material_is_usable():
    sp = parse_space({"materials": {"gold": {"resistivity_ohm_m": 2.44e-8, "density_kg_per_m3": 19300.0}},
                      "space": {"material": ["copper", "gold"]}})
    assert sp.materials["gold"].density_kg_per_m3 == 19300.0


def test_a_huge_range_is_counted_not_allocated(monkeypatch):
    """n = 1e9 is refused from the count alone: linspace is never asked for it."""
    import fwnav.design.space as space_mod

    real = space_mod.np.linspace

    def bounded(lo, hi, n, *a, **k):
        assert n <= space_mod.MAX_LEVELS, f"linspace asked for {n} values"
        return real(lo, hi, n, *a, **k)

    monkeypatch.setattr(space_mod.np, "linspace", bounded)
    with pytest.raises(SpaceError, match=r"polarization_T\.n: 1e\+09 values exceed the limit"):
        parse_space({"space": {"polarization_T": {"min": 1.0, "max": 1.45, "n": 10 ** 9}}}, "big.toml")
    with pytest.raises(SpaceError, match=r"1e\+15 designs exceed the limit"):
        parse_space({"space": {k: {"min": 1e-4, "max": 2e-4, "n": 100_000} for k in
                               ("magnet_height_m", "magnet_diameter_m", "wire_radius_m")}}, "wide.toml")


@pytest.mark.parametrize("data, shown", [([], "list []"), ("space.toml", "str 'space.toml'"), (None, "NoneType None")])
def test_parse_space_of_a_non_mapping_is_a_type_error(data, shown):
    with pytest.raises(TypeError, match=rf"^parse_space: data expected a mapping of sections .* got {re.escape(shown)}"):
        parse_space(data)


def test_a_space_file_that_is_not_a_regular_file_is_refused(tmp_path):
    import os

    if not hasattr(os, "mkfifo"):
        pytest.skip("no FIFOs on this system")
    os.mkfifo(tmp_path / "space.toml")          # no writer: reading it would block
    with pytest.raises(SpaceError, match=r"space\.toml: is not a regular file .* expected a SPACE file"):
        load_space(tmp_path / "space.toml")
