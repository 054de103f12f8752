"""Layer 2 (pipeline API): `fwnav reproduce` — rebuild the paper and diagnose a measurement set.

:func:`reproduce` runs the steps in order, each reported by :class:`fwnav.progress.Progress`:

1. device (the paper prototype unless a file is given);
2. k_em(s) tables — per turn (default method) and the paper's sliding average — from the cache
   when present, their difference;
3. Table 1 (coil resistance: paper theoretical, paper measured, ours two ways) and Table 2
   (mechanical values, f1 from them);
4. the paper's Fig. 8 (linear response), Fig. 10 (linear vs Duffing, up/down, jumps) and Fig. 11
   (power per Bond Graph element over a cycle) analogs and the Section V efficiency table, from
   :mod:`resonator.paper`;
5. the diagnosis (:mod:`resonator.diagnosis.diagnose`) of the measurement set (the bundled synthetic example
   set unless files are given), with its figures;
6. the report (:mod:`fwnav.report`): ``report.html``, ``summary.json``, ``figures.json`` and
   ``figures/*.png`` in the output folder.

The physics lives in the modules it calls; this module only chooses what to compute, collects
every number as a :class:`fwnav.report.Quantity` (value, unit, source) and lays out the page.
A part of fwnav that is not available in this build is reported as a *missing* section with the
reason, never replaced by made-up numbers.
"""

from fwnav.reproduce.context import DEFAULT_OUT_DIR, ReproduceConfig, ReproduceResult, example_data_paths
from fwnav.reproduce.pipeline import reproduce
from fwnav.reproduce.tables import PAPER_TABLE2

__all__ = [
    "ReproduceConfig",
    "ReproduceResult",
    "reproduce",
    "PAPER_TABLE2",
    "DEFAULT_OUT_DIR",
    "example_data_paths",
]
