"""Edge: `fwnav diagnose`: what the linear model gets wrong on measured data, the cause, the gain.

Edge only: reads the CSV files and the device (validated by :mod:`resonator.diagnosis.measured` and
:mod:`emfield.device`), calls :func:`resonator.diagnosis.diagnose.diagnose`, prints the summary, writes the
JSON (``--json``) and the report folder (``--report``).
"""

from __future__ import annotations

import logging
import time
from pathlib import Path

from emfield.errors import InputError
from emfield.units import format_number, format_sigma
from fwnav._outputs import write_text
from fwnav.commands._out import add_deprecated_out_alias, add_out_argument, plan_outputs
from fwnav._words import backbone_words, decision_words, diagnosis_words, discrepancy_words, effect_words, level_words
from fwnav.commands._common import add_device_argument, device_path, finish_parser, progress_of

log = logging.getLogger(__name__)

# What an --out folder always gets (figures depend on the data; those are checked when they are moved in).
REPORT_FILES = ("index.html", "diagnosis.json")

EXAMPLE = "example: fwnav diagnose sweeps.csv ringdown.csv --device my_device.toml --out diagnosis.json"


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
    add_device_argument(p, positional_alias=False)
    add_out_argument(p, {".json": "the diagnosis"}, ("index.html with its figures", "diagnosis.json"), ".json",
                     "--out d.json --out report/; only fwnav's own files in a folder are replaced")
    add_deprecated_out_alias(p, "--json", "FILE.json", "OUT.json")
    add_deprecated_out_alias(p, "--report", "DIR", "DIR")
    finish_parser(p, run)


# Advice of the library that names API arguments, and what a CLI user can do instead.
_CLI_ADVICE = (
    ("pass initial=Model(...) with starting values",
     "give --device DEVICE.toml (its [mechanics] are the starting values)"),
    ("an initial Model with a k_em table (initial=Model(..., coupling='table'))",
     "--device DEVICE.toml with [magnet], [coil] and [mechanics] (the k_em table comes from it)"),
)


def _cli_message(exc: InputError, data) -> str:
    """The library's message with API advice replaced by CLI advice, naming the time-series file."""
    text = str(exc)
    changed = False
    for api, cli in _CLI_ADVICE:
        if api in text:
            text, changed = text.replace(api, cli), True
    if changed:
        files = [str(s.path) for s in data.series]
        if files and not any(f in text for f in files):
            text = f"{', '.join(files)}: {text}"
    return text


def kernel_groups(data, groups: tuple[str, ...]) -> tuple[str, ...]:
    """The kernel groups (:data:`fwnav._jit.GROUPS`) a diagnosis of ``data`` runs: driven records are
    fitted by the time-series kernels, sweeps, ring-downs and static curves by ``groups``."""
    others = bool(data.sweeps or data.ring_downs or data.statics) or not data.series
    return (*(groups if others else ()), *(("timeseries",) if data.series else ()))


def run(args) -> int:
    from emfield import load_device
    from fwnav._jit import COMMAND_GROUPS, ensure_compiled
    from resonator.diagnosis.measured import read_measured_set

    inputs = (*args.data, device_path(args))
    plan = plan_outputs(args, "diagnose", (".json",), REPORT_FILES, ".json", inputs)
    progress = progress_of(args)
    device = load_device(device_path(args)) if device_path(args) else None
    with progress.step("read the measured data"):
        data = read_measured_set([Path(p) for p in args.data], device)
    from resonator.diagnosis.diagnose import diagnose   # after the reading: a refused file costs no fit import
    last = {"text": None, "t": time.perf_counter()}

    def report(text: str) -> None:
        now = time.perf_counter()
        if last["text"] is not None:
            progress.info(f"  {last['text']}: {now - last['t']:.1f} s")
        last.update(text=text, t=now)

    # before the fits fork their worker processes: each loads the kernels instead of compiling them
    ensure_compiled(kernel_groups(data, COMMAND_GROUPS["diagnose"]), progress)
    with progress.step("diagnosis"):
        try:
            result = diagnose(data, device, progress=report)
        except InputError as exc:
            raise InputError(_cli_message(exc, data)) from None
        if last["text"] is not None:
            progress.info(f"  {last['text']}: {time.perf_counter() - last['t']:.1f} s")
    for path, _, flag in plan.files:
        write_text(flag, path, result.to_json())
    for report_dir, flag in plan.folders:
        from fwnav._outputs import output_folder, writing
        from fwnav.diagnosis_report import write_report

        with progress.step("report"), output_folder(flag, report_dir, "diagnose") as tmp, writing(flag, tmp):
            write_report(result, tmp)
            write_text(flag, tmp / "diagnosis.json", result.to_json())
        log.info("diagnose: report written to %s", report_dir / "index.html")
    if plan.to_stdout:
        plan.write_stdout(result.to_json())
    print(f"selected: {effect_words(result.selected) if result.selected else 'nothing (no extension earns its parameters)'}")
    # amplitudes in µ of the declared sensor unit (µstrain), else µm
    micro = "µ" + data.units.get("response_unit", "m")
    print(f"held-out error ratio (baseline ÷ selected): {result.gain:.3g} (held-out rms error "
          f"{result.baseline.heldout_rms_error_m * 1e6:.3g} {micro} -> "
          f"{result.selected_candidate.heldout_rms_error_m * 1e6:.3g} {micro})")
    params = result.selected_candidate.params
    gain = params.get("gain")
    if gain is not None and (device is None or data.units) and "gain_per_mass" in params:
        # Sweeps fix the drive gain only per unit of the (hidden) mass: print what the data identifies.
        # In declared sensor units no SI force gain follows, with a device or not.
        per_mass = params["gain_per_mass"]
        unit = per_mass.get("unit", "")   # the library's: in the declared sensor units when a file declares them
        unit = (" (dimensionless: the force per unit mass per unit of base acceleration)" if unit == "1"
                else (" " + unit if unit else ""))
        print(f"fitted drive gain per unit mass: {format_number(per_mass['value'])} ± "
              f"{format_sigma(per_mass['uncertainty'])}{unit} "
              + ("(in the declared sensor units: no SI force gain follows)" if data.units
                 else "(the mass, and with it k_em, needs --device)"))
    elif gain is not None and gain.get("unit", "N/A") == "N/A":
        # Amplitudes fix |k_em| only; with a device the fit takes the sign of its k_em at rest (as the report).
        print(f"fitted force gain k_em: {gain['value'] * 1e3:.4g} mN/A")
    elif gain is not None:
        print(f"fitted drive gain: {gain['value']:.4g} {gain.get('unit', '')}")
    if result.ambiguous_with:
        print(f"ambiguous with: {effect_words(result.ambiguous_with)} ({result.separating_measurement})")
    print(f"cause: {diagnosis_words(result.cause)}")
    for d in result.discrepancies:
        if d["significant"]:
            print(f"  - {discrepancy_words(d)}")
    doc = result.to_dict()
    if doc.get("backbone"):
        print(f"backbone: {backbone_words(doc['backbone'])}")
    if doc.get("candidates"):
        print("candidates:")
        for c in doc["candidates"]:
            print(f"  - {decision_words(c)}")
    for f in doc.get("level_findings", []):
        if f["significant"]:
            print(f"levels: {level_words(f)}")
    return 0
