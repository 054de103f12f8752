"""Layer 2: the magnet's B field from Magpylib at arrays of points (one vectorised call).

The magnet (axially magnetized along +z, centred at the origin) is evaluated with
:func:`magpylib.func.cylinder_field`, the functional interface without object bookkeeping; it gives
values identical to ``magpylib.getB(Cylinder, points)`` (tested) and was measured as fast or up to
~1.4x faster on the table's 288k points (benchmarks/bench_table.py prints both). Because the field is axisymmetric, points are given as
(r, z) and evaluated on the x-z half plane, so B_r is simply B_x there.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from magpylib.func import cylinder_field

from emfield.device import Magnet
from emfield.errors import InputError

__all__ = ["FieldRZ", "magnet_field_rz", "magnet_field_xyz"]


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
