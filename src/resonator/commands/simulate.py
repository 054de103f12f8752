"""`fwnav simulate`: one transient of the actuator + resonator, written as CSV."""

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
        "simulate", help="transient simulation under a sinusoidal current or voltage",
        description="Integrate the Bond Graph model (current drive: U = R_b i + L di/dt + k_em z'; "
                    "voltage drive: L di/dt = U - R_b i - k_em z').",
        epilog="example: fwnav simulate --current-rms 0.06 --frequency 267 --duration 0.1 --out sim.csv")
    p.add_argument("device", nargs="?", default=None, metavar="DEVICE.toml",
                   help="device file (default: the built-in paper prototype)")
    p.add_argument("--current-rms", type=float, metavar="A",
                   help="rms of the sinusoidal coil current, A (current drive)")
    p.add_argument("--voltage-rms", type=float, metavar="V",
                   help="rms of the sinusoidal coil voltage, V (voltage drive; default: the voltage the "
                        "current drive needs at rest, R_b*I)")
    p.add_argument("--frequency", type=float, required=True, metavar="F", help="drive frequency, Hz")
    p.add_argument("--duration", type=float, required=True, metavar="T", help="simulated time, s")
    p.add_argument("--drive", choices=("current", "voltage"), default="current")
    p.add_argument("--coupling", choices=("table", "constant"), default="table")
    p.add_argument("--method", choices=("rk4", "dopri5"), default="rk4")
    p.add_argument("--cubic-stiffness", type=float, metavar="N/m^3", help="override k_nl, N/m^3")
    p.add_argument("--cache-dir", metavar="DIR", help="k_em table cache directory")
    p.add_argument("--out", metavar="FILE.csv", help="write time_s,current_A,voltage_V,displacement_m")
    p.add_argument("--plot", metavar="FILE.png", help="write a figure of z, i and U")
    p._negative_number_matcher = _NEGATIVE_NUMBER
    p.set_defaults(func=run)


def _model(args):
    from emfield import get_table, load_device
    from resonator.model import Model

    device = load_device(args.device)
    device.require("mechanics", "magnet", "coil")
    table = get_table(device, cache_dir=args.cache_dir)
    overrides = {}
    if args.cubic_stiffness is not None:
        overrides["cubic_stiffness_N_per_m3"] = args.cubic_stiffness
    return Model.from_device(device, table=table, coupling=args.coupling, **overrides)


def run(args) -> int:
    from resonator.drive import CurrentSine, VoltageSine
    from resonator.simulate import simulate

    if not (math.isfinite(args.frequency) and args.frequency > 0):
        raise InputError(f"--frequency expected a frequency > 0 Hz, got {args.frequency}")
    model = _model(args)
    if args.drive == "current":
        if args.current_rms is None:
            raise InputError("--current-rms is required with --drive current")
        drive = CurrentSine(args.current_rms, args.frequency)
    else:
        if args.voltage_rms is None and args.current_rms is None:
            raise InputError("--drive voltage needs --voltage-rms (or --current-rms to use R_b*I)")
        volt = args.voltage_rms if args.voltage_rms is not None else args.current_rms * model.resistance_ohm
        drive = VoltageSine(volt, args.frequency)
    res = simulate(model, drive, args.duration, method=args.method)
    log.info(res.message)
    if args.out:
        print(f"wrote {res.to_csv(args.out)}")
    if args.plot:
        print(f"wrote {res.plot(args.plot)}")
    if not args.out:
        z = res.displacement_m
        print(f"{len(z)} samples; final-period amplitude {0.5 * (z[-len(z) // 10:].max() - z[-len(z) // 10:].min()):.4g} m; "
              f"max |z| {abs(z).max():.4g} m (use --out FILE.csv for the time series)")
    return 0
