"""The diagnosis of frequency sweeps (with ring-downs and static curves): the fitted parameter space,
the residual blocks, the stable response branches the sweeps are scored on, the robust fits and
their held-out scores, the describing-function starts and the measured features.

Layers: ``_branch_kernels``, ``_binning``, ``_extrema`` are kernels (numba, float64 arrays, no I/O);
the rest is private to :mod:`resonator.diagnosis.diagnose`, which is the public entry.
"""
