"""Edge: `fwnav reproduce`: rebuild the paper's tables and figures and diagnose a measurement set.

Thin edge over :func:`fwnav.reproduce.reproduce`: parses, runs with progress on stderr,
prints where the report is and returns the exit code: 0 complete (or a part missing in this
build, noted on stderr); 2 bad input — a bad device or data file raises InputError before any
work, a section that cannot be computed for the input is reported (the page is still written);
1 when a section failed with an internal error (the page is still written).
"""

from __future__ import annotations

import argparse
import sys
import textwrap
from pathlib import Path

from fwnav.cli import REPORT_URL_HINT
from fwnav.commands._common import add_device_argument, finish_parser

EXAMPLE = "example: fwnav reproduce --out results/"


def register(sub) -> None:
    p = sub.add_parser(
        "reproduce",
        help="rebuild the paper (k_em, Tables 1-2, Figs. 8/10/11, efficiency) and diagnose a data set",
        description=(
            "Rebuild the paper's k_em(z) figure, Tables 1 and 2, the Fig. 8 / 10 / 11 analogs and the\n"
            "Section V efficiency table from a device file, diagnose a measurement set, and write\n"
            "report.html (one self-contained page, figures embedded) + summary.json + figures.json into the\n"
            "output folder; built inside it and moved into place at the end, so an interrupted run keeps the old\n"
            "report. Only files fwnav wrote there before are replaced; every other file stays."
        ),
        epilog=EXAMPLE,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_device_argument(p, positional_alias=False)
    p.add_argument("--data", metavar="FILE", type=Path, nargs="+", default=None,
                   help="measured CSV file(s) to diagnose (default: the bundled synthetic example set)")
    p.add_argument("--out", metavar="DIR", type=Path, default=Path("results"),
                   help="output folder (default: results/)")
    p.add_argument("--cache-dir", metavar="DIR", type=Path, default=None,
                   help="k_em table cache folder (default: $FWNAV_CACHE or cache/)")
    p.add_argument("--figures-dir", metavar="DIR", type=Path, default=None,
                   help="also write the figures as PNG files into this folder under --out (default: none; "
                        "report.html embeds them either way)")
    p.add_argument("--self-contained", action="store_true", help=argparse.SUPPRESS)  # the default now
    finish_parser(p, run)


def run(args) -> int:
    from fwnav.commands._out import refuse_file_out

    refuse_file_out(args.out, "--out", "reproduce", "report.html, summary.json, figures.json")  # before the imports
    from fwnav.progress import Progress
    from fwnav.report import plain_text
    from fwnav.reproduce import ReproduceConfig, reproduce

    quiet = bool(getattr(args, "quiet", False))
    verbose = bool(getattr(args, "verbose", False)) and not quiet
    progress = Progress(quiet=quiet, verbose=verbose)
    config = ReproduceConfig(
        device_path=Path(args.device) if args.device else None,
        data_paths=tuple(args.data) if args.data else None,
        out_dir=args.out,
        cache_dir=args.cache_dir,
        figures_dir=args.figures_dir,
    )
    progress.info(f"fwnav reproduce: device {args.device or 'paper prototype (built in)'}, "
                  f"data {', '.join(map(str, args.data)) if args.data else 'bundled example set'}, out {args.out}/")
    result = reproduce(config, progress)
    print(textwrap.fill(plain_text(result.document.lead), width=100))
    print(f"report: {result.files.html_path}  (summary: {result.files.summary_path}; "
          f"{result.elapsed_s:.1f} s; {result.status})")
    if result.status == "incomplete":
        print(f"fwnav reproduce: note: {result.message}", file=sys.stderr)
    if result.status == "input_error":
        print(f"fwnav reproduce: error: {result.message}", file=sys.stderr)
        return 2
    if result.status == "failed":
        print(f"fwnav reproduce: internal error in: {result.message}", file=sys.stderr)
        print(f"fwnav reproduce: {REPORT_URL_HINT}", file=sys.stderr)
        return 1
    return 0
