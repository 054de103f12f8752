"""Kernels: the old import path of :mod:`emfield.interp_kernels`, kept only for its last caller under concurrent edit.

resonator/_kernels.py imports ``emfield.interp``; its split (issue #21 item 11) imports
``emfield.interp_kernels``, and this module goes with it.
"""

from emfield.interp_kernels import kem_interp, kem_interp_array, kem_interp_slope, kem_interp_slope_array

__all__ = ["kem_interp", "kem_interp_slope", "kem_interp_array", "kem_interp_slope_array"]
