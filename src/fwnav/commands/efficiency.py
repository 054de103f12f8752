"""Edge: `fwnav efficiency`: the Bond Graph power ledger at one drive point, as a table (and JSON)."""

from __future__ import annotations

import json
import logging
import math

from emfield.errors import InputError
from fwnav._outputs import FIGURE_SUFFIXES
from fwnav.commands._out import add_deprecated_out_alias, add_out_argument, plan_outputs
from fwnav._words import unicode_text
from fwnav.commands._common import (add_device_argument, add_model_arguments, build_model, cli_advice, finish_parser,
                                    input_paths, positive_float, positive_int, progress_of)

__all__ = ["register", "run"]

log = logging.getLogger(__name__)

OUT_FORMATS = {".json": "the ledger", ".png/.svg/.pdf": "the instantaneous powers"}
FOLDER_SET = ("efficiency.json", "efficiency.png")

def register(sub) -> None:
    from resonator.power import DEFAULT_STEPS_PER_PERIOD

    p = sub.add_parser(
        "efficiency", help="power ledger and efficiencies at one current and frequency",
        description="Steady-state power of every Bond Graph element (source, R_b, L, MGY, mass, springs, "
                    "R_eq, c2, Fc), the energy closure, eta_e, eta_m, eta_t and the paper's readings of P_u.",
        epilog="example: fwnav efficiency --current-rms 0.06 --out ledger.json")
    add_device_argument(p)
    drive = p.add_mutually_exclusive_group(required=True)
    drive.add_argument("--current-rms", type=float, metavar="A", help="rms coil current, A (0.06 = 60 mA)")
    drive.add_argument("--voltage-rms", type=float, metavar="V", help="rms coil voltage, V (voltage drive)")
    p.add_argument("--frequency", type=positive_float, metavar="F",
                   help="drive frequency, Hz (default: the linear displacement resonance)")
    add_model_arguments(p)
    p.add_argument("--steps-per-period", type=positive_int, metavar="N",
                   help=f"RK4 steps per shortest period (drive, natural or stiffened spring) in the recorded "
                        f"window (default: {DEFAULT_STEPS_PER_PERIOD})")
    p.add_argument("--tight", action="store_true", help="DOPRI5 at rtol 1e-12 (closure <= 1e-9)")
    add_out_argument(p, OUT_FORMATS, FOLDER_SET, ".json", "--out ledger.json --out powers.png")
    add_deprecated_out_alias(p, "--json", "FILE.json", "FILE.json")
    add_deprecated_out_alias(p, "--plot", "FILE.png", "FILE.png")
    finish_parser(p, run)


def _figure(led):
    from resonator.plotting import ledger_figure

    return ledger_figure(led)


def run(args) -> int:
    from emfield.inductance import inductance_report
    from fwnav._jit import COMMAND_GROUPS, ensure_compiled
    from fwnav._plausibility import check_current, check_motion, check_voltage
    from resonator.power import power_ledger

    plan = plan_outputs(args, "efficiency", (".json", *FIGURE_SUFFIXES), FOLDER_SET, ".json", input_paths(args))
    progress = progress_of(args)
    device, model = build_model(args, progress)
    if args.current_rms is not None:
        check_current(device, model, args.current_rms)
    else:
        check_voltage(device, model, args.voltage_rms)
    f = args.frequency
    if f is None:
        f = model.natural_frequency_Hz * math.sqrt(max(0.0, 1.0 - 0.5 / model.quality_factor ** 2))
    if not (math.isfinite(f) and f > 0):
        raise InputError(f"--frequency expected a frequency > 0 Hz, got {f}")
    ensure_compiled(COMMAND_GROUPS["efficiency-current" if args.current_rms is not None else "efficiency-voltage"],
                    progress)
    kwargs = {} if args.steps_per_period is None else {"steps_per_period": args.steps_per_period}
    with progress.step("power ledger"), cli_advice({"power_ledger: steps_per_period": "--steps-per-period"}):
        led = power_ledger(model, args.current_rms, f, tight=args.tight, voltage_rms_V=args.voltage_rms, **kwargs)
    check_motion(device, model, led.amplitude_m, led.current_rms_A, f)
    print(unicode_text(led.table()))  # the library's terminal table, with the page's symbols (µW, η)
    print("coil: " + unicode_text(inductance_report(device.coil, model.resistance_ohm, f).summary())
          + ("" if device.coil.inductance_H is None else f" (model uses the declared {model.inductance_H:g} H)"))
    for path in plan.write(lambda ext: _figure(led) if ext in FIGURE_SUFFIXES
                           else json.dumps(led.to_dict(), indent=2) + "\n"):
        print(f"wrote {path}")
    return 0
