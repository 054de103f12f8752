"""Edge: the numba kernels, compiled once per machine and up front, with one line that says so.

numba compiles a kernel on its first call and keeps the machine code in its cache (``__pycache__``
beside the source, or ``$NUMBA_CACHE_DIR``, or numba's user-wide folder when the package folder is
read-only); later processes load it in milliseconds. A command names the groups of kernels it runs
(:data:`GROUPS`); :func:`ensure_compiled` looks in the cache for each group's entry kernels and,
when one is missing, says "compiling the solvers for this machine (once, about N s)" and compiles
the group by running the library's own API on a tiny problem (so the types are the command's).
That happens before the real work and before any worker process starts (Dask workers of
``fwnav design``, the forked fits of ``diagnose``, pytest-xdist workers), so the workers load the
kernels instead of each compiling them again.

``python -m fwnav._jit GROUP ...`` compiles groups in a fresh process (the test session runs two
of these side by side before its workers start).
"""

from __future__ import annotations

import importlib
import logging
import os
import sys
import time
import warnings
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Sequence

__all__ = ["GROUPS", "COMMAND_GROUPS", "MESSAGE", "missing", "with_csv", "compile_groups", "compile_in_processes",
           "ensure_compiled", "compile_seconds", "expected_seconds", "split"]

log = logging.getLogger(__name__)

MESSAGE = "compiling the solvers for this machine (once, about {seconds:.0f} s)"


@dataclass(frozen=True)
class Group:
    """Kernels one job compiles.

    Parameters
    ----------
    entries : tuple of (module, name)
        The dispatchers the library calls from Python for this job (their callees are compiled into
        them and cached with them).
    compile_s : float
        Cold compile time of the group, s: numba's compile time for it alone in a fresh process,
        from the groups table of ``benchmarks/bench_cold_start.py`` (2-core machine at load 1,
        2026-12-23; ``emfield`` 2026-12-24; docs/benchmarks.md); a group that runs after another
        (:data:`AFTER`) is measured in that one's process. Only for the "about N s" and the balance
        of :func:`split`.
    warm : str
        Name of the function of this module that compiles the group on a tiny problem.
    """

    entries: tuple[tuple[str, str], ...]
    compile_s: float
    warm: str


GROUPS: dict[str, Group] = {
    "hb": Group((("resonator._hb.sweep_kernels", "hb_sweep"), ("resonator._hb.aft_kernels", "trig_tables"),
                 ("resonator.force_kernels", "gain"), ("resonator.force_kernels", "table_range")), 35.0, "_warm_hb"),
    # the HB sweep's time-domain fallback, compiled on the first sweep that needs it (rare: a jump
    # that neither Newton nor the arclength landing places); the test session compiles it up front
    "hb-fallback": Group((("resonator._hb.sweep_kernels", "td_attractor"),), 4.5, "_warm_hb_fallback"),
    "time": Group((("resonator._sweep_kernels", "sweep_parallel"), ("resonator.force_kernels", "accel_kind_of"),
                   ("resonator._integrator_kernels", "steps_per_period_for")), 7.0, "_warm_time"),
    "rk4": Group((("resonator._integrator_kernels", "integrate_rk4"), ("resonator._integrator_kernels", "coil_outputs"),
                  ("resonator.force_kernels", "gain_array"), ("resonator._integrator_kernels", "steps_per_period_with"),
                  ("resonator.force_kernels", "internal_force")), 6.0, "_warm_rk4"),
    "dopri5": Group((("resonator._integrator_kernels", "integrate_dopri5"), ("resonator._integrator_kernels", "coil_outputs"),
                     ("resonator.force_kernels", "gain_array"), ("resonator._integrator_kernels", "steps_per_period_with")),
                    4.0, "_warm_dopri5"),
    "diagnose": Group((("resonator.diagnosis.sweeps._describing", "implicit_residuals"),
                       ("resonator.diagnosis.sweeps._describing", "jump_residuals"),
                       ("resonator.diagnosis.sweeps._model", "_free_decay_extrema"),
                       ("resonator.diagnosis.sweeps._branch_kernels", "response_curve"),
                       ("resonator.diagnosis.sweeps._branch_kernels", "nearest_stable")), 4.5, "_warm_diagnose"),
    "design": Group((("emfield.designs_kernels", "designs_kem"),), 7.0, "_warm_design"),
    "csv": Group((("resonator._csv_kernels", "float_cells"), ("resonator._csv_kernels", "join_cells")), 2.0,
                 "_warm_csv"),
    # the k_em table's interpolation, its point check on load (emfield.cache) and the coil's inductance
    "emfield": Group((("emfield.loop_kernels", "winding_kem"), ("emfield.interp_kernels", "kem_interp_array"),
                      ("emfield.interp_kernels", "kem_interp_slope_array"), ("emfield.interp_kernels", "kem_interp"),
                      ("emfield._sheet_kernels", "sheet_flux_and_dbr_dz"),
                      ("emfield._elliptic_kernels", "loop_mutual_per_mu0_array")), 4.0, "_warm_emfield"),
    # the time-series identification (diagnose on a driven record)
    "timeseries": Group((("resonator.diagnosis.timeseries._kernels", "simulate_sampled"),
                         ("resonator.diagnosis.timeseries._kernels", "jacobian_fd"),
                         ("resonator.diagnosis.timeseries._kernels", "input_on_substeps")), 3.0, "_warm_timeseries"),
    # resonator.hb.harmonic_balance: pseudo-arclength continuation with Hill stability; compiled after
    # "hb" (AFTER), whose Newton and AFT kernels it links (alone, in a fresh process, it took 49 s)
    "hb-continuation": Group((("resonator._hb.continuation_kernels", "hb_continuation"),
                              ("resonator._hb.newton_kernels", "hill_matrices")), 3.5, "_warm_hb_continuation"),
}

# The groups each command runs (the kernels it would otherwise compile on its first call).
COMMAND_GROUPS: dict[str, tuple[str, ...]] = {
    "reproduce": ("hb", "time", "rk4", "dopri5", "diagnose", "emfield"),
    "sweep-hb": ("hb",),
    "sweep-time": ("time",),
    "simulate-rk4": ("rk4",),
    "simulate-dopri5": ("dopri5",),
    "efficiency-current": ("time", "rk4"),   # resonator.power_ledger: a settling sweep, then RK4
    "efficiency-voltage": ("dopri5",),       # the voltage-drive ledger integrates with DOPRI5
    # sweeps are scored on the response branches; the HB solver compiles only for a k_em(z) drive
    "diagnose": ("diagnose",),
    "design": ("design", "time", "rk4", "emfield"),   # the re-check is a power ledger on the best design's table
}


def _dispatcher(module: str, name: str):
    return getattr(importlib.import_module(module), name)


def _in_cache(dispatcher) -> bool:
    """Whether numba's cache holds a compiled version of ``dispatcher`` for this machine and source.

    Reads numba's own index (the key is the signature, this CPU's codegen tuple and the source
    hash); any failure reads as "not cached", which costs a warm-up but never a wrong answer."""
    if dispatcher.signatures:          # already compiled or loaded in this process
        return True
    try:
        cache = dispatcher._cache
        index = cache._cache_file._load_index()
        codegen = dispatcher.targetctx.codegen()
        return any(key == cache._index_key(key[0], codegen) for key in index)
    except Exception:  # noqa: BLE001 - a private numba API that may change: fall back to compiling
        return False


def with_csv(groups: Sequence[str], out) -> tuple[str, ...]:
    """``groups`` and, when the command writes ``out`` as CSV, the CSV writer's kernels."""
    return (*groups, "csv") if out is not None and str(out).lower().endswith(".csv") else tuple(groups)


def missing(groups: Sequence[str]) -> list[str]:
    """The groups with an entry kernel that numba's cache does not hold."""
    return [g for g in groups if not all(_in_cache(_dispatcher(*e)) for e in GROUPS[g].entries)]


def compile_seconds(groups: Sequence[str]) -> float:
    """Cold compile time of these groups on the quiet reference machine, s (:attr:`Group.compile_s`)."""
    return float(sum(GROUPS[g].compile_s for g in groups))


def expected_seconds(lists: Sequence[Sequence[str]]) -> float:
    """Wall time to expect for compiling these lists side by side, s: the longest list, stretched
    by the machine's load (other processes take a share of every core)."""
    try:
        stretch = max(1.0, os.getloadavg()[0] / (os.cpu_count() or 1))
    except OSError:             # no load average on this platform
        stretch = 1.0
    return stretch * max(compile_seconds(lst) for lst in lists)


# --- warm-ups: the library's API on a tiny problem ------------------------------------------------

def _warm_model():
    """The paper prototype's mechanics with constant coupling: the kernels' argument types are those
    of any model (one packed float64 parameter array), and no k_em table is built for it."""
    from emfield import paper_prototype
    from resonator.model import Model

    mech = paper_prototype().mechanics
    return Model(mass_kg=mech.mass_kg, stiffness_N_per_m=mech.stiffness_N_per_m,
                 damping_N_s_per_m=mech.damping_N_s_per_m, cubic_stiffness_N_per_m3=mech.cubic_stiffness_N_per_m3,
                 coupling="constant", kem_rest_N_per_A=1.0, resistance_ohm=1.0)


def _level_A(model) -> float:
    """A drive of about a µm of motion at resonance."""
    return 1e-6 * model.stiffness_N_per_m / max(model.quality_factor, 1.0) / abs(model.kem_rest_N_per_A)


def _warm_hb(model) -> None:
    import numpy as np

    from resonator.steady import sweep

    f1 = model.natural_frequency_Hz
    sweep(model, np.linspace(0.95 * f1, 1.05 * f1, 3), [_level_A(model)], "both", method="hb")


def _warm_hb_fallback(model) -> None:
    import numpy as np

    from resonator.hb import sweep_packed
    from resonator.model import Model

    # a softening spring whose up-sweep jump only the time-domain fallback lands (tests/resonator/test_hb.py)
    soft = Model(mass_kg=6.78e-6, stiffness_N_per_m=19.1, damping_N_s_per_m=0.00085, kem_rest_N_per_A=0.004,
                 cubic_stiffness_N_per_m3=-126e6)
    sweep_packed(soft.pack(), 0.1, np.linspace(200.0, 350.0, 121), "up")


def _warm_time(model) -> None:
    import numpy as np

    from resonator.steady import sweep

    f1 = model.natural_frequency_Hz
    sweep(model, np.linspace(0.95 * f1, 1.05 * f1, 2), [_level_A(model)], "both", method="time", max_cycles=4)


def _warm_rk4(model) -> None:
    from resonator.power import power_ledger

    # the ledger (unsettled, one cycle) runs simulate(method="rk4") and each element's force
    power_ledger(model, _level_A(model), model.natural_frequency_Hz, cycles=1, settle=False)


def _warm_dopri5(model) -> None:
    from resonator.drive import CurrentSine
    from resonator.simulate import simulate

    f1 = model.natural_frequency_Hz
    simulate(model, CurrentSine(current_rms_A=_level_A(model), frequency_Hz=f1), 2.0 / f1, method="dopri5")


def _warm_diagnose(model) -> None:
    from importlib.resources import files

    from resonator.diagnosis.diagnose import diagnose
    from resonator.diagnosis.measured import read_measured_set

    example = files("fwnav") / "data" / "example"
    data = read_measured_set([example / "sweeps.csv", example / "ringdown.csv"])
    # one candidate compiles every kernel of the full diagnosis (the candidates differ in which
    # parameters are free, not in the kernels' types) in a tenth of its time
    with _environ("FWNAV_WORKERS", "1"):   # compile here, not in forked workers
        diagnose(data, None, effects=["cubic_stiffness"], pairs=False)


def _warm_csv(model) -> None:
    import numpy as np

    from resonator.csvwriter import csv_text

    csv_text({"x_m": np.array([1.0, np.nan]), "sweep": ["up", "down"]}, {"x_m": "%.10e"}, nan="nan")


def _warm_design(model) -> None:
    import numpy as np

    from fwnav.design.run import _evaluate_chunk
    from fwnav.design.space import load_space

    _evaluate_chunk(load_space(None), np.arange(2, dtype=np.int64))


def _warm_emfield(model) -> None:
    import numpy as np

    from emfield import paper_prototype
    from emfield.coupling import compute_coupling
    from emfield.geometry import cross_section_rule
    from emfield.inductance import inductance_report
    from emfield.interp_kernels import kem_interp, kem_interp_array, kem_interp_slope_array
    from emfield.loop_kernels import winding_kem

    # the argument types of emfield.cache's point check (per_turn: the closed form; the sliding
    # average: a coupling point), of KemTable.kem_at / slope_at and of the coil's inductance
    device, rule = paper_prototype(), cross_section_rule(1)
    m, c = device.magnet, device.coil
    winding_kem(np.array([0.0]), m.radius_m, m.height_m, m.polarization_T, c.first_turn_radius_m, c.pitch_m,
                c.turns_per_layer, c.layers, c.wire_radius_m, rule.dx, rule.dy, rule.weight)
    for s_m in ([0.0], [0.0, 1e-4]):     # one offset passes numba a read-only view, more a copy
        compute_coupling(device, s_m, "sliding_average", 1)
    inductance_report(c, 1.0, 100.0)
    # a 5-point table on [-1, 1] mm: numba compiles a version per writable/read-only array, and a
    # table is writable as built, read-only as loaded from the cache (as is a query that is its grid)
    def frozen(a):
        a.flags.writeable = False
        return a

    built, loaded = (np.ones(5), np.zeros(5)), (frozen(np.ones(5)), frozen(np.zeros(5)))
    for query in (np.zeros(1), frozen(np.zeros(1))):
        for kem, dkem in (built, loaded):
            for kernel in (kem_interp_array, kem_interp_slope_array):
                kernel(query, -1e-3, 5e-4, kem, dkem)
    kem_interp(0.0, -1e-3, 5e-4, *loaded)      # one position: the diagnosis's drive sign


def _warm_timeseries(model) -> None:
    import numpy as np

    from resonator.diagnosis.timeseries import fit_timeseries

    # the steady response of a 20 Hz, Q = 20 oscillator (1 g) to two tones, sampled at 1 kHz: fits of
    # a few iterations
    m, f0, q = 1e-3, 20.0, 20.0
    k, c = m * (2 * np.pi * f0) ** 2, m * 2 * np.pi * f0 / q
    t = np.arange(400) / 1000.0
    u, y = np.zeros_like(t), np.zeros_like(t)
    for f, a in ((18.0, 1e-3), (23.0, 5e-4)):
        w = 2 * np.pi * f
        h = 1.0 / (k - m * w * w + 1j * c * w)
        u += a * np.sin(w * t)
        y += a * abs(h) * np.sin(w * t + np.angle(h))
    for interpolation in ("band_limited", "linear"):   # the sampled-input kernel serves all but the first
        fit_timeseries(t, u, y, max_nfev=3, input_interpolation=interpolation)


def _warm_hb_continuation(model) -> None:
    from resonator.hb import harmonic_balance

    f1 = model.natural_frequency_Hz
    harmonic_balance(model, _level_A(model), 0.99 * f1, 1.01 * f1, max_points=5)


@contextmanager
def _environ(name: str, value: str):
    old = os.environ.get(name)
    os.environ[name] = value
    try:
        yield
    finally:
        if old is None:
            os.environ.pop(name, None)
        else:
            os.environ[name] = old


def compile_groups(groups: Sequence[str]) -> float:
    """Compile (or load from the cache) the groups' kernels; returns the wall time, s."""
    t0 = time.perf_counter()
    # the warm-up problems are not the user's: their log lines and warnings would only mislead
    logging.disable(logging.WARNING)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            model = _warm_model()
            for g in groups:
                globals()[GROUPS[g].warm](model)
    finally:
        logging.disable(logging.NOTSET)
    return time.perf_counter() - t0


# A group whose warm-up also runs another group's kernels, or shares most of its callees with it:
# compiled in the same process, after it (the fallback's warm-up is an HB sweep that needs it; the
# continuation links the same Newton and AFT kernels, which a fresh process would compile again).
AFTER: dict[str, str] = {"hb-fallback": "hb", "hb-continuation": "hb"}


def split(groups: Sequence[str], n: int) -> list[list[str]]:
    """The groups in at most ``n`` lists of about equal compile time (longest first into the lightest
    list), a group in the list of the one it runs after (:data:`AFTER`)."""
    groups = list(groups)
    chains = [[g, *(d for d in groups if AFTER.get(d) == g)] for g in groups if AFTER.get(g) not in groups]
    lists: list[list[str]] = [[] for _ in range(max(1, n))]
    for chain in sorted(chains, key=lambda c: -compile_seconds(c)):
        min(lists, key=compile_seconds).extend(chain)
    return [lst for lst in lists if lst]


def compile_in_processes(groups: Sequence[str], processes: int | None = None) -> list[list[str]]:
    """Compile the groups in fresh processes side by side (``python -m fwnav._jit``, one per core by
    default): numba compiles under one lock per process, so this is the only way to use the cores.
    Each process writes numba's shared cache; returns the lists of groups whose process failed."""
    import subprocess

    lists = split(groups, processes or os.cpu_count() or 1)
    procs = [subprocess.Popen([sys.executable, "-m", "fwnav._jit", *lst], stdin=subprocess.DEVNULL,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL) for lst in lists]
    try:
        return [lst for lst, proc in zip(lists, procs) if proc.wait() != 0]
    except BaseException:   # Ctrl-C while waiting: the compilers stop with the command
        for proc in procs:
            proc.kill()
            proc.wait()
        raise


def ensure_compiled(groups: Sequence[str], progress=None) -> bool:
    """Before a command's work: compile the groups whose kernels are not cached, saying so once.

    ``progress`` (a :class:`fwnav.progress.Progress`, default one on stderr) prints the message and
    shows the compile as a phase of the command. Returns whether it compiled."""
    cold = missing(groups)
    if not cold:
        return False
    if progress is None:
        from fwnav.progress import Progress

        progress = Progress()
    lists = split(cold, os.cpu_count() or 1)
    progress.info(MESSAGE.format(seconds=expected_seconds(lists)))
    with progress.step("compiling the solvers"):
        if len(lists) == 1:
            compile_groups(cold)
        else:
            for failed in compile_in_processes(cold):
                log.debug("compiling %s in a separate process failed; compiling here", failed)
                compile_groups(failed)   # the error, if there is one, shows here
    return True


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m fwnav._jit GROUP ...``: compile the groups in this process (exit 2 on a bad name)."""
    names = list(sys.argv[1:] if argv is None else argv)
    unknown = [n for n in names if n not in GROUPS]
    if unknown or not names:
        print(f"fwnav._jit: expected group names among {sorted(GROUPS)}, got {names}", file=sys.stderr)
        return 2
    compile_groups(missing(names))
    return 0


if __name__ == "__main__":
    sys.exit(main())
