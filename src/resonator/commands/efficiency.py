"""`fwnav efficiency`: the Bond Graph power ledger at one drive point, as a table (and JSON)."""

from __future__ import annotations

import logging
import re
import math

from emfield.errors import InputError

__all__ = ["register", "run"]

log = logging.getLogger(__name__)
# argparse only takes "-3" / "-.5" as negative numbers; let "-5e8" (a softening k_nl) be a value too.
_NEGATIVE_NUMBER = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$")


def register(sub) -> None:
    p = sub.add_parser(
        "efficiency", help="power ledger and efficiencies at one current and frequency",
        description="Steady-state power of every Bond Graph element (source, R_b, L, MGY, mass, springs, "
                    "R_eq, c2, Fc), the energy closure, eta_e, eta_m, eta_t and the paper's readings of P_u.",
        epilog="example: fwnav efficiency --current-rms 0.06 --json ledger.json")
    p.add_argument("device", nargs="?", default=None, metavar="DEVICE.toml",
                   help="device file (default: the built-in paper prototype)")
    p.add_argument("--current-rms", type=float, required=True, metavar="A", help="rms coil current, A")
    p.add_argument("--frequency", type=float, metavar="F",
                   help="drive frequency, Hz (default: the linear displacement resonance)")
    p.add_argument("--coupling", choices=("table", "constant"), default="constant",
                   help="k_em(rest + z) from the table, or constant k_em at rest (the paper's; default)")
    p.add_argument("--cubic-stiffness", type=float, metavar="N/m^3", help="override k_nl, N/m^3")
    p.add_argument("--tight", action="store_true", help="DOPRI5 at rtol 1e-12 (closure <= 1e-9)")
    p.add_argument("--cache-dir", metavar="DIR", help="k_em table cache directory")
    p.add_argument("--json", metavar="FILE", help="write the ledger as JSON")
    p.add_argument("--plot", metavar="FILE.png", help="write the instantaneous powers")
    p._negative_number_matcher = _NEGATIVE_NUMBER
    p.set_defaults(func=run)


def run(args) -> int:
    from emfield import get_table, load_device
    from resonator.model import Model
    from resonator.power import power_ledger

    device = load_device(args.device)
    device.require("mechanics", "magnet", "coil")
    table = get_table(device, cache_dir=args.cache_dir)
    overrides = {}
    if args.cubic_stiffness is not None:
        overrides["cubic_stiffness_N_per_m3"] = args.cubic_stiffness
    model = Model.from_device(device, table=table, coupling=args.coupling, **overrides)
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
