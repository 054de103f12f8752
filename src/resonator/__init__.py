"""resonator: the paper's Bond Graph model of the FWNAV actuator, simulated, swept and diagnosed.

    m z'' + R_eq z' + k z + k_nl z^3 + [k2 z^2 + c2 z'|z'| + Fc tanh(z'/v_s)] = k_em(s_rest + z) * i

The second package of the import order (emfield -> resonator -> resonator.diagnosis -> fwnav): it
imports emfield only. Its modules by role (the roles: docs/architecture.md):

* **kernels** (numba ``@njit(cache=True)`` over float64 arrays and the packed parameter array
  ``p``; no objects, no I/O, never h5py/matplotlib/CLI): :mod:`resonator.force_kernels` (forces,
  gain, the 2-state RK4 step), ``resonator._integrator_kernels`` (RHS, RK4, Dormand-Prince 5(4)),
  ``resonator._sweep_kernels`` (parallel sweep loops) and :mod:`resonator._hb` (harmonic balance, one
  ``*_kernels`` module per stage: AFT residual, Jacobian, Newton, continuation, Hill stability); the
  parameter layout and the one status enum with its messages are in :mod:`resonator.layout` (no numba).
* **validated API** (frozen dataclasses, SI units, results with arrays + status + message):
  :mod:`resonator.model` (Model, pack), :mod:`resonator.drive` (current/voltage drives),
  :mod:`resonator.simulate` (transients), :mod:`resonator.steady` (time-domain sweeps),
  :mod:`resonator.hb` (harmonic balance), :mod:`resonator.power` (Bond Graph power ledger,
  efficiencies), :mod:`resonator.paper` (the paper's figures and numbers), :mod:`resonator.cost`,
  :mod:`resonator.results` (the result protocol).
* **edges**: the CSV writers on the result objects (:mod:`resonator.csvwriter`) and their figures
  (:mod:`resonator.plotting`, the one plotting style, used by fwnav too).

Sign conventions and the parameter layout are defined once, in docs/architecture.md.
"""

from resonator.drive import (
    CurrentMultisine,
    CurrentSine,
    CurrentWaveform,
    VoltageMultisine,
    VoltageSine,
    VoltageWaveform,
)
from resonator.hb import Fold, HBResult, HBSweep, harmonic_balance
from resonator.model import Model
from resonator.power import PowerLedger, power_ledger
from resonator.simulate import SimulationResult, simulate
from resonator.steady import SweepResult, sweep

# The package's public names: the modules' own __all__ lists again, by design (the API in one place).
__all__ = [
    "Model",
    "CurrentSine",
    "CurrentMultisine",
    "CurrentWaveform",
    "VoltageSine",
    "VoltageMultisine",
    "VoltageWaveform",
    "simulate",
    "SimulationResult",
    "sweep",
    "SweepResult",
    "harmonic_balance",
    "HBResult",
    "HBSweep",
    "Fold",
    "power_ledger",
    "PowerLedger",
]
