"""Edge (private): argument setup and model building shared by the subcommands.

One style everywhere: the device is ``--device FILE`` (the positional DEVICE.toml of earlier
versions is still accepted, hidden from the help), ``-q``/``-v`` work before or after the
subcommand, ``--coupling`` has one default, and every option has help text with its default.
"""

from __future__ import annotations

import argparse
import json
import math
import re
from contextlib import contextmanager

from emfield.errors import InputError

__all__ = ["NEGATIVE_NUMBER", "EXIT_USAGE", "COUPLING_DEFAULT", "add_device_argument", "add_model_arguments",
           "add_verbosity_arguments", "finish_parser", "one_line_errors", "unknown_flag_message", "build_model", "device_path",
           "positive_float", "positive_int", "progress_of", "input_paths", "cli_advice"]

EXIT_USAGE = 2  # same code as an InputError (fwnav.cli.EXIT_INPUT)
COUPLING_DEFAULT = "table"

# argparse only takes "-3" / "-.5" as negative numbers; let "-5e8" (a softening k_nl) be a value too.
NEGATIVE_NUMBER = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$")



def positive_float(text: str) -> float:
    """argparse type: a finite number > 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"expected a number > 0, got {text!r}")
    return value


def positive_int(text: str) -> int:
    """argparse type: an integer >= 1 (``1e3`` is accepted when it is a whole number)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if not (math.isfinite(value) and value >= 1 and value == int(value)):
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {text!r}")
    return int(value)


def add_device_argument(p, positional_alias: bool = True) -> None:
    """``--device FILE`` (default: the built-in paper prototype); the old positional form still works."""
    p.add_argument("--device", metavar="FILE", default=None,
                   help="device TOML file (default: the built-in paper prototype)")
    if positional_alias:
        p.add_argument("device_positional", nargs="?", default=None, metavar="DEVICE.toml", help=argparse.SUPPRESS)


def device_path(args) -> str | None:
    """The device file from ``--device`` or the positional alias; both given is an error."""
    flag = getattr(args, "device", None)
    pos = getattr(args, "device_positional", None)
    if flag is not None and pos is not None and flag != pos:
        raise InputError(f"two device files given ({pos} and --device {flag}); give one")
    return flag if flag is not None else pos


def add_model_arguments(p) -> None:
    """--coupling, --cubic-stiffness, --table, --z-range and --cache-dir: what :func:`build_model` reads."""
    p.add_argument("--coupling", choices=("table", "constant"), default=COUPLING_DEFAULT,
                   help="k_em(rest + z) from the k_em table, or the paper's constant k_em at rest "
                        "(default: %(default)s)")
    p.add_argument("--cubic-stiffness", type=float, metavar="KNL",
                   help="override the device's cubic stiffness k_nl, N/m³ (default: the device's value)")
    p.add_argument("--table", metavar="FILE.h5",
                   help="use this k_em table file (from `fwnav table build`) instead of the cached default")
    p.add_argument("--z-range", type=float, nargs=2, metavar=("ZMIN", "ZMAX"),
                   help="range of the k_em table, s in metres, e.g. -6e-3 6e-3 (default: the table's default)")
    p.add_argument("--cache-dir", metavar="DIR",
                   help="k_em table cache folder (default: $FWNAV_CACHE, else <repo>/cache)")


def add_verbosity_arguments(p) -> None:
    """-q/-v after the subcommand; SUPPRESS keeps the values given before it (``fwnav -q sweep``)."""
    p.add_argument("-q", "--quiet", action="store_true", default=argparse.SUPPRESS,
                   help="print only results and errors")
    p.add_argument("-v", "--verbose", action="store_true", default=argparse.SUPPRESS,
                   help="print debugging detail and every step")


def unknown_flag_message(parser, flags: list[str]) -> str:
    """"unrecognized argument --metod; did you mean --method?": the closest option of ``parser`` (difflib)."""
    import difflib

    known = [o for a in parser._actions for o in a.option_strings if a.help is not argparse.SUPPRESS]
    first = flags[0].split("=", 1)[0]
    close = difflib.get_close_matches(first, known, n=1, cutoff=0.6)
    hint = f"; did you mean {close[0]}?" if close else ""
    return f"unrecognized argument{'s' if len(flags) > 1 else ''} {' '.join(flags)}{hint}"


def one_line_errors(p) -> None:
    """Usage errors of this parser as one line on stderr (exit 2), like an InputError, not the usage block."""
    def error(message: str):
        p.exit(EXIT_USAGE, f"{p.prog}: error: {message} (see {p.prog} --help)\n")

    p.error = error


def finish_parser(p, run) -> None:
    """Accept "-5e8" style negative values, -q/-v, one-line usage errors, and dispatch to ``run``."""
    p._negative_number_matcher = NEGATIVE_NUMBER
    add_verbosity_arguments(p)
    one_line_errors(p)
    p.set_defaults(func=run)


@contextmanager
def cli_advice(options: dict | None = None):
    """Add the options of this command to the library's advice to build a wider k_em table, and name
    the command's options (``options``: the library's phrase -> the option to name instead, e.g.
    ``{"method='dopri5'": "--method dopri5"}``) where the library's advice names its arguments."""
    try:
        yield
    except InputError as exc:
        text = str(exc)
        named = text
        for phrase, option in (options or {}).items():
            named = named.replace(phrase, option)
        if named != text:
            raise InputError(named) from None
        if "wider table" in text and "--table" not in text:
            raise InputError(f"{text} (here: --z-range ZMIN ZMAX in metres, or --table FILE.h5 from "
                             f"`fwnav table build --z-range ...`)") from None
        raise


def progress_of(args):
    """The :class:`fwnav.progress.Progress` of a command: stderr, silent with -q."""
    from fwnav.progress import Progress

    quiet = bool(getattr(args, "quiet", False))
    return Progress(quiet=quiet, verbose=bool(getattr(args, "verbose", False)) and not quiet)


def input_paths(args) -> tuple:
    """Input files of a command (device, table): an output path must not be one of them."""
    return tuple(p for p in (device_path(args), getattr(args, "table", None)) if p is not None)


def _table_for(device, args, progress):
    from emfield import get_table, read_table_file

    if getattr(args, "table", None) is not None and getattr(args, "z_range", None) is not None:
        raise InputError("--table and --z-range both given: a table file has its own range; give one")
    if getattr(args, "table", None) is not None:
        from pathlib import Path

        if not Path(args.table).is_file():
            raise InputError(f"--table {args.table}: no such file (build one with `fwnav table build --z-range ...`)")
        table = read_table_file(args.table)
        built_for = table.meta.get("geometry_json")
        if built_for is None or json.loads(built_for) != json.loads(device.geometry_json()):
            raise InputError(f"--table {args.table}: the table was built for another magnet/coil geometry than "
                             f"the device; build it with `fwnav table build --device <the device>`")
        return table
    kwargs = {}
    if getattr(args, "z_range", None) is not None:
        zmin, zmax = args.z_range
        if not (math.isfinite(zmin) and math.isfinite(zmax) and zmin < zmax):
            raise InputError(f"--z-range expected ZMIN < ZMAX in metres, got {zmin:g} {zmax:g}")
        kwargs["z_range_m"] = (zmin, zmax)
    with progress.step("k_em table"):
        return get_table(device, cache_dir=args.cache_dir, **kwargs)


def build_model(args, progress=None):
    """(Device, Model) from --device, --coupling, --cubic-stiffness, --table, --z-range and --cache-dir."""
    from emfield import load_device
    from resonator.model import Model

    progress = progress or progress_of(args)
    device = load_device(device_path(args))
    device.require("mechanics", "magnet", "coil")
    table = _table_for(device, args, progress)
    overrides = {}
    if args.cubic_stiffness is not None:
        overrides["cubic_stiffness_N_per_m3"] = args.cubic_stiffness
    return device, Model.from_device(device, table=table, coupling=args.coupling, **overrides)
