"""Edge: `fwnav simulate`: one transient of the actuator + resonator, written as CSV or JSON."""

from __future__ import annotations

import argparse
import json
import logging
import math

from emfield.errors import InputError
from emfield.units import format_quantity
from fwnav._outputs import FIGURE_SUFFIXES
from fwnav.commands._out import add_deprecated_out_alias, add_out_argument, deprecated_flag, plan_outputs
from fwnav.commands._common import (add_device_argument, add_model_arguments, build_model, cli_advice, finish_parser,
                                    input_paths, positive_float, positive_int, progress_of)

__all__ = ["register", "run"]

log = logging.getLogger(__name__)

# --out: extension -> content; a folder gets FOLDER_SET; `--out -` the CSV
OUT_FORMATS = {".csv": "time_s,current_A,voltage_V,displacement_m", ".json": "the same columns as JSON",
               ".png/.svg/.pdf": "a figure of z, i and U"}
FOLDER_SET = ("simulate.csv", "simulate.png")
COLUMNS = ("time_s", "current_A", "voltage_V", "displacement_m")
TAIL_FRACTION = 0.1      # the reported amplitude is that of the last tenth of the run
# the library's advice, in this command's options
API_ADVICE = {"a smaller step": "a larger --steps-per-period", "method='dopri5'": "--integrator dopri5",
              "loosen rtol": "loosen --tol"}
PERIODIC_TOL = 1e-2      # largest change over one drive period, relative to the amplitude, of a steady tail


def _period_change(time_s, z, period_s: float, amplitude_m: float) -> float | None:
    """Largest |z(t) − z(t − T)| over the last tenth of the run, relative to the amplitude (None when
    the tenth holds fewer than two drive periods): ~0 for a periodic (steady) motion."""
    import numpy as np

    t_end = float(time_s[-1])
    span = TAIL_FRACTION * (t_end - float(time_s[0]))
    if span < 2.0 * period_s or not amplitude_m > 0.0:
        return None
    sel = time_s >= t_end - span + period_s
    earlier = np.interp(time_s[sel] - period_s, time_s, z)
    return float(np.max(np.abs(z[sel] - earlier))) / amplitude_m


def register(sub) -> None:
    from resonator.simulate import DEFAULT_RTOL, DEFAULT_STEPS_PER_PERIOD

    p = sub.add_parser(
        "simulate", help="transient simulation under a sinusoidal current or voltage",
        description="Integrate the Bond Graph model (current drive: U = R_b i + L di/dt + k_em z'; "
                    "voltage drive: L di/dt = U - R_b i - k_em z'). --current-rms selects the current drive, "
                    "--voltage-rms the voltage drive; give one.",
        epilog="example: fwnav simulate --current-rms 0.06 --frequency 267 --duration 0.1 --out sim.csv")
    add_device_argument(p)
    drive = p.add_mutually_exclusive_group(required=True)
    drive.add_argument("--current-rms", type=float, metavar="A",
                       help="rms of the sinusoidal coil current, A (current drive; 0.06 = 60 mA)")
    drive.add_argument("--voltage-rms", type=float, metavar="V",
                       help="rms of the sinusoidal coil voltage, V (voltage drive)")
    # Earlier versions chose the drive with --drive; still accepted when it agrees with the value given.
    p.add_argument("--drive", choices=("current", "voltage"), default=None, help=argparse.SUPPRESS)
    p.add_argument("--frequency", type=positive_float, required=True, metavar="F", help="drive frequency, Hz")
    p.add_argument("--duration", type=positive_float, required=True, metavar="T", help="simulated time, s")
    add_model_arguments(p)
    # --method is the solution method everywhere (sweep: time | hb); a transient is time-domain, and
    # its integrator is --integrator (the old `--method rk4|dopri5` still works, with a warning)
    p.add_argument("--integrator", choices=("rk4", "dopri5"), default="rk4",
                   help="time-domain integrator: fixed-step RK4 or adaptive Dormand-Prince 5(4) (default: %(default)s)")
    deprecated_flag(p, "--method", "integrator", "--integrator", ("rk4", "dopri5"))
    p.add_argument("--steps-per-period", type=positive_int, metavar="N",
                   help=f"rk4: steps per shortest period (drive, natural or stiffened spring; default: "
                        f"{DEFAULT_STEPS_PER_PERIOD})")
    p.add_argument("--tol", type=positive_float, metavar="RTOL",
                   help=f"dopri5: relative tolerance (default: {DEFAULT_RTOL:g})")
    add_out_argument(p, OUT_FORMATS, FOLDER_SET, ".csv", "--out sim.csv --out sim.png")
    add_deprecated_out_alias(p, "--plot", "FILE.png", "FILE.png")
    finish_parser(p, run)


def _figure(res):
    from fwnav._figures import new_figure, styled

    with styled():
        fig, axes = new_figure(3, 1, height_in=6.4, sharex=True)
        t_ms = res.time_s * 1e3
        panels = ((res.displacement_m * 1e6, "displacement z [µm]"), (res.current_A * 1e3, "current i [mA]"),
                  (res.voltage_V * 1e3, "voltage U [mV]"))
        for k, (ax, (y, label)) in enumerate(zip(axes[:, 0], panels)):
            ax.plot(t_ms, y, color=f"C{k}")
            ax.set_ylabel(label)
        axes[-1, 0].set_xlabel("time [ms]")
        axes[0, 0].set_title(f"Transient ({res.method}, {res.drive_mode} drive)")
    return fig


def _text(res, fmt: str) -> str:
    import numpy as np

    data = np.column_stack([res.time_s, res.current_A, res.voltage_V, res.displacement_m])
    if fmt == ".json":
        return json.dumps({"method": res.method, "drive_mode": res.drive_mode, "message": res.message,
                           **{c: data[:, k].tolist() for k, c in enumerate(COLUMNS)}}) + "\n"
    lines = [",".join(COLUMNS)] + [",".join(f"{v:.10e}" for v in row) for row in data]
    return "\n".join(lines) + "\n"


def run(args) -> int:
    from fwnav._jit import COMMAND_GROUPS, ensure_compiled, with_csv
    from fwnav._plausibility import check_current, check_motion, check_voltage
    from resonator.drive import CurrentSine, VoltageSine
    from resonator.simulate import simulate

    plan = plan_outputs(args, "simulate", (".csv", ".json", *FIGURE_SUFFIXES), FOLDER_SET, ".csv", input_paths(args))
    if not math.isfinite(args.frequency):
        raise InputError(f"--frequency expected a frequency > 0 Hz, got {args.frequency}")
    given = "current" if args.current_rms is not None else "voltage"
    if args.drive is not None and args.drive != given:
        raise InputError(f"--drive {args.drive} contradicts --{given}-rms; give --{args.drive}-rms instead "
                         f"(the drive follows from the value given)")
    if args.steps_per_period is not None and args.integrator != "rk4":
        raise InputError("--steps-per-period applies to --integrator rk4; dopri5 chooses its steps (see --tol)")
    if args.tol is not None and args.integrator != "dopri5":
        raise InputError("--tol applies to --integrator dopri5; rk4 has a fixed step (see --steps-per-period)")
    progress = progress_of(args)
    device, model = build_model(args, progress)
    if args.current_rms is not None:
        check_current(device, model, args.current_rms)
        drive = CurrentSine(args.current_rms, args.frequency)
    else:
        check_voltage(device, model, args.voltage_rms)
        drive = VoltageSine(args.voltage_rms, args.frequency)
    ensure_compiled(with_csv(COMMAND_GROUPS[f"simulate-{args.integrator}"], ".csv" if plan.wants(".csv") else None), progress)
    kwargs = {}
    if args.steps_per_period is not None:
        kwargs["steps_per_period"] = args.steps_per_period
    if args.tol is not None:
        kwargs["rtol"] = args.tol
    with progress.step(f"simulate {args.duration:g} s ({args.integrator})"), cli_advice(API_ADVICE):
        res = simulate(model, drive, args.duration, method=args.integrator, **kwargs)
    log.info("%s", res.message)
    z = res.displacement_m
    tail = z[-max(int(len(z) * TAIL_FRACTION), 2):]
    amplitude = 0.5 * float(tail.max() - tail.min())
    change = _period_change(res.time_s, z, 1.0 / args.frequency, amplitude)
    if change is not None and change > PERIODIC_TOL:
        # a still-decaying transient, or a motion that never repeats (a strongly stiffened spring can make
        # it chaotic: then every integrator, at any step, follows a different trajectory)
        log.warning("warning: the motion over the last tenth is not periodic at the drive period (it changes "
                    "by %.3g of its amplitude from one period to the next), so its amplitude is not a steady "
                    "state; for the steady state use a longer --duration or fwnav sweep", change)
    check_motion(device, model, amplitude, args.current_rms, args.frequency)
    written = plan.write(lambda ext: _figure(res) if ext in FIGURE_SUFFIXES else _text(res, ext))
    for path in written:
        print(f"wrote {path}")
    if not plan.requested:
        print(f"{len(z)} samples; amplitude over the last tenth of the run {format_quantity(amplitude, 'm', 4)}; "
              f"max |z| {format_quantity(abs(z).max(), 'm', 4)} "
              f"(use --out FILE.csv for the time series)")
    return 0
