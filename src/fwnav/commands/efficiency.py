"""`fwnav efficiency`: the Bond Graph power ledger at one drive point, as a table (and JSON)."""

from __future__ import annotations

import logging
import math

from emfield.errors import InputError
from fwnav.commands._common import add_device_argument, add_model_arguments, build_model, finish_parser

__all__ = ["register", "run"]

log = logging.getLogger(__name__)


def register(sub) -> None:
    p = sub.add_parser(
        "efficiency", help="power ledger and efficiencies at one current and frequency",
        description="Steady-state power of every Bond Graph element (source, R_b, L, MGY, mass, springs, "
                    "R_eq, c2, Fc), the energy closure, eta_e, eta_m, eta_t and the paper's readings of P_u.",
        epilog="example: fwnav efficiency --current-rms 0.06 --json ledger.json")
    add_device_argument(p)
    p.add_argument("--current-rms", type=float, required=True, metavar="A", help="rms coil current, A")
    p.add_argument("--frequency", type=float, metavar="F",
                   help="drive frequency, Hz (default: the linear displacement resonance)")
    add_model_arguments(p, coupling_default="constant")
    p.add_argument("--tight", action="store_true", help="DOPRI5 at rtol 1e-12 (closure <= 1e-9)")
    p.add_argument("--json", metavar="FILE", help="write the ledger as JSON")
    p.add_argument("--plot", metavar="FILE.png", help="write the instantaneous powers")
    finish_parser(p, run)


def run(args) -> int:
    from resonator.power import power_ledger

    device, model = build_model(args)
    f = args.frequency
    if f is None:
        f = model.natural_frequency_Hz * math.sqrt(max(0.0, 1.0 - 0.5 / model.quality_factor ** 2))
    if not (math.isfinite(f) and f > 0):
        raise InputError(f"--frequency expected a frequency > 0 Hz, got {f}")
    led = power_ledger(model, args.current_rms, f, tight=args.tight)
    print(led.table())
    from emfield.inductance import inductance_report

    print("coil: " + inductance_report(device.coil, model.resistance_ohm, f).summary()
          + ("" if device.coil.inductance_H is None else f" (model uses the declared {model.inductance_H:g} H)"))
    if args.json:
        print(f"wrote {led.to_json(args.json)}")
    if args.plot:
        print(f"wrote {led.plot(args.plot)}")
    return 0
