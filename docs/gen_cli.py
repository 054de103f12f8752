"""Regenerate docs/cli.md from the argparse help of `fwnav` (run: python docs/gen_cli.py).

The reference is the help text itself, so it cannot drift from the code: every command and nested
subcommand gets its `--help` output verbatim, after a short section on exit codes and verbosity.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from fwnav.cli import build_parser

HEADER = """# CLI reference: `fwnav`

Generated from the argparse help by `python docs/gen_cli.py` — rerun it after changing a command.

## Conventions

* Exit codes: **0** success; **2** bad input or usage (one clear message on stderr naming the
  file, line or key, no traceback); **1** internal error (traceback kept, followed by a line asking
  to report it). `fwnav reproduce` also exits 1 when one section of the report failed internally
  (the rest of the report is still written).
* `-q/--quiet` prints only results and errors; `-v/--verbose` adds debugging detail (for
  `fwnav reproduce`: every step as it starts and ends). Both go before the subcommand
  (`fwnav -q reproduce`); `fwnav reproduce` also accepts them after it.
* Progress (steps longer than 1 s with their duration, a bar where a step has a count) and
  warnings go to stderr; results to stdout.
* Device files: [device-file.md](device-file.md). Measured data: [measured-data.md](measured-data.md).
  The k_em cache: `--cache-dir DIR` or `FWNAV_CACHE` (default `cache/` in a source checkout).

"""


def _subparsers(parser: argparse.ArgumentParser):
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            yield from action.choices.items()


def _walk(parser: argparse.ArgumentParser, prefix: str, level: int, out: list[str]) -> None:
    for name, sub in _subparsers(parser):
        title = f"{prefix} {name}"
        out.append(f"{'#' * level} `{title}`\n")
        out.append("```text\n" + sub.format_help().rstrip() + "\n```\n")
        _walk(sub, title, level + 1, out)


def render() -> str:
    # A fixed width so the file does not depend on the terminal it was generated in.
    os.environ["COLUMNS"] = "100"
    parser = build_parser()
    out = [HEADER, "## `fwnav`\n", "```text\n" + parser.format_help().rstrip() + "\n```\n"]
    _walk(parser, "fwnav", 2, out)
    return "\n".join(out)


def main() -> int:
    target = Path(__file__).with_name("cli.md")
    target.write_text(render(), encoding="utf-8")
    print(f"wrote {target}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
