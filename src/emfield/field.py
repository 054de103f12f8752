"""Validated API: the magnet's B field from Magpylib at arrays of points (one vectorised call).

The magnet (axially magnetized along +z, centred at the origin) is evaluated with
:func:`magpylib.func.cylinder_field`, the functional interface without object bookkeeping; it gives
values identical to ``magpylib.getB(Cylinder, points)`` (tested) and was measured as fast or up to
~1.4x faster on the table's 288k points (benchmarks/bench_table.py prints both). Because the field is axisymmetric, points are given as
(r, z) and evaluated on the x-z half plane, so B_r is simply B_x there.

:func:`magnet_from_magpylib` takes a user's Magpylib model of the magnet (a ``Cylinder``, or a
``Collection`` of coaxial cylinders stacked into one) and returns the equivalent :class:`Magnet`, so
the k_em table is built, cached and checked exactly as for a magnet given by its numbers.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from magpylib.func import cylinder_field

from emfield.device import Magnet
from emfield.errors import InputError

__all__ = ["FieldRZ", "magnet_field_rz", "magnet_field_xyz", "magnet_from_magpylib"]

# Coaxiality and stacking are checked to this fraction of the magnet's size (float noise of a
# user's positions and rotations, far below any real misalignment).
_MAGPYLIB_REL_TOL = 1e-9


@dataclass(frozen=True)
class FieldRZ:
    """B_r and B_z (T) of the magnet at the requested (r, z) points."""

    br_T: np.ndarray
    bz_T: np.ndarray
    status: str = "ok"
    message: str = ""


def magnet_field_xyz(magnet: Magnet, points_m: np.ndarray) -> np.ndarray:
    """B (T), shape (n, 3), of the magnet centred at the origin at Cartesian points (n, 3), m."""
    pts = np.ascontiguousarray(points_m, dtype=np.float64).reshape(-1, 3)
    if not np.all(np.isfinite(pts)):
        # Magpylib's elliptic-integral loop never ends on NaN: refuse before calling it
        raise InputError("magnet field: points_m expected finite coordinates in metres (got NaN or inf)")
    return cylinder_field(
        "B",
        observers=pts,
        dimensions=(magnet.diameter_m, magnet.height_m),
        polarizations=(0.0, 0.0, magnet.polarization_T),
        squeeze=False,
    ).reshape(-1, 3)


def magnet_field_rz(magnet: Magnet, r_m: np.ndarray, z_m: np.ndarray) -> FieldRZ:
    """B_r, B_z (T) at cylindrical points (r_m, z_m) relative to the magnet centre (any equal shapes).

    Parameters
    ----------
    magnet : Magnet
        The magnet (centred at the origin, polarized along +z).
    r_m, z_m : ndarray
        Radial and axial coordinates of the points, m.
    """
    r = np.asarray(r_m, dtype=np.float64)
    z = np.asarray(z_m, dtype=np.float64)
    if not (np.all(np.isfinite(r)) and np.all(np.isfinite(z))):
        raise InputError("magnet_field_rz: r_m, z_m expected finite coordinates in metres (got NaN or inf)")
    shape = np.broadcast_shapes(r.shape, z.shape)
    pts = np.zeros((int(np.prod(shape)), 3))
    pts[:, 0] = np.broadcast_to(r, shape).ravel()
    pts[:, 2] = np.broadcast_to(z, shape).ravel()
    b = magnet_field_xyz(magnet, pts)
    br = b[:, 0].reshape(shape)
    bz = b[:, 2].reshape(shape)
    if not (np.all(np.isfinite(br)) and np.all(np.isfinite(bz))):
        raise InputError("magnet_field_rz: the field is not finite at some of the points r_m, z_m")
    return FieldRZ(br_T=br, bz_T=bz, message=f"B of the magnet at {br.size} point(s)")


def magnet_from_magpylib(source) -> Magnet:
    """The :class:`Magnet` of a Magpylib ``Cylinder`` or of a ``Collection`` of coaxial cylinders.

    The cylinders must share the z axis, one diameter and one axial polarization along +z (fwnav's
    convention, Magnet), and touch end to end without gaps or overlaps: together they are one
    uniformly polarized cylinder, whose field is the sum of theirs. Their position along z is not
    part of the magnet: where the magnet sits relative to the coil is ``[mechanics] rest_offset_m``.

    Raises
    ------
    InputError
        Anything else (another shape, an off-axis or tilted cylinder, a path of several positions,
        different diameters or polarizations, a gap), naming the cylinder and what was expected.
    """
    import magpylib  # lazy: only this interop needs the object interface

    Cylinder = magpylib.magnet.Cylinder
    if isinstance(source, Cylinder):
        parts = [source]
    elif isinstance(source, magpylib.Collection):
        parts = list(source.sources_all)
        others = [type(p).__name__ for p in parts if not isinstance(p, Cylinder)]
        if not parts or others:
            raise InputError("magnet from Magpylib: expected a Collection of magpylib.magnet.Cylinder only, "
                             f"got {'no sources' if not parts else 'also ' + ', '.join(sorted(set(others)))}")
    else:
        raise InputError("magnet from Magpylib: expected a magpylib.magnet.Cylinder or a Collection of them, "
                         f"got {type(source).__name__}")
    rows = []  # (bottom z, top z, diameter, polarization) per cylinder
    for i, cyl in enumerate(parts):
        what = f"magnet from Magpylib: cylinder {i}" if len(parts) > 1 else "magnet from Magpylib: the cylinder"
        position = np.asarray(cyl.position, dtype=np.float64)
        if position.ndim != 1:
            raise InputError(f"{what}: expected one position, got a path of {position.shape[0]} positions")
        if cyl.polarization is None:
            raise InputError(f"{what}: expected a polarization (or magnetization), got none")
        diameter, height = (float(x) for x in cyl.dimension)
        tol = _MAGPYLIB_REL_TOL * max(diameter, height)
        axis = cyl.orientation.apply((0.0, 0.0, 1.0))
        pol = cyl.orientation.apply(np.asarray(cyl.polarization, dtype=np.float64))
        if abs(position[0]) > tol or abs(position[1]) > tol or abs(axis[0]) > _MAGPYLIB_REL_TOL \
                or abs(axis[1]) > _MAGPYLIB_REL_TOL:
            raise InputError(f"{what}: expected its axis on the z axis (x = y = 0, not tilted), got position "
                             f"{position.tolist()} m and axis {np.round(axis, 12).tolist()}")
        if abs(pol[0]) > _MAGPYLIB_REL_TOL * abs(pol[2]) or abs(pol[1]) > _MAGPYLIB_REL_TOL * abs(pol[2]) \
                or not pol[2] > 0.0:
            raise InputError(f"{what}: expected an axial polarization along +z (fwnav's convention), got "
                             f"{np.round(pol, 12).tolist()} T")
        rows.append((position[2] - 0.5 * height, position[2] + 0.5 * height, diameter, float(pol[2])))
    rows.sort()
    bottom, _, diameter, polarization = rows[0]
    tol = _MAGPYLIB_REL_TOL * max(diameter, rows[-1][1] - bottom)
    for _, _, d, j in rows[1:]:
        if abs(d - diameter) > tol:
            raise InputError(f"magnet from Magpylib: expected one diameter for the stacked cylinders, got "
                             f"{diameter:g} m and {d:g} m")
        if abs(j - polarization) > _MAGPYLIB_REL_TOL * polarization:
            raise InputError(f"magnet from Magpylib: expected one polarization for the stacked cylinders, got "
                             f"{polarization:g} T and {j:g} T")
    for (_, top, _, _), (next_bottom, _, _, _) in zip(rows, rows[1:]):
        if abs(next_bottom - top) > tol:
            raise InputError(f"magnet from Magpylib: expected the cylinders to touch end to end, got "
                             f"{'a gap' if next_bottom > top else 'an overlap'} of {abs(next_bottom - top):g} m "
                             f"at z = {top:g} m")
    # The stack's height as its extent; one cylinder keeps its own height bit for bit (same cache key).
    height = float(parts[0].dimension[1]) if len(rows) == 1 else rows[-1][1] - bottom
    return Magnet(diameter_m=diameter, height_m=height, polarization_T=polarization)
