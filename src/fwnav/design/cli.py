"""Edge: the `fwnav design` subcommand (``add_parser(subparsers)``, ``run(args) -> int``).

The dispatcher registers it with ``add_parser(sub)``; the parser's ``func`` is :func:`run`.
Bad input raises :class:`~emfield.errors.InputError` (the dispatcher's exit 2).
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["add_parser", "run"]


def add_parser(subparsers):
    """Add the ``design`` subparser; returns it."""
    from fwnav.commands._common import add_verbosity_arguments
    from fwnav.commands._out import deprecated_flag
    from fwnav.design.run import SMALL_MACHINE_CORES, SMALL_SPACE_DESIGNS

    p = subparsers.add_parser(
        "design", help="search magnet and coil designs for efficiency and mass (Pareto front)",
        description="Evaluate a design space (SPACE.toml; default: a bundled space of ~18 000 designs around the "
                    "paper prototype) with the closed-form coupling, in this process or on a Dask cluster, and "
                    "write designs.csv, pareto.csv, best.toml, figures and design.html to DIR. The baseline of the "
                    "comparison (and of 'what changed') is the paper prototype, or your --device. An interrupted "
                    "run resumes from DIR/chunks.",
        epilog="example: fwnav design --device my.toml --out design_out/   |   fwnav design space.toml --out d/ "
               "--search nsga2 --scheduler tcp://host:8786")
    p.add_argument("space", nargs="?", default=None, metavar="SPACE.toml",
                   help="design space (default: the bundled space around the paper prototype)")
    p.add_argument("--device", metavar="FILE", default=None,
                   help="your device TOML: the baseline evaluated as a design and compared with the best one "
                        "(default: the paper prototype)")
    p.add_argument("--out", default="fwnav-design", metavar="DIR", help="output folder (default: fwnav-design; only "
                   "fwnav's own files there are replaced)")
    # --method is the solution method of a simulation or sweep; the search algorithm is --search
    p.add_argument("--search", choices=("grid", "nsga2"), default=None,
                   help="search algorithm: every design of the grid, or NSGA-II (default: the SPACE file's "
                        "[search] method, else grid)")
    deprecated_flag(p, "--method", "search", "--search", ("grid", "nsga2"))
    p.add_argument("--scheduler", metavar="ADDRESS", help="Dask scheduler address, e.g. tcp://host:8786 "
                   "(default: no scheduler; see --workers)")
    p.add_argument("--workers", type=int, metavar="N",
                   help=f"local Dask cluster of N processes; 0 = in this process (default: 0 on a machine of at "
                        f"most {SMALL_MACHINE_CORES} usable cores or for a space of at most "
                        f"{SMALL_SPACE_DESIGNS:,} designs, where starting workers costs more than it saves; else "
                        f"one per usable core)")
    p.add_argument("--dashboard", action="store_true",
                   help="start the Dask dashboard of the local cluster and print its address (default: none)")
    p.add_argument("--fresh", action="store_true", help="discard stored chunks of DIR and start over")
    p.add_argument("--no-recheck", action="store_true", help="skip the time-domain re-check of best.toml")
    add_verbosity_arguments(p)
    p.set_defaults(func=run)
    return p


# What a run writes into DIR: the results (moved in at the end, replacing only fwnav's own files) and
# the resumable store (written in place while the work runs, named in the manifest first).
RESULT_FILES = ("designs.csv", "pareto.csv", "best.toml", "pareto.png", "eta_map.png", "kem.png", "design.html")
COMMAND = "design"


def run(args) -> int:
    from emfield import load_device
    from fwnav._interrupt import deferred_interrupt
    from fwnav._jit import COMMAND_GROUPS, ensure_compiled
    from fwnav._outputs import check_output_folder, claim_outputs, owned_files
    from fwnav.commands._out import refuse_file_out
    from fwnav.design.run import CHUNK_DIR, MANIFEST
    from fwnav.design.search import search
    from fwnav.design.space import SpaceError, load_space
    from fwnav.progress import Progress

    store = (MANIFEST, CHUNK_DIR + "/")
    refuse_file_out(args.out, "--out", COMMAND, "designs.csv, pareto.csv, best.toml, figures, design.html")
    out = check_output_folder(args.out, "--out", (args.space, args.device), (*RESULT_FILES, MANIFEST, CHUNK_DIR))
    space = load_space(args.space)
    device = None if args.device is None else load_device(args.device).require("magnet", "coil")
    if args.workers is not None and args.workers < 0:
        raise SpaceError(f"--workers: expected an integer >= 0, got {args.workers}")
    if args.dashboard and (args.scheduler is not None or args.workers == 0):
        raise SpaceError("--dashboard: the dashboard is the local cluster's; give --workers N >= 1 without "
                         "--scheduler (a remote scheduler serves its own)")
    if args.fresh and out.is_dir():
        _discard_store(out, owned_files("--out", out), CHUNK_DIR, MANIFEST)
    claim_outputs("--out", out, COMMAND, store)
    quiet = bool(getattr(args, "quiet", False))
    progress = Progress(quiet=quiet, verbose=bool(getattr(args, "verbose", False)))
    progress.info(f"design space {space.source}: {space.size} designs, varied: {', '.join(space.varied) or 'none'}")
    # before any Dask worker starts: each of them then loads the kernels from the cache
    ensure_compiled(COMMAND_GROUPS["design"], progress)
    # Ctrl-C is recorded and taken between kernel calls (inside a numba dispatcher it becomes a
    # SystemError) and between Dask results: never lost, never a distributed traceback (exit 130).
    with deferred_interrupt():
        result = search(space, out, args.search, args.scheduler, args.workers, progress=not quiet, quiet=quiet,
                        dashboard=args.dashboard)
    with deferred_interrupt():
        return _outputs(args, space, out, store, result, device, quiet)


def _outputs(args, space, out: Path, store: tuple[str, str], result, device=None, quiet: bool = False) -> int:
    from emfield.units import format_quantity
    from fwnav._interrupt import check_interrupt
    from fwnav._outputs import output_folder, writing
    from fwnav.design.outputs import choose_best, write_best_toml, write_figures, write_html, write_tables
    from fwnav.design.recheck import recheck
    from fwnav.design.run import CHUNK_DIR

    # a resumed run computes nothing: no rate to print (not "nan designs/s")
    rate = (f" ({result.evaluated / result.elapsed_s:.0f} designs/s)"
            if result.evaluated and result.elapsed_s > 0 else "")
    print(f"{result.message}; {result.evaluated} computed{rate}, "
          f"{result.reused} reused from {out / CHUNK_DIR}")
    with output_folder("--out", out, COMMAND, keep=store) as stage, writing("--out", out):
        written = write_tables(result, stage)
        chosen = choose_best(result, space, device, args.device)
        proto = chosen.prototype.columns
        print(f"{chosen.baseline_name} as a design: eta_e {proto['eta_e'][0]:.2%}, actuator "
              f"{proto['actuator_mass_kg'][0] * 1e6:.2f} mg, input power {format_quantity(proto['input_power_W'][0], 'W')} "
              f"({proto['reason'][0] or 'feasible'})")
        check = None
        if chosen.status == "ok":
            b = {k: v[0] for k, v in chosen.best.columns.items()}
            print(f"best: eta_e {b['eta_e']:.2%}, actuator {b['actuator_mass_kg'] * 1e6:.2f} mg, input power "
                  f"{format_quantity(b['input_power_W'], 'W')}, {b['material']} {int(b['turns'])} turns "
                  f"({int(b['layers'])} layers) of {format_quantity(b['wire_radius_m'], 'm')} wire")
            written.append(write_best_toml(chosen, space, stage))
            if not args.no_recheck:
                check = recheck(stage / "best.toml", b, space.target.frequency_Hz, space.target.amplitude_m,
                                space.search.quadrature)
                check_interrupt()
                print(f"re-check (time domain, k_em(z) table): eta_e {check.eta_e_simulated:.2%} vs estimate "
                      f"{check.eta_e_estimate:.2%}; input power {format_quantity(check.input_power_simulated_W, 'W')} vs "
                      f"{format_quantity(check.input_power_estimate_W, 'W')}")
        else:
            print(chosen.message)
        figures = write_figures(result, chosen, space, stage)
        written += figures
        written.append(write_html(result, chosen, space, stage, figures, check))
        written = [out / Path(p).relative_to(stage) for p in written]
        check_interrupt()   # before the results are moved in: an interrupted run leaves DIR as it was
    if quiet:   # -q: one line for the files (the whole run stays within 5 lines)
        print(f"wrote {len(written)} files to {out}: {', '.join(p.name for p in written)}")
    else:
        for path in written:
            print(f"wrote {path}")
    return 0


def _discard_store(out: Path, owned: set[str], chunk_dir: str, manifest: str) -> None:
    """--fresh: remove the stored chunks and run manifest, when fwnav's manifest names them as its own."""
    from fwnav._outputs import writing

    with writing("--out", out):
        if chunk_dir + "/" in owned and (out / chunk_dir).is_dir():
            for p in [*(out / chunk_dir).glob("chunk_*.csv"), *(out / chunk_dir).glob("*.tmp")]:
                p.unlink()
            try:
                (out / chunk_dir).rmdir()
            except OSError:
                pass                # a file of the user's in chunks/ keeps the folder
        if manifest in owned:
            (out / manifest).unlink(missing_ok=True)
