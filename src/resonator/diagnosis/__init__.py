"""resonator.diagnosis: what the physics model gets wrong on *measured* data, and why.

Given measured sweeps, ring-downs, static curves or time series, the diagnosis fits the paper's
linear model, lists its discrepancies against the data's own noise, fits the physical extensions
the resonator model knows (cubic and quadratic stiffness, quadratic damping, Coulomb friction,
coupling variation), selects among them out of sample and measures the gain.

Its modules by role (the roles: docs/architecture.md):

* **kernels**: :mod:`resonator.diagnosis.timeseries._kernels` (sampled-input simulation for time series)
  and :mod:`resonator.diagnosis.sweeps._branch_kernels` (the stable response branches); the ring-down
  and static predictions reuse the physics kernels of :mod:`resonator`.
* **validated API**: :mod:`~resonator.diagnosis.measured` (measured-data schema, reader and
  plausibility), :mod:`~resonator.diagnosis.diagnose` (sweeps, ring-downs, static curves),
  :mod:`~resonator.diagnosis.timeseries` (output-error identification of time series),
  :mod:`~resonator.diagnosis.synthetic` (seeded synthetic data sets with known hidden effects).
* **edges**: :mod:`~resonator.diagnosis.datasets` (loaders of public benchmark data sets, from an
  explicit path or an environment variable); the CSV reader of :mod:`~resonator.diagnosis.measured`.

Import order: this package imports :mod:`emfield` and :mod:`resonator`; neither imports it back.
It never prints: warnings go through :mod:`warnings` and :mod:`logging`.
"""

from resonator.diagnosis.measured import MeasuredDataError, MeasuredSet, read_measured, read_measured_set

# The entry point is resonator.diagnosis.diagnose.diagnose(data); it is not re-exported here so
# that the name resonator.diagnosis.diagnose keeps one meaning (the module).
__all__ = ["read_measured", "read_measured_set", "MeasuredSet", "MeasuredDataError"]
