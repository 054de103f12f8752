"""Private argument setup and model building shared by `fwnav simulate`, `sweep` and `efficiency`."""

from __future__ import annotations

import re

__all__ = ["NEGATIVE_NUMBER", "EXIT_USAGE", "add_device_argument", "add_model_arguments", "finish_parser",
           "one_line_errors", "build_model"]

EXIT_USAGE = 2  # same code as an InputError (fwnav.cli.EXIT_INPUT)

# argparse only takes "-3" / "-.5" as negative numbers; let "-5e8" (a softening k_nl) be a value too.
NEGATIVE_NUMBER = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$")

_COUPLING_HELP = {
    "table": "k_em(rest + z) from the table (default), or constant k_em at rest (the paper's)",
    "constant": "k_em(rest + z) from the table, or constant k_em at rest (the paper's; default)",
}


def add_device_argument(p) -> None:
    """The optional positional DEVICE.toml (default: the built-in paper prototype)."""
    p.add_argument("device", nargs="?", default=None, metavar="DEVICE.toml",
                   help="device file (default: the built-in paper prototype)")


def add_model_arguments(p, coupling_default: str = "table") -> None:
    """--coupling, --cubic-stiffness and --cache-dir: what `build_model` reads."""
    p.add_argument("--coupling", choices=("table", "constant"), default=coupling_default,
                   help=_COUPLING_HELP[coupling_default])
    p.add_argument("--cubic-stiffness", type=float, metavar="N/m^3", help="override k_nl, N/m^3")
    p.add_argument("--cache-dir", metavar="DIR", help="k_em table cache directory")


def one_line_errors(p) -> None:
    """Usage errors of this parser as one line on stderr (exit 2), like an InputError, not the usage block."""
    def error(message: str):
        p.exit(EXIT_USAGE, f"{p.prog}: error: {message} (see {p.prog} --help)\n")

    p.error = error


def finish_parser(p, run) -> None:
    """Accept "-5e8" style negative values, one-line usage errors, and dispatch to ``run``."""
    p._negative_number_matcher = NEGATIVE_NUMBER
    one_line_errors(p)
    p.set_defaults(func=run)


def build_model(args):
    """(Device, Model) from the parsed DEVICE.toml, --coupling, --cubic-stiffness and --cache-dir."""
    from emfield import get_table, load_device
    from resonator.model import Model

    device = load_device(args.device)
    device.require("mechanics", "magnet", "coil")
    table = get_table(device, cache_dir=args.cache_dir)
    overrides = {}
    if args.cubic_stiffness is not None:
        overrides["cubic_stiffness_N_per_m3"] = args.cubic_stiffness
    return device, Model.from_device(device, table=table, coupling=args.coupling, **overrides)
