"""resonator: the paper's Bond Graph model of the FWNAV actuator, simulated, swept and diagnosed.

    m z'' + R_eq z' + k z + k_nl z^3 + [k2 z^2 + c2 z'|z'| + Fc tanh(z'/v_s)] = k_em(s_rest + z) * i

The second package of the import order (emfield -> resonator -> resonator.diagnosis -> fwnav): it
imports emfield only. Its modules by role (the roles: docs/architecture.md):

* **kernels** (numba ``@njit(cache=True)`` over float64 arrays and the packed parameter array
  ``p``; no objects, no I/O, never h5py/matplotlib/CLI): the parameter layout, the forces, the
  integrators and the sweep loops (``*_kernels`` modules), and the harmonic balance (AFT residual,
  Jacobian, Newton, continuation, Hill stability).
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
from resonator.hb import Fold, HBResult, HBSweep, harmonic_balance, sweep_hb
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
    "sweep_hb",
    "HBResult",
    "HBSweep",
    "Fold",
    "power_ledger",
    "PowerLedger",
]
