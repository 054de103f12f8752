"""Old import path of :mod:`emfield.interp_kernels`, kept only for three callers under concurrent edit.

resonator/_kernels.py, resonator/diagnosis/diagnose.py and resonator/diagnosis/sweeps/_model.py import
``emfield.interp``; delete this module once they import ``emfield.interp_kernels`` (issue #21).
"""

from emfield.interp_kernels import kem_interp, kem_interp_array, kem_interp_slope, kem_interp_slope_array

__all__ = ["kem_interp", "kem_interp_slope", "kem_interp_array", "kem_interp_slope_array"]
