"""emfield.table: KemTable, build_table, table_spec."""

from __future__ import annotations

import json

import numpy as np
import pytest

from emfield import Coil, Device, InputError, Magnet, build_table, get_table, paper_prototype, table_spec
from emfield.coupling import compute_coupling
from emfield.errors import TableWarning
from emfield.table import SCHEMA_VERSION


@pytest.fixture(scope="module")
def table():
    return build_table(paper_prototype(), "per_turn", 3, (-3e-3, 3e-3), 601)


def test_grid_and_metadata(table):
    assert table.points == 601 and table.z0_m == -3e-3
    assert table.dz_m == pytest.approx(1e-5, rel=1e-14)
    np.testing.assert_allclose(np.diff(table.z_m), table.dz_m, rtol=1e-9)
    meta = table.meta
    assert meta["schema_version"] == SCHEMA_VERSION and meta["method"] == "per_turn" and meta["quadrature"] == 3
    assert json.loads(meta["geometry_json"])["coil"]["turns"] == 8
    assert meta["magpylib_version"].startswith("6.")
    assert meta["created_utc"].endswith("+00:00")
    assert meta["field_points"] == 601 * 8 * 18
    assert table.status == "ok" and table.path is None


def test_interpolation_between_nodes_matches_direct_computation(table):
    dev = paper_prototype()
    s = np.linspace(-2.9e-3, 2.9e-3, 301) + 3.3e-6
    direct = compute_coupling(dev, s, "per_turn", 3)
    scale = np.abs(direct.kem_N_per_A).max()
    # Hermite error ~ k''''' dz^4/384: at dz = 10 um well below 1e-6 of the peak.
    assert np.max(np.abs(table.kem_at(s) - direct.kem_N_per_A)) < 1e-6 * scale
    assert np.max(np.abs(table.slope_at(s) - direct.dkem_ds_N_per_A_m)) < 1e-4 * np.abs(direct.dkem_ds_N_per_A_m).max()
    assert isinstance(table.kem_at(0.55e-3), float)


def test_summary_and_peak(table):
    rest = paper_prototype().mechanics.rest_offset_m
    summ = table.summary(rest)
    # Two symmetric peaks (k_em is odd): peak_s_m is the lowest-s one whatever the rest offset,
    # so that build, show and KemTable.peak() give one answer; peak(near_m) picks the rest side.
    assert summ["peak_s_m"] == table.peak()[0] == table.meta["peak_s_m"] < 0
    assert summ["peak_s_all_m"] == pytest.approx([summ["peak_s_m"], -summ["peak_s_m"]], abs=1e-15)
    assert summ["peak_kem_all_N_per_A"][0] == pytest.approx(-summ["peak_kem_all_N_per_A"][1], rel=1e-9)
    s_near, k_near = table.peak(near_m=rest)
    assert abs(s_near - rest) < 0.05e-3 and k_near == summ["peak_kem_all_N_per_A"][1]
    assert summ["warnings"] == []
    assert summ["peak_abs_kem_N_per_A"] == pytest.approx(np.abs(table.kem_N_per_A).max())
    assert abs(summ["kem_at_rest_N_per_A"]) > 0.99 * summ["peak_abs_kem_N_per_A"]
    assert 0.10 < table.meta["sliding_vs_per_turn_at_peak"] < 0.20


def test_sliding_average_table():
    t_in = build_table(paper_prototype(), "sliding_average", 3, (-3e-3, 3e-3), 101, "inner")
    t_mean = build_table(paper_prototype(), "sliding_average", 3, (-3e-3, 3e-3), 101, "mean")
    # R = mean turn radius (1.06 mm) vs inner radius (1.00 mm): k scales with R.
    np.testing.assert_allclose(t_mean.kem_N_per_A, 1.06 * t_in.kem_N_per_A, rtol=1e-12,
                               atol=1e-12 * np.abs(t_in.kem_N_per_A).max())


def test_identity_depends_on_content_only():
    dev = paper_prototype()
    base = table_spec(dev)
    assert base.identity == table_spec(Device(magnet=dev.magnet, coil=Coil(1.0e-3, 60e-6, 8, 1, resistance_ohm=9.0))).identity
    others = {
        table_spec(dev, quadrature=2).identity,
        table_spec(dev, method="sliding_average").identity,
        table_spec(dev, method="sliding_average", sliding_radius="mean").identity,
        table_spec(dev, points=2000).identity,
        table_spec(dev, z_range_m=(-3e-3, 3.1e-3)).identity,
        table_spec(Device(magnet=dev.magnet, coil=Coil(1.0e-3, 60e-6, 8, 2))).identity,
    }
    assert base.identity not in others and len(others) == 6
    # The radius choice is irrelevant for per_turn and must not split its cache.
    assert table_spec(dev, sliding_radius="mean").identity == base.identity


@pytest.mark.parametrize(
    "kwargs,pattern",
    [
        ({"method": "fem"}, "method"),
        ({"quadrature": 0}, "quadrature"),
        ({"quadrature": 2.5}, "quadrature"),
        ({"points": 2}, "points"),
        ({"points": 3}, "points"),
        ({"z_range_m": (1e-3, -1e-3)}, "ZMIN < ZMAX"),
        ({"z_range_m": (-3.0, 3.0)}, "millimetres"),
        ({"z_range_m": (0.0,)}, "two numbers"),
        ({"sliding_radius": "outer"}, "sliding radius"),
    ],
)
def test_bad_build_arguments(kwargs, pattern):
    with pytest.raises(InputError, match=pattern):
        table_spec(paper_prototype(), **kwargs)


@pytest.mark.parametrize("bad", [float("nan"), [0.0, float("inf")], "x"])
def test_kem_at_rejects_non_finite_offsets(table, bad):
    """Never NaN out: a NaN/inf/non-numeric offset is an InputError naming s_m."""
    with pytest.raises(InputError, match="s_m"):
        table.kem_at(bad)
    with pytest.raises(InputError, match="s_m"):
        table.slope_at(bad)


# --- range, grid and plausibility --------------------------------------------------------------

def _tall_device() -> Device:
    """A 3 x 4 mm magnet in a 60-turn coil: its k_em peaks beyond the former fixed +-3 mm range."""
    return Device(magnet=Magnet(3e-3, 4e-3, 1.4), coil=Coil(1.75e-3, 60e-6, 60, 1))


@pytest.mark.parametrize("make", [paper_prototype, _tall_device])
def test_default_range_contains_the_peak_and_the_fringe(make):
    dev = make()
    spec = table_spec(dev)
    half = dev.magnet.height_m + dev.coil.height_m + 2.0 * dev.coil.outer_radius_m
    assert spec.z_max_m == -spec.z_min_m and half <= spec.z_max_m < half + 1e-5
    assert (spec.z_max_m - spec.z_min_m) / (spec.points - 1) <= 3e-6  # never coarser than the old default
    # Independent of the table: the direct filament sum on a coarse grid over twice the range.
    s = np.linspace(-2 * spec.z_max_m, 2 * spec.z_max_m, 801)
    k = np.abs(compute_coupling(dev, s, "per_turn", 1).kem_N_per_A)
    s_peak = abs(s[np.argmax(k)])
    assert s_peak < 0.5 * spec.z_max_m  # the peak is well inside, not at the edge
    edge = np.abs(s) >= spec.z_max_m
    assert k[edge].max() < 0.03 * k.max()  # the range ends where the curve has decayed


def test_prototype_numbers_unchanged_by_the_new_default_grid():
    dev = paper_prototype()
    rest = dev.mechanics.rest_offset_m
    tab = build_table(dev, "per_turn", 1)  # default range and step
    direct = compute_coupling(dev, [rest], "per_turn", 1).kem_N_per_A[0]
    assert tab.kem_at(rest) == pytest.approx(direct, rel=1e-9)
    assert tab.z0_m <= -3e-3 and tab.z_m[-1] >= 3e-3  # at least the old range


def test_peak_at_the_edge_and_rest_outside_warn(tmp_path):
    dev = paper_prototype()
    with pytest.warns(TableWarning) as rec:
        tab = get_table(dev, quadrature=1, z_range_m=(-0.2e-3, 0.2e-3), cache_dir=tmp_path)
    text = " | ".join(str(w.message) for w in rec)
    assert "largest at the edge" in text and "rest offset" in text and "outside the table" in text
    summ = tab.summary(dev.mechanics.rest_offset_m)
    assert "kem_at_rest_N_per_A" not in summ  # never the held edge value as "k_em at rest"
    assert tab.edge_peak()


def test_kem_at_outside_the_table_raises_unless_clamped(table):
    hi = float(table.z_m[-1])
    assert table.kem_at(hi) == pytest.approx(table.kem_N_per_A[-1], abs=1e-15)
    for s in (hi + 1e-4, [0.0, -3.2e-3]):
        with pytest.raises(InputError, match="outside the table range.*clamp=True"):
            table.kem_at(s)
        with pytest.raises(InputError, match="outside the table range"):
            table.slope_at(s)
    assert table.kem_at(hi + 1e-4, clamp=True) == table.kem_N_per_A[-1]
    assert table.kem_at(-1.0, clamp=True) == table.kem_N_per_A[0]
    assert table.slope_at(hi + 1e-4, clamp=True) == 0.0
    assert table.covers([0.0, hi]) and not table.covers(hi + 1e-4)


@pytest.mark.parametrize("points", [3, 11, 50])
def test_too_coarse_grids_are_refused(points):
    with pytest.raises(InputError, match="points"):
        table_spec(paper_prototype(), points=points)


def test_coarsest_accepted_grid_is_a_quarter_gap():
    spec = table_spec(paper_prototype(), z_range_m=(-3e-3, 3e-3), points=97)  # 62.5 um = 250 um / 4
    assert spec.points == 97
    with pytest.raises(InputError, match="at least 97 points"):
        table_spec(paper_prototype(), z_range_m=(-3e-3, 3e-3), points=96)


def test_absurd_sizes_are_refused_before_any_work_with_an_estimate():
    magnet = paper_prototype().magnet
    big = Device(magnet=magnet, coil=Coil(1e-3, 5e-6, 100_000, 100))  # 1.8e6 nodes x ~9700 offsets
    with pytest.raises(InputError, match=r"would take long: .* about [0-9.]+ (h|days).*--allow-long"):
        table_spec(big)
    assert table_spec(big, allow_long=True).points > 0
    huge = Device(magnet=magnet, coil=Coil(1e-3, 5e-6, 1_000_000, 1000))
    with pytest.raises(InputError, match=r"table too large: 18000000 field points per offset .* GiB"):
        table_spec(huge, allow_long=True)


def test_magnet_much_taller_than_the_coil_is_covered_and_flagged(tmp_path):
    """height_m = 0.05 (a mm slip): the range follows the magnet, and k_em ~ 0 at rest is flagged."""
    proto = paper_prototype()
    tall = Device(magnet=Magnet(proto.magnet.diameter_m, 0.05, 1.4), coil=proto.coil, mechanics=proto.mechanics)
    with pytest.warns(TableWarning, match="barely couples"):
        tab = get_table(tall, quadrature=1, cache_dir=tmp_path)
    s_pk = tab.peak()[0]
    assert abs(abs(s_pk) - 0.025) < 1e-3 and not tab.edge_peak()  # the faces at +-25 mm are inside
