"""`fwnav diagnose`: what the linear model gets wrong on measured data, the cause, the gain.

Edge only: reads the CSV files and the device (validated by :mod:`resonator.diagnosis.measured` and
:mod:`emfield.device`), calls :func:`resonator.diagnosis.diagnose.diagnose`, prints the summary, writes the
JSON (``--json``) and the report folder (``--report``).
"""

from __future__ import annotations

import json
import logging
import math
from pathlib import Path

from emfield.errors import InputError

log = logging.getLogger(__name__)

EXAMPLE = "example: fwnav diagnose sweeps.csv ringdown.csv --device my_device.toml --json diagnosis.json"


def register(sub) -> None:
    p = sub.add_parser(
        "diagnose",
        help="diagnose measured data against the linear model: discrepancies, cause, gain",
        description="Fit the paper's linear model to measured sweeps (and ring-down, static curve, time "
                    "series), show what it gets wrong, name the cause among the model's effects by held-out "
                    "selection and report the gain of the extended model.",
        epilog=EXAMPLE,
    )
    p.add_argument("data", nargs="+", metavar="DATA", help="measured CSV files (any mix of kinds)")
    p.add_argument("--device", metavar="DEVICE.toml", help="device file (mass, k_em table for coupling_variation)")
    p.add_argument("--json", metavar="OUT.json", help="write the diagnosis as JSON")
    p.add_argument("--report", metavar="DIR", help="write figures and an HTML page into DIR")
    p.set_defaults(func=run)


def _json_default(obj):
    import numpy as np

    if isinstance(obj, (np.floating, np.integer)):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.bool_):
        return bool(obj)
    raise TypeError(f"not JSON serializable: {type(obj).__name__}")


def _finite(obj):
    """Replace non-finite floats (JSON has none) by None."""
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    return obj


def run(args) -> int:
    from emfield import load_device
    from resonator.diagnosis.diagnose import diagnose
    from resonator.diagnosis.measured import read_measured_set

    if args.json and Path(args.json).is_dir():
        raise InputError(f"--json {args.json}: is a directory; give a file name such as diagnosis.json")
    device = load_device(args.device) if args.device else None
    data = read_measured_set([Path(p) for p in args.data], device)
    result = diagnose(data, device, progress=lambda text: log.info("diagnose: %s", text))
    doc = _finite(json.loads(json.dumps(result.to_json(), default=_json_default)))
    if args.json:
        out = Path(args.json)
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps(doc, indent=2, ensure_ascii=False) + "\n", encoding="utf-8")
    if args.report:
        from fwnav.diagnosis_report import write_report

        page = write_report(result, Path(args.report))
        log.info("diagnose: report written to %s", page)
    print(f"selected: {', '.join(result.selected) if result.selected else '[] (no extension earns its parameters)'}")
    print(f"gain: {result.gain:.3g} (held-out rms error {result.baseline.heldout_rms_error_m * 1e6:.3g} µm -> "
          f"{result.selected_candidate.heldout_rms_error_m * 1e6:.3g} µm)")
    if result.ambiguous_with:
        print(f"ambiguous with: {', '.join(result.ambiguous_with)} ({result.separating_measurement})")
    print(f"cause: {result.cause}")
    for d in result.discrepancies:
        if d["significant"]:
            print(f"  - {d['text']}")
    return 0
