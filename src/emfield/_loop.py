"""Old import path of :mod:`emfield.loop_kernels`, kept only for one caller under concurrent edit.

fwnav/design/outputs.py imports ``winding_kem`` from here; delete this module once it imports
``emfield.loop_kernels`` (issue #21).
"""

from emfield.loop_kernels import winding_kem

__all__ = ["winding_kem"]
