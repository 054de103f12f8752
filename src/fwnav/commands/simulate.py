"""`fwnav simulate`: one transient of the actuator + resonator, written as CSV."""

from __future__ import annotations

import logging
import math

from emfield.errors import InputError
from fwnav.commands._common import add_device_argument, add_model_arguments, build_model, finish_parser

__all__ = ["register", "run"]

log = logging.getLogger(__name__)


def register(sub) -> None:
    p = sub.add_parser(
        "simulate", help="transient simulation under a sinusoidal current or voltage",
        description="Integrate the Bond Graph model (current drive: U = R_b i + L di/dt + k_em z'; "
                    "voltage drive: L di/dt = U - R_b i - k_em z').",
        epilog="example: fwnav simulate --current-rms 0.06 --frequency 267 --duration 0.1 --out sim.csv")
    add_device_argument(p)
    p.add_argument("--current-rms", type=float, metavar="A",
                   help="rms of the sinusoidal coil current, A (current drive)")
    p.add_argument("--voltage-rms", type=float, metavar="V",
                   help="rms of the sinusoidal coil voltage, V (voltage drive; default: the voltage the "
                        "current drive needs at rest, R_b*I)")
    p.add_argument("--frequency", type=float, required=True, metavar="F", help="drive frequency, Hz")
    p.add_argument("--duration", type=float, required=True, metavar="T", help="simulated time, s")
    p.add_argument("--drive", choices=("current", "voltage"), default="current")
    add_model_arguments(p)
    p.add_argument("--method", choices=("rk4", "dopri5"), default="rk4")
    p.add_argument("--out", metavar="FILE.csv", help="write time_s,current_A,voltage_V,displacement_m")
    p.add_argument("--plot", metavar="FILE.png", help="write a figure of z, i and U")
    finish_parser(p, run)


def run(args) -> int:
    from resonator.drive import CurrentSine, VoltageSine
    from resonator.simulate import simulate

    if not (math.isfinite(args.frequency) and args.frequency > 0):
        raise InputError(f"--frequency expected a frequency > 0 Hz, got {args.frequency}")
    _, model = build_model(args)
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
