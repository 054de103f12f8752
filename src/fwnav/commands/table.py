"""Edge: `fwnav table build|show|list|clear`: the k_em(s) tables of emfield and their HDF5 cache."""

from __future__ import annotations

import json
import logging
import warnings
from pathlib import Path
from typing import Any

from emfield import (
    KemTable,
    clear_tables,
    coil_resistance_ohm,
    compare_methods,
    effective_resistance_ohm,
    get_table,
    list_tables,
    load_device,
    read_table_file,
    resolve_cache_dir,
)
from emfield.coupling import METHODS, SLIDING_RADII
from emfield.errors import InputError, TableWarning
from emfield.table import DEFAULT_QUADRATURE, MAX_BUILD_S
from fwnav._outputs import FIGURE_SUFFIXES
from fwnav.commands._out import add_deprecated_out_alias, add_out_argument, deprecated_flag, plan_outputs
from fwnav.commands._common import (add_device_argument, add_verbosity_arguments, device_path, finish_parser,
                                    one_line_errors, positive_int, progress_of)

__all__ = ["register", "run", "build_report"]

log = logging.getLogger(__name__)

BUILD_FOLDER_SET = ("kem.json", "kem.png")


def register(sub) -> None:
    p = sub.add_parser("table", help="build, show, list or clear k_em(z) tables",
                       description="k_em(s) tables (s = magnet centre minus coil centre) and their cache.",
                       epilog="example: fwnav table build --out kem.png")
    tsub = p.add_subparsers(dest="table_command", metavar="ACTION")
    tsub.required = True
    add_verbosity_arguments(p)
    one_line_errors(p)

    b = tsub.add_parser("build", help="build (or load from the cache) the table of a device",
                        epilog="example: fwnav table build --device my_device.toml --out kem.png --out kem.json")
    add_device_argument(b)
    # --method is the solution method of a simulation or sweep; the k_em model has its own name
    b.add_argument("--kem-model", choices=METHODS, default="per_turn",
                   help="k_em model: per-turn sum or the paper's sliding average (default: %(default)s)")
    deprecated_flag(b, "--method", "kem_model", "--kem-model", METHODS)
    b.add_argument("--sliding-radius", choices=SLIDING_RADII, default="inner",
                   help="R of the sliding average (the paper's: inner; default: %(default)s)")
    b.add_argument("--quadrature", type=int, default=DEFAULT_QUADRATURE,
                   help="wire cross-section quadrature order (1 = filament; default: %(default)s)")
    b.add_argument("--z-range", type=float, nargs=2, metavar=("ZMIN", "ZMAX"), default=None,
                   help="range of s in metres (default: ±(magnet height + coil height + 2 coil outer radii))")
    b.add_argument("--points", type=positive_int, default=None,
                   help="grid points (default: a step of at most 3 µm and 1/80 of the magnet-coil gap)")
    b.add_argument("--allow-long", action="store_true",
                   help=f"build even when the estimate exceeds {MAX_BUILD_S:g} s")
    add_out_argument(b, {".json": "the printed numbers and the path", ".png/.svg/.pdf": "a k_em(s) figure"},
                     BUILD_FOLDER_SET, ".json", "--out kem.png --out kem.json")
    add_deprecated_out_alias(b, "--plot", "FILE.png", "FILE.png")
    add_deprecated_out_alias(b, "--json", "FILE.json", "FILE.json")
    b.add_argument("--cache-dir", metavar="DIR", help="cache directory (default: $FWNAV_CACHE, else <repo>/cache)")
    finish_parser(b, run)  # "-3e-3" is a value too

    s = tsub.add_parser("show", help="print the metadata and summary of a table file",
                        epilog="example: fwnav table show cache/kem_0123456789abcdef0123.h5")
    s.add_argument("file", metavar="FILE", help="a table file (kem_*.h5)")
    add_out_argument(s, {".json": "the summary and the metadata"}, (), ".json", "--out table.json")
    add_deprecated_out_alias(s, "--json", "FILE.json", "FILE.json")
    finish_parser(s, run)

    li = tsub.add_parser("list", help="list the tables of the cache directory", epilog="example: fwnav table list")
    li.add_argument("--cache-dir", metavar="DIR", help="cache directory (default: $FWNAV_CACHE, else <repo>/cache)")
    finish_parser(li, run)

    c = tsub.add_parser("clear", help="remove the tables of the cache directory", epilog="example: fwnav table clear")
    c.add_argument("--cache-dir", metavar="DIR", help="cache directory (default: $FWNAV_CACHE, else <repo>/cache)")
    finish_parser(c, run)


def build_report(table: KemTable, device) -> dict[str, Any]:
    """Numbers printed by `fwnav table build`: path, peak, k_em at rest, R_b, paper-method deviation."""
    rest = device.mechanics.rest_offset_m if device.mechanics is not None else None
    out = table.summary(rest)
    out["path"] = str(table.path) if table.path is not None else None
    out["quadrature"] = table.meta.get("quadrature")
    coil = device.coil
    out["R_b_ohm"] = effective_resistance_ohm(coil)
    out["R_b_computed_ohm"] = coil_resistance_ohm(coil, "centre")
    out["R_b_paper_length_ohm"] = coil_resistance_ohm(coil, "inner")
    out["sliding_vs_per_turn_at_peak"] = table.meta.get("sliding_vs_per_turn_at_peak")
    if rest is not None:
        cmp = compare_methods(device, [rest], int(table.meta.get("quadrature", DEFAULT_QUADRATURE)))
        out["sliding_vs_per_turn_at_rest"] = float(cmp.relative_difference[0])
    return out


def _print_report(rep: dict[str, Any]) -> None:
    print(f"table:     {rep.get('path') or '(in memory only: not stored in the cache)'}")
    print(f"method:    {rep['method']} (quadrature {rep.get('quadrature')}), {rep['points']} points, "
          f"s = {rep['z_min_m'] * 1e3:g} .. {rep['z_max_m'] * 1e3:g} mm")
    where = " and ".join(f"s = {s * 1e3:+.4g} mm (k_em {k * 1e3:+.6g} mN/A)"
                         for s, k in zip(rep["peak_s_all_m"], rep["peak_kem_all_N_per_A"]))
    print(f"peak |k_em| = {rep['peak_abs_kem_N_per_A'] * 1e3:.6g} mN/A at {where}")
    if "kem_at_rest_N_per_A" in rep:
        print(f"k_em at rest (s = {rep['rest_offset_m'] * 1e3:.4g} mm) = {rep['kem_at_rest_N_per_A'] * 1e3:.6g} mN/A, "
              f"dk_em/ds = {rep['dkem_dz_at_rest_N_per_A_m']:.4g} N/(A m)")
    if "R_b_ohm" in rep:
        print(f"R_b = {rep['R_b_ohm'] * 1e3:.4g} mΩ (from wire: {rep['R_b_computed_ohm'] * 1e3:.4g} mΩ true radius, "
              f"{rep['R_b_paper_length_ohm'] * 1e3:.4g} mΩ with the paper's length)")
    dev = [f"{rep[k] * 100:+.2f} % at {w}" for k, w in (("sliding_vs_per_turn_at_rest", "rest"),
                                                        ("sliding_vs_per_turn_at_peak", "peak"))
           if rep.get(k) is not None]
    if dev:
        print("paper's sliding average (R = inner) vs per_turn: " + ", ".join(dev))
    for note in rep.get("warnings", ()):
        log.warning("warning: %s", note)   # stderr, like every other warning: stdout is the report


def _json_text(data: dict[str, Any]) -> str:
    return json.dumps(data, indent=2, sort_keys=True) + "\n"


def _plot(table: KemTable, rest_offset_m: float | None):
    from fwnav._figures import plot_kem

    label = f"k_em ({table.meta.get('method')})"
    rest = rest_offset_m if rest_offset_m is not None else float("nan")
    return plot_kem(table.z_m, {label: table.kem_N_per_A}, label, rest)


def run(args) -> int:
    action = args.table_command
    if action == "build":
        plan = plan_outputs(args, "table build", (".json", *FIGURE_SUFFIXES), BUILD_FOLDER_SET, ".json",
                            [device_path(args)])
        device = load_device(device_path(args)).require("magnet", "coil")
        with progress_of(args).step("k_em table"), warnings.catch_warnings():
            warnings.simplefilter("ignore", TableWarning)  # printed once below, with the report
            table = get_table(device, method=args.kem_model, quadrature=args.quadrature,
                              z_range_m=None if args.z_range is None else tuple(args.z_range),
                              points=args.points, cache_dir=args.cache_dir, sliding_radius=args.sliding_radius,
                              allow_long=args.allow_long)
        rep = build_report(table, device)
        _print_report(rep)
        for path in plan.write(lambda ext: _plot(table, rep.get("rest_offset_m")) if ext in FIGURE_SUFFIXES
                               else _json_text(rep)):
            print(f"wrote {path}")
        return 0
    if action == "show":
        plan = plan_outputs(args, "table show", (".json",), (), ".json", [args.file])
        if not Path(args.file).is_file():
            raise InputError(f"{args.file}: no such table file")
        table = read_table_file(args.file)
        rep = table.summary()
        rep["path"] = str(table.path)
        rep["quadrature"] = table.meta.get("quadrature")
        rep["sliding_vs_per_turn_at_peak"] = table.meta.get("sliding_vs_per_turn_at_peak")
        _print_report(rep)
        for key in ("geometry_json", "magpylib_version", "created_utc", "schema_version", "identity"):
            print(f"{key}: {table.meta.get(key)}")
        for path in plan.write(lambda ext: _json_text({**rep, "meta": table.meta})):
            print(f"wrote {path}")
        return 0
    if action == "list":
        d = resolve_cache_dir(args.cache_dir)
        entries = list_tables(d)
        print(f"cache directory: {d} ({len(entries)} table file(s))")
        for e in entries:
            if e.valid:
                m = e.meta
                print(f"  {e.path.name}  {m.get('method')} q={m.get('quadrature')} n={m.get('points')} "
                      f"s=[{m.get('z_min_m') * 1e3:g},{m.get('z_max_m') * 1e3:g}] mm  "
                      f"peak {m.get('peak_abs_kem_N_per_A', float('nan')) * 1e3:.4g} mN/A  {m.get('created_utc')}")
            else:
                print(f"  {e.path.name}  INVALID ({e.message}); it is rebuilt when next needed")
        return 0
    if action == "clear":
        d = resolve_cache_dir(args.cache_dir)
        n = clear_tables(d)
        print(f"removed {n} table file(s) from {d}")
        return 0
    raise InputError(f"unknown table action {action!r}")
