"""`fwnav sweep`: steady-state amplitude vs frequency (time domain or harmonic balance), as CSV or JSON.

A point that did not converge is written as NaN with ``converged = false`` and makes the command
exit 3 unless ``--allow-unconverged`` is given: an unconverged number is never presented as data.
A jump is reported only with evidence that the response is bistable there: the up and down sweeps
differ at one of its two frequencies (a coarse grid on a sharp peak is not a jump).
"""

from __future__ import annotations

import json
import logging
import math

from emfield.errors import InputError
from fwnav._outputs import FIGURE_SUFFIXES, check_output, write_figure, write_text
from resonator.steady import DEFAULT_STEPS_PER_PERIOD
from fwnav.commands._common import (add_device_argument, add_model_arguments, build_model, cli_advice, finish_parser,
                                    input_paths, positive_float, positive_int, progress_of)

__all__ = ["register", "run", "evidenced_jumps", "EXIT_UNCONVERGED"]

log = logging.getLogger(__name__)

EXIT_UNCONVERGED = 3
OUT_SUFFIXES = (".csv", ".json")
CSV_COLUMNS = ("frequency_Hz", "current_rms_A", "amplitude_m", "sweep", "phase_rad", "offset_m", "converged")
# Up and down amplitudes that differ by more than this (relative) are evidence of two stable branches.
BISTABLE_FRACTION = 0.05


def register(sub) -> None:
    from resonator.steady import DEFAULT_HARMONICS, DEFAULT_MAX_CYCLES, DEFAULT_TOL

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
                   help="sweep direction(s); jumps are only reported with both (default: %(default)s)")
    p.add_argument("--method", choices=("time", "hb"), default="time",
                   help="time-domain engine or harmonic balance (default: %(default)s)")
    add_model_arguments(p)
    p.add_argument("--tol", type=positive_float, metavar="TOL",
                   help=f"time method: convergence tolerance on the distance to the periodic orbit "
                        f"(default: {DEFAULT_TOL:g})")
    p.add_argument("--max-cycles", type=positive_int, metavar="N",
                   help=f"time method: most drive periods per frequency (default: {DEFAULT_MAX_CYCLES})")
    p.add_argument("--steps-per-period", type=positive_int, metavar="N",
                   help=f"time method: RK4 steps per drive period, even, >= 16 (default: {DEFAULT_STEPS_PER_PERIOD})")
    p.add_argument("--harmonics", type=positive_int, metavar="H",
                   help=f"time method: displacement harmonics analysed (default: {DEFAULT_HARMONICS})")
    p.add_argument("--allow-unconverged", action="store_true",
                   help="exit 0 even when some points did not converge (they are written as NaN)")
    p.add_argument("--out", metavar="FILE.csv", help="write the sweep as CSV (.csv) or JSON (.json)")
    p.add_argument("--plot", metavar="FILE.png", help="write amplitude vs frequency (.png, .svg or .pdf)")
    finish_parser(p, run)


def evidenced_jumps(res, model=None) -> list:
    """The jumps of ``res.jumps()`` between converged points that have evidence of two stable branches.

    Evidence: at the jump's start or end frequency the up and down amplitudes differ by more
    than :data:`BISTABLE_FRACTION`; or, for a single-direction sweep of ``model``, harmonic
    balance finds a fold (saddle-node) of that level's response curve between the two frequencies,
    jumping in that direction. A coarse grid over a sharp linear peak has neither.
    """
    import numpy as np

    index = {float(f): j for j, f in enumerate(res.frequency_Hz)}
    both = set(res.directions) == {"up", "down"}
    folds: dict[float, list] = {}
    out = []
    for jmp in res.jumps():
        a = int(np.flatnonzero(res.current_rms_A == jmp.current_rms_A)[0])
        j0, j1 = index[jmp.frequency_from_Hz], index[jmp.frequency_to_Hz]
        if not (res.converged[a, :, j0].all() and res.converged[a, :, j1].all()):
            continue
        if both:
            up, down = res.amplitude_m[a, res.directions.index("up")], res.amplitude_m[a, res.directions.index("down")]
            if any(abs(up[j] - down[j]) > BISTABLE_FRACTION * max(up[j], down[j], 1e-300) for j in (j0, j1)):
                out.append(jmp)
        elif model is not None:
            if jmp.current_rms_A not in folds:
                folds[jmp.current_rms_A] = _folds(model, jmp.current_rms_A, res.frequency_Hz)
            lo, hi = sorted((jmp.frequency_from_Hz, jmp.frequency_to_Hz))
            if any(lo <= f.frequency_Hz <= hi and f.jump_sweep == jmp.sweep for f in folds[jmp.current_rms_A]):
                out.append(jmp)
    return out


def _folds(model, current_rms_A: float, frequency_Hz) -> list:
    """Folds of the harmonic-balance response curve over the sweep's band (none when it does not solve)."""
    from resonator.hb import harmonic_balance

    curve = harmonic_balance(model, math.sqrt(2.0) * current_rms_A, float(frequency_Hz[0]), float(frequency_Hz[-1]))
    return list(curve.folds) if curve.status == "ok" else []


def _solver_kwargs(args) -> dict:
    names = ("tol", "max_cycles", "steps_per_period", "harmonics")
    given = {n: getattr(args, n) for n in names if getattr(args, n) is not None}
    if args.method == "hb" and given:
        flags = ", ".join("--" + n.replace("_", "-") for n in given)
        raise InputError(f"{flags}: settings of the time-domain method; harmonic balance (--method hb) uses its "
                         f"own fixed settings here; drop them or use --method time")
    if "max_cycles" in given:
        given["max_cycles"] = max(given["max_cycles"], 3)
    steps = given.get("steps_per_period", DEFAULT_STEPS_PER_PERIOD)
    if steps < 16 or steps % 2:
        raise InputError(f"--steps-per-period expected an even integer >= 16, got {steps}")
    if not given.get("harmonics", 1) <= steps // 2 - 1:
        raise InputError(f"--harmonics expected at most {steps // 2 - 1} with {steps} steps per period, "
                         f"got {given['harmonics']}")
    if not given.get("tol", 0.5) < 1:
        raise InputError(f"--tol expected a tolerance in (0, 1), got {given['tol']:g}")
    return given


def _time_domain_verdict(model, f, levels, direction, progress) -> None:
    """Where harmonic balance failed or left the table, the time engine's error (the same words as
    ``--method time``), raised; nothing when the time engine finds the motion inside the table."""
    from resonator.steady import sweep

    for level in levels:
        with progress.step(f"time-domain check of the harmonic-balance failure at {level * 1e3:.4g} mA"):
            try:
                sweep(model, f, [level], direction)
            except InputError as exc:
                raise InputError(f"{exc} (harmonic balance stopped there too)") from None


def _hb_sweep(model, f, args, progress):
    from resonator.steady import sweep_hb_result

    try:
        res = sweep_hb_result(model, f, args.current_rms, args.direction)
    except InputError as exc:
        _time_domain_verdict(model, f, args.current_rms, args.direction, progress)
        raise exc from None
    unsolved = [level for a, level in enumerate(res.current_rms_A) if not res.converged[a].all()]
    if unsolved:
        _time_domain_verdict(model, f, unsolved, args.direction, progress)
    return res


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


def _csv_text(res) -> str:
    lines = [",".join(CSV_COLUMNS)]
    for f, i, amp, name, ph, off, ok in _rows(res):
        lines.append(f"{f:.10g},{i:.10g},{amp:.10e},{name},{ph:.10f},{off:.10e},{'true' if ok else 'false'}")
    return "\n".join(lines) + "\n"


def _json_text(res, jumps) -> str:
    def num(x):
        return None if not math.isfinite(x) else x

    doc = {
        "method": res.method,
        "status": res.status,
        "message": res.message,
        "rows": [dict(zip(CSV_COLUMNS, (f, i, num(amp), name, num(ph), num(off), ok)))
                 for f, i, amp, name, ph, off, ok in _rows(res)],
        "jumps": [j.__dict__ for j in jumps],
    }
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

    from fwnav._plausibility import check_current, check_motion
    from resonator.steady import sweep

    out = check_output(args.out, "--out", OUT_SUFFIXES, input_paths(args))
    plot = check_output(args.plot, "--plot", FIGURE_SUFFIXES, input_paths(args))
    if args.points < 2:
        raise InputError(f"--points expected an integer >= 2, got {args.points}")
    if not args.f_start < args.f_stop:
        raise InputError(f"--f-start/--f-stop expected F1 < F2, got {args.f_start:g} and {args.f_stop:g}")
    kwargs = _solver_kwargs(args)
    progress = progress_of(args)
    device, model = build_model(args, progress)
    for level in args.current_rms:
        check_current(device, model, level, "--current-rms")
    f = np.linspace(args.f_start, args.f_stop, args.points)
    with progress.step(f"{args.method} sweep ({len(args.current_rms)} level(s) x {args.points} frequencies)"), \
            cli_advice():
        if args.method == "time":
            res = sweep(model, f, args.current_rms, args.direction, **kwargs)
        else:
            res = _hb_sweep(model, f, args, progress)
    jumps = evidenced_jumps(res, model)
    for a, level in enumerate(res.current_rms_A):
        for d, name in enumerate(res.directions):
            ok = res.converged[a, d]
            if not ok.any():
                print(f"{level * 1e3:8.3f} mA rms {name:>4}: no converged point")
                continue
            amp = np.where(ok, res.amplitude_m[a, d], -np.inf)
            j = int(np.argmax(amp))
            print(f"{level * 1e3:8.3f} mA rms {name:>4}: peak {res.amplitude_m[a, d, j]:.4e} m at "
                  f"{res.frequency_Hz[j]:.2f} Hz" + ("" if ok.all() else f" ({int((~ok).sum())} unconverged)"))
        amp = np.where(res.converged[a], res.amplitude_m[a], -np.inf)
        if np.isfinite(amp.max()):
            d, j = np.unravel_index(int(np.argmax(amp)), amp.shape)
            check_motion(device, model, float(amp[d, j]), level, float(res.frequency_Hz[j]))
    for jmp in jumps:
        print(f"jump ({jmp.sweep}, {jmp.current_rms_A * 1e3:.3g} mA): {jmp.frequency_from_Hz:.2f} -> "
              f"{jmp.frequency_to_Hz:.2f} Hz, {jmp.amplitude_from_m:.3e} -> {jmp.amplitude_to_m:.3e} m")
    n_bad = int(np.count_nonzero(~res.converged))
    if n_bad:
        advice = ("raise --max-cycles (or loosen --tol)" if args.method == "time"
                  else "try --method time, a finer grid, or a smaller drive")
        log.warning("warning: %d of %d points did not converge and are written as NaN; %s",
                    n_bad, res.converged.size, advice)
        log.debug("%s", res.message)
    else:
        log.info("%s", res.message)
    if out is not None:
        text = _json_text(res, jumps) if out.suffix.lower() == ".json" else _csv_text(res)
        print(f"wrote {write_text('--out', out, text)}")
    if plot is not None:
        print(f"wrote {write_figure('--plot', plot, _figure(res, jumps))}")
    if n_bad and not args.allow_unconverged:
        return EXIT_UNCONVERGED
    return 0
