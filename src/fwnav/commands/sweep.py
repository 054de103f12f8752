"""Edge: `fwnav sweep`: steady-state amplitude vs frequency (time domain or harmonic balance), as CSV or JSON.

A point that did not converge is written as NaN with ``converged = 0`` (by
:meth:`resonator.steady.SweepResult.to_csv`) and makes the command exit 3 unless
``--allow-unconverged`` is given: an unconverged number is never presented as data. The jumps are
those of :meth:`~resonator.steady.SweepResult.jumps` (only with evidence: hysteresis or a fold).
"""

from __future__ import annotations

import json
import logging
import math

from emfield.errors import InputError
from emfield.units import format_quantity
from fwnav._outputs import FIGURE_SUFFIXES
from fwnav.commands._out import add_deprecated_out_alias, add_out_argument, plan_outputs
from resonator.steady import DEFAULT_STEPS_PER_PERIOD, DEFAULT_TOL, SWEEP_CSV_COLUMNS
from fwnav.commands._common import (add_device_argument, add_model_arguments, build_model, cli_advice, finish_parser,
                                    input_paths, positive_float, positive_int, progress_of)

__all__ = ["register", "run", "EXIT_UNCONVERGED"]

log = logging.getLogger(__name__)

EXIT_UNCONVERGED = 3
OUT_FORMATS = {".csv": "the measured-sweep schema", ".json": "the same rows and the jumps",
               ".png/.svg/.pdf": "amplitude vs frequency"}
FOLDER_SET = ("sweep.csv", "sweep.png")
MAX_SWEEP_S = 60.0     # longer sweeps (by resonator.cost) need --allow-long


def register(sub) -> None:
    from resonator.hb import DEFAULT_HARMONICS as HB_HARMONICS
    from resonator.hb import DEFAULT_TOL as HB_TOL
    from resonator.steady import DEFAULT_HARMONICS, DEFAULT_MAX_CYCLES

    p = sub.add_parser(
        "sweep", help="steady-state frequency sweeps (up/down, state carried: jumps and hysteresis)",
        description="Steady-state sweeps over frequencies x currents; writes the measured-sweep CSV schema "
                    "frequency_Hz,current_rms_A,amplitude_m,sweep,phase_rad,offset_m plus a converged column "
                    "(or the same rows as JSON with --out FILE.json).",
        epilog="example: fwnav sweep --current-rms 0.02 0.08 --f-start 200 --f-stop 350 --points 151 --out s.csv")
    add_device_argument(p)
    p.add_argument("--current-rms", type=float, nargs="+", required=True, metavar="A",
                   help="rms currents, A (e.g. 0.06 for 60 mA)")
    p.add_argument("--f-start", type=positive_float, required=True, metavar="F1", help="first frequency, Hz")
    p.add_argument("--f-stop", type=positive_float, required=True, metavar="F2", help="last frequency, Hz")
    p.add_argument("--points", type=positive_int, required=True, metavar="N", help="number of frequencies (>= 2)")
    p.add_argument("--direction", choices=("up", "down", "both"), default="both",
                   help="sweep direction(s) (default: %(default)s)")
    p.add_argument("--method", choices=("time", "hb"), default="time",
                   help="solution method: time-domain (RK4 to the periodic orbit) or harmonic balance "
                        "(default: %(default)s)")
    add_model_arguments(p)
    p.add_argument("--tol", type=positive_float, metavar="TOL",
                   help=f"time: convergence tolerance on the distance to the periodic orbit; a tighter one also "
                        f"raises --steps-per-period as (default/TOL)^(1/4) unless given (default: {DEFAULT_TOL:g}); "
                        f"hb: Newton step tolerance (default: {HB_TOL:g})")
    p.add_argument("--max-cycles", type=positive_int, metavar="N",
                   help=f"time: most drive periods per frequency (default: {DEFAULT_MAX_CYCLES})")
    p.add_argument("--steps-per-period", type=positive_int, metavar="N",
                   help=f"time: least RK4 steps per drive period, even, >= 16; raised where the model is faster "
                        f"(default: {DEFAULT_STEPS_PER_PERIOD})")
    p.add_argument("--harmonics", type=positive_int, metavar="H",
                   help=f"time: displacement harmonics analysed (default: {DEFAULT_HARMONICS}); hb: harmonics of "
                        f"the Fourier ansatz (default: {HB_HARMONICS})")
    p.add_argument("--allow-long", action="store_true",
                   help=f"run even when the estimate exceeds {MAX_SWEEP_S:g} s")
    p.add_argument("--allow-unconverged", action="store_true",
                   help="exit 0 even when some points did not converge (they are written as NaN)")
    add_out_argument(p, OUT_FORMATS, FOLDER_SET, ".csv", "--out s.csv --out s.png")
    add_deprecated_out_alias(p, "--plot", "FILE.png", "FILE.png")
    finish_parser(p, run)


# Options of resonator.steady.sweep per method (the CLI flag is the name with dashes).
_METHOD_OPTIONS = {"time": ("tol", "max_cycles", "steps_per_period", "harmonics"), "hb": ("tol", "harmonics")}


def _solver_kwargs(args) -> dict:
    names = _METHOD_OPTIONS["time"]
    given = {n: getattr(args, n) for n in names if getattr(args, n) is not None}
    foreign = [n for n in given if n not in _METHOD_OPTIONS[args.method]]
    if foreign:
        flags = ", ".join("--" + n.replace("_", "-") for n in foreign)
        raise InputError(f"{flags}: settings of the time-domain method, not of --method {args.method}; drop them "
                         f"or use --method time")
    if "max_cycles" in given:
        given["max_cycles"] = max(given["max_cycles"], 3)
    if args.method == "time":
        if "tol" in given and "steps_per_period" not in given and given["tol"] < DEFAULT_TOL:
            # The RK4 error of the amplitude (~2e-5 at the default 64 steps) falls as steps^-4: a tighter
            # --tol gets the steps that bring the discretisation error under it as well.
            scale = (DEFAULT_TOL / given["tol"]) ** 0.25
            given["steps_per_period"] = 2 * math.ceil(DEFAULT_STEPS_PER_PERIOD * scale / 2)
        steps = given.get("steps_per_period", DEFAULT_STEPS_PER_PERIOD)
        if steps < 16 or steps % 2:
            raise InputError(f"--steps-per-period expected an even integer >= 16, got {steps}")
        if not given.get("harmonics", 1) <= steps // 2 - 1:
            raise InputError(f"--harmonics expected at most {steps // 2 - 1} with {steps} steps per period, "
                             f"got {given['harmonics']}")
    if not given.get("tol", 0.5) < 1:
        raise InputError(f"--tol expected a tolerance in (0, 1), got {given['tol']:g}")
    return given


def _check_work(args, kwargs: dict) -> None:
    directions = 2 if args.direction == "both" else 1
    from resonator.cost import SECONDS_PER_POINT, sweep_seconds

    seconds = sweep_seconds(args.method, args.points, len(args.current_rms), directions, kwargs)
    if seconds > MAX_SWEEP_S and not args.allow_long:
        took = f"{seconds:.0f} s" if seconds < 120 else f"{seconds / 60:.0f} min"
        raise InputError(f"sweep would take long: {len(args.current_rms)} level(s) x {directions} direction(s) x "
                         f"{args.points} frequencies at up to {SECONDS_PER_POINT[args.method] * 1e6:.0f} µs a point "
                         f"({args.method}) is about {took}; pass --allow-long to run it anyway, or use fewer "
                         f"--points or levels")


def _rows(res):
    """(frequency, current, amplitude or NaN, sweep, phase or NaN, offset or NaN, converged) in sweep order."""
    import numpy as np

    nf = len(res.frequency_Hz)
    for a, level in enumerate(res.current_rms_A):
        for d, name in enumerate(res.directions):
            order = range(nf) if name == "up" else range(nf - 1, -1, -1)
            for j in order:
                ok = bool(res.converged[a, d, j])
                val = (lambda x: float(x) if ok else math.nan)
                yield (float(res.frequency_Hz[j]), float(level), val(res.amplitude_m[a, d, j]), name,
                       val(res.phase_rad[a, d, j]), val(res.offset_m[a, d, j]), ok)


def _json_rows(res) -> list[dict]:
    def num(x):
        return None if not math.isfinite(x) else x

    return [dict(zip(SWEEP_CSV_COLUMNS, (f, i, num(amp), name, num(ph), num(off), ok)))
            for f, i, amp, name, ph, off, ok in _rows(res)]


def _json_text(res, jumps) -> str:
    doc = {"method": res.method, "status": res.status, "message": res.message, "rows": _json_rows(res),
           "jumps": [j.__dict__ for j in jumps]}
    return json.dumps(doc, indent=2) + "\n"


def _figure(res, jumps):
    import numpy as np

    from fwnav._figures import plot_duffing_sweeps

    curves = []
    for a, level in enumerate(res.current_rms_A):
        amps = np.where(res.converged[a], res.amplitude_m[a], np.nan)
        # Up and down on one branch coincide: one curve, not one hidden under the other.
        same = len(res.directions) == 2 and np.allclose(amps[0], amps[1], rtol=1e-3, equal_nan=True)
        for d, name in enumerate(res.directions):
            if same and d > 0:
                continue
            curves.append({"frequency_Hz": res.frequency_Hz, "amplitude_m": amps[d], "color": a,
                           "style": "-" if name == "up" else "--", "marker": "o" if len(amps[d]) < 40 else None,
                           "label": f"{level * 1e3:.3g} mA rms, " + ("up = down" if same else name)})
    marks = [{"frequency_Hz": 0.5 * (j.frequency_from_Hz + j.frequency_to_Hz), "from_m": j.amplitude_from_m,
              "to_m": j.amplitude_to_m, "label": f"jump ({j.sweep})"} for j in jumps]
    return plot_duffing_sweeps(curves, marks, title=f"Steady-state sweep ({res.method})")


def run(args) -> int:
    import numpy as np

    from fwnav._jit import COMMAND_GROUPS, ensure_compiled, with_csv
    from fwnav._plausibility import check_current, check_motion
    from resonator.steady import sweep

    plan = plan_outputs(args, "sweep", (".csv", ".json", *FIGURE_SUFFIXES), FOLDER_SET, ".csv", input_paths(args))
    if args.points < 2:
        raise InputError(f"--points expected an integer >= 2, got {args.points}")
    if not args.f_start < args.f_stop:
        raise InputError(f"--f-start/--f-stop expected F1 < F2, got {args.f_start:g} and {args.f_stop:g}")
    kwargs = _solver_kwargs(args)
    _check_work(args, kwargs)
    progress = progress_of(args)
    device, model = build_model(args, progress)
    for level in args.current_rms:
        check_current(device, model, level, "--current-rms")
    ensure_compiled(with_csv(COMMAND_GROUPS[f"sweep-{args.method}"], ".csv" if plan.wants(".csv") else None), progress)
    f = np.linspace(args.f_start, args.f_stop, args.points)
    with progress.step(f"{args.method} sweep ({len(args.current_rms)} level(s) x {args.points} frequencies)"), \
            cli_advice({"method='hb'": "--method hb"}):
        res = sweep(model, f, args.current_rms, args.direction, method=args.method, **kwargs)
    jumps = res.jumps()
    # the peak of every sweep, and of every level over both directions, in one pass over the arrays
    amp = np.where(res.converged, res.amplitude_m, -np.inf)
    nf = res.frequency_Hz.size
    j_peak = np.argmax(amp, axis=2)
    a_peak = np.take_along_axis(amp, j_peak[..., None], axis=2)[..., 0].tolist()
    f_peak = res.frequency_Hz[j_peak].tolist()
    n_bad_sweep = (nf - np.count_nonzero(res.converged, axis=2)).tolist()
    flat = amp.reshape(amp.shape[0], -1)
    k_level = np.argmax(flat, axis=1)
    for a, level in enumerate(res.current_rms_A.tolist()):
        for d, name in enumerate(res.directions):
            if n_bad_sweep[a][d] == nf:
                print(f"{level * 1e3:8.3f} mA rms {name:>4}: no converged point")
                continue
            print(f"{level * 1e3:8.3f} mA rms {name:>4}: peak {format_quantity(a_peak[a][d], 'm')} at {f_peak[a][d]:.2f} Hz"
                  + (f" ({n_bad_sweep[a][d]} unconverged)" if n_bad_sweep[a][d] else ""))
        top = float(flat[a, k_level[a]])
        if math.isfinite(top):
            check_motion(device, model, top, level, float(res.frequency_Hz[k_level[a] % nf]))
    for jmp in jumps:
        print(f"jump ({jmp.sweep}, {jmp.current_rms_A * 1e3:.3g} mA): {jmp.frequency_from_Hz:.2f} -> "
              f"{jmp.frequency_to_Hz:.2f} Hz, {format_quantity(jmp.amplitude_from_m, 'm')} -> "
              f"{format_quantity(jmp.amplitude_to_m, 'm')}")
    n_bad = int(np.count_nonzero(~res.converged))
    if n_bad:
        advice = ("raise --max-cycles (or loosen --tol)" if args.method == "time"
                  else "try --method time, a finer grid, or a smaller drive")
        log.warning("warning: %d of %d points did not converge and are written as NaN; %s",
                    n_bad, res.converged.size, advice)
        # harmonic balance names the cause of each failed sweep (level, direction, frequency); the time
        # engine's message only repeats the count
        (log.warning if args.method == "hb" else log.debug)("%s", res.message)
    else:
        log.info("%s", res.message)
    def produce(ext: str):
        if ext in FIGURE_SUFFIXES:
            return _figure(res, jumps)
        return _json_text(res, jumps) if ext == ".json" else res.to_csv   # to_csv writes in one piece

    for path in plan.write(produce):
        print(f"wrote {path}")
    if n_bad and not args.allow_unconverged:
        return EXIT_UNCONVERGED
    return 0
