"""resonator: the paper's Bond Graph model of the FWNAV actuator, simulated, swept and diagnosed.

    m z'' + R_eq z' + k z + k_nl z^3 + [k2 z^2 + c2 z'|z'| + Fc tanh(z'/v_s)] = k_em(s_rest + z) * i

Three layers (docs/architecture.md):

1. **kernels** (numba ``@njit(cache=True)`` over float64 arrays and the packed parameter array
   ``p``; no objects, no I/O, never h5py/matplotlib/CLI): :mod:`resonator.layout` (parameter
   indices, state and output layout, the one status enum and its messages; no numba),
   :mod:`resonator.force_kernels` (forces, gain, the 2-state RK4 step), ``resonator._integrator_kernels``
   (RHS, RK4, Dormand-Prince 5(4)), ``resonator._sweep_kernels`` (parallel sweep loops),
   :mod:`resonator._hb` (harmonic balance, one ``*_kernels`` module per stage: AFT residual, Jacobian,
   Newton, continuation, Hill stability), :mod:`resonator.diagnosis.timeseries._kernels` (sampled-input simulation for identification).
2. **validated API** (frozen dataclasses, SI units, results with arrays + status + message):
   :mod:`resonator.model` (Model, pack), :mod:`resonator.drive` (current/voltage drives),
   :mod:`resonator.simulate` (transients), :mod:`resonator.steady` (time-domain sweeps),
   :mod:`resonator.hb` (harmonic balance), :mod:`resonator.power` (Bond Graph power ledger,
   efficiencies), :mod:`resonator.paper` (the paper's figures and numbers),
   :mod:`resonator.diagnosis.measured` (measured-data schema), :mod:`resonator.diagnosis.timeseries` (output-error
   identification), :mod:`resonator.diagnosis.diagnose` (what the model gets wrong and why),
   :mod:`fwnav.reproduce` (the main job).
3. **edges**: CSV writers on the result objects, :mod:`resonator._plotting`,
   :mod:`fwnav._figures`, :mod:`fwnav.report` (HTML page), :mod:`resonator.diagnosis.datasets`
   (data loader), :mod:`fwnav.cli` and :mod:`fwnav.commands` (``fwnav``).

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
