"""emfield accepts a Magpylib model as the magnet (issue 20 item 14): a Cylinder, or a Collection of
coaxial cylinders stacked into one, gives the same Magnet and so the same k_em table as the numbers."""

from __future__ import annotations

import magpylib as magpy
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from emfield import Coil, Device, InputError, Magnet, build_table, magnet_from_magpylib
from emfield.field import magnet_field_xyz

# The user magnet: 3 x 2 mm NdFeB, in its 40-turn coil of 100 um (diameter) wire.
MAGNET = Magnet(diameter_m=3e-3, height_m=2e-3, polarization_T=1.4)
COIL = Coil(inner_radius_m=1.75e-3, wire_radius_m=50e-6, turns=40, layers=4)  # examples/devices/big_magnet.toml


def _table(magnet):
    return build_table(Device(magnet=magnet, coil=COIL), quadrature=1, z_range_m=(-1.5e-3, 1.5e-3), points=61)


def test_cylinder_is_the_same_magnet_and_the_same_table():
    cyl = magpy.magnet.Cylinder(dimension=(3e-3, 2e-3), polarization=(0, 0, 1.4), position=(0, 0, 0.7e-3))
    assert magnet_from_magpylib(cyl) == MAGNET
    dev = Device(magnet=cyl, coil=COIL)
    assert dev.magnet == MAGNET and dev.geometry_json() == Device(magnet=MAGNET, coil=COIL).geometry_json()
    a, b = _table(cyl), _table(MAGNET)
    assert np.array_equal(a.kem_N_per_A, b.kem_N_per_A) and np.array_equal(a.flux_Wb, b.flux_Wb)
    assert np.max(np.abs(a.kem_N_per_A)) > 0.01  # a real coupling, tens of mN/A


def test_stacked_collection_is_one_cylinder_with_the_collections_own_field():
    # Three slices in shuffled order; the centre slice is flipped (axis -z) with its local polarization
    # -z, so its global polarization is +z like the others.
    flipped = magpy.magnet.Cylinder(dimension=(3e-3, 0.5e-3), polarization=(0, 0, -1.4), position=(0, 0, 0.25e-3),
                                    orientation=Rotation.from_euler("x", 180, degrees=True))
    col = magpy.Collection(
        magpy.magnet.Cylinder(dimension=(3e-3, 0.5e-3), polarization=(0, 0, 1.4), position=(0, 0, 0.75e-3)),
        magpy.magnet.Cylinder(dimension=(3e-3, 1e-3), polarization=(0, 0, 1.4), position=(0, 0, -0.5e-3)),
        flipped)
    magnet = magnet_from_magpylib(col)
    assert magnet == MAGNET
    # Independent of the conversion: Magpylib's own field of the user's collection (shifted to the
    # stack's centre, z = 0 here) is the one cylinder's field at points around the coil.
    rng = np.random.default_rng(20)
    pts = np.column_stack([1.6e-3 + 2e-3 * rng.random(50), np.zeros(50), -3e-3 + 6e-3 * rng.random(50)])
    ref = col.getB(pts)
    np.testing.assert_allclose(magnet_field_xyz(magnet, pts), ref, rtol=0, atol=1e-12 * np.max(np.abs(ref)))
    assert np.array_equal(_table(col).kem_N_per_A, _table(MAGNET).kem_N_per_A)


def _cyl(**kw):
    args = dict(dimension=(3e-3, 2e-3), polarization=(0, 0, 1.4))
    args.update(kw)
    return magpy.magnet.Cylinder(**args)


@pytest.mark.parametrize("source,pattern", [
    (magpy.magnet.Cuboid(dimension=(1e-3, 1e-3, 1e-3), polarization=(0, 0, 1)), r"expected a magpylib\.magnet\.Cylinder .*got Cuboid"),
    (magpy.Collection(_cyl(), magpy.magnet.Sphere(diameter=1e-3, polarization=(0, 0, 1))), r"Cylinder only, got also Sphere"),
    (magpy.Collection(), r"got no sources"),
    (_cyl(position=(0.1e-3, 0, 0)), r"the cylinder: expected its axis on the z axis .*position \[0\.0001, 0\.0, 0\.0\]"),
    (_cyl(orientation=Rotation.from_euler("y", 10, degrees=True)), r"expected its axis on the z axis \(x = y = 0, not tilted\)"),
    (_cyl(polarization=(0, 0, -1.4)), r"expected an axial polarization along \+z .*got \[0\.0, 0\.0, -1\.4\] T"),
    (_cyl(polarization=(0.3, 0, 1.4)), r"expected an axial polarization along \+z"),
    (_cyl(polarization=None), r"expected a polarization \(or magnetization\), got none"),
    (_cyl(position=[(0, 0, 0), (0, 0, 1e-3)]), r"expected one position, got a path of 2 positions"),
    (magpy.Collection(_cyl(position=(0, 0, -1e-3)), _cyl(position=(0, 0, 1.5e-3))), r"touch end to end, got a gap of 0\.0005 m"),
    (magpy.Collection(_cyl(position=(0, 0, -1e-3)), _cyl(position=(0, 0, 0.5e-3))), r"touch end to end, got an overlap of 0\.0005 m"),
    (magpy.Collection(_cyl(position=(0, 0, -1e-3)), _cyl(position=(0, 0, 1e-3), dimension=(2e-3, 2e-3))), r"one diameter .*0\.003 m and 0\.002 m"),
    (magpy.Collection(_cyl(position=(0, 0, -1e-3)), _cyl(position=(0, 0, 1e-3), polarization=(0, 0, 1.2))), r"one polarization .*1\.4 T and 1\.2 T"),
    ("magnet.toml", r"got str"),
])
def test_what_is_not_one_axial_cylinder_is_one_clear_error(source, pattern):
    with pytest.raises(InputError, match=pattern) as ei:
        Device(magnet=source, coil=COIL)
    assert "\n" not in str(ei.value)
