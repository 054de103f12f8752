"""The diagnosis of frequency sweeps (with ring-downs and static curves): the fitted parameter space,
the residual blocks, the stable response branches the sweeps are scored on, the robust fits and
their held-out scores, the describing-function starts and the measured features.

Roles (docs/architecture.md): ``_branch_kernels`` is a kernel (numba, float64 arrays, no I/O);
``_binning`` and ``_extrema`` work on plain numpy arrays; all of it is validated API private to
:mod:`resonator.diagnosis.diagnose`, which is the public entry.
"""
