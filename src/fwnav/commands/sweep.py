"""`fwnav sweep`: steady-state amplitude vs frequency (time domain or harmonic balance), as CSV."""

from __future__ import annotations

import logging

from emfield.errors import InputError
from fwnav.commands._common import add_device_argument, add_model_arguments, build_model, finish_parser

__all__ = ["register", "run"]

log = logging.getLogger(__name__)


def register(sub) -> None:
    p = sub.add_parser(
        "sweep", help="steady-state frequency sweeps (up/down, state carried: jumps and hysteresis)",
        description="Steady-state sweeps over frequencies x currents; writes the measured-sweep CSV schema "
                    "frequency_Hz,current_rms_A,amplitude_m,sweep,phase_rad,offset_m.",
        epilog="example: fwnav sweep --current-rms 0.02 0.08 --f-start 200 --f-stop 350 --points 151 --out s.csv")
    add_device_argument(p)
    p.add_argument("--current-rms", type=float, nargs="+", required=True, metavar="A", help="rms currents, A")
    p.add_argument("--f-start", type=float, required=True, metavar="F1", help="first frequency, Hz")
    p.add_argument("--f-stop", type=float, required=True, metavar="F2", help="last frequency, Hz")
    p.add_argument("--points", type=int, required=True, metavar="N", help="number of frequencies")
    p.add_argument("--direction", choices=("up", "down", "both"), default="both")
    p.add_argument("--method", choices=("time", "hb"), default="time",
                   help="time-domain engine or harmonic balance (default time)")
    add_model_arguments(p)
    p.add_argument("--out", metavar="FILE.csv", help="write the sweep CSV")
    p.add_argument("--plot", metavar="FILE.png", help="write amplitude vs frequency")
    finish_parser(p, run)


def run(args) -> int:
    import numpy as np

    from resonator.steady import sweep

    if args.points < 2:
        raise InputError(f"--points expected an integer >= 2, got {args.points}")
    if not (0 < args.f_start < args.f_stop):
        raise InputError(f"--f-start/--f-stop expected 0 < F1 < F2, got {args.f_start} and {args.f_stop}")
    _, model = build_model(args)
    f = np.linspace(args.f_start, args.f_stop, args.points)
    res = sweep(model, f, args.current_rms, args.direction, method=args.method)
    log.info(res.message)
    for a, level in enumerate(res.current_rms_A):
        for d, name in enumerate(res.directions):
            j = int(np.argmax(res.amplitude_m[a, d]))
            print(f"{level * 1e3:8.3f} mA rms {name:>4}: peak {res.amplitude_m[a, d, j]:.4e} m at "
                  f"{res.frequency_Hz[j]:.2f} Hz")
    for jmp in res.jumps():
        print(f"jump ({jmp.sweep}, {jmp.current_rms_A * 1e3:.3g} mA): {jmp.frequency_from_Hz:.2f} -> "
              f"{jmp.frequency_to_Hz:.2f} Hz, {jmp.amplitude_from_m:.3e} -> {jmp.amplitude_to_m:.3e} m")
    if res.status != "ok":
        print(f"warning: {res.message}")
    if args.out:
        print(f"wrote {res.to_csv(args.out)}")
    if args.plot:
        print(f"wrote {res.plot(args.plot)}")
    return 0
