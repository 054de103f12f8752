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
  file, line, key or option, no traceback) — including an output path that cannot be written,
  which is checked *before* any computation; **3** `fwnav sweep` wrote unconverged points (as
  NaN with `converged = false`; `--allow-unconverged` exits 0); **1** internal error (traceback
  kept, followed by a line asking to report it); **130** interrupted (Ctrl-C); **141** the reader
  of the output went away (`fwnav table list | head -1`), quietly. `fwnav reproduce` also exits 1
  when one section of the report failed internally (the rest of the report is still written).
  Standard output closed (`>&-`) or unwritable (`> /dev/full`) is one line with exit 2.
* One style of flags: the device is `--device FILE` in every command (the positional
  `DEVICE.toml` of earlier versions still works for `simulate`, `sweep`, `efficiency` and
  `table build`); `--coupling` defaults to `table` everywhere; `-q/--quiet` (only results and
  errors) and `-v/--verbose` (debugging detail and every step) work before or after every
  subcommand, `design` included. Flags are never abbreviated: a mistyped one is one line,
  exit 2, naming the closest flag (`unrecognized argument --metod; did you mean --method?`).

## One output convention: `--out PATH`

Every command writes its results with `--out PATH`, repeatable; the form of PATH chooses what is
written:

| PATH | writes | example |
|---|---|---|
| `FILE.csv`, `FILE.json` | the data in that format | `fwnav sweep ... --out s.csv` |
| `FILE.png`, `.svg`, `.pdf` | the command's figure | `fwnav simulate ... --out z.png` |
| a folder (no extension, or an existing folder) | the full set | `fwnav efficiency --current-rms 0.06 --out ledger/` |
| `-` | the data on standard output (the summary lines go to stderr) | `fwnav sweep ... --out - \| head` |

| command | files | a folder gets | `-` |
|---|---|---|---|
| `simulate` | `.csv` `.json` time series, figure | `simulate.csv`, `simulate.png` | CSV |
| `sweep` | `.csv` `.json` sweep rows (+ jumps), figure | `sweep.csv`, `sweep.png` | CSV |
| `efficiency` | `.json` ledger, figure of the powers | `efficiency.json`, `efficiency.png` | JSON |
| `table build` | `.json` summary, k_em(s) figure | `kem.json`, `kem.png` | JSON |
| `table show` | `.json` summary and metadata | — | JSON |
| `diagnose` | `.json` diagnosis | `index.html` with its figures, `diagnosis.json` | JSON |
| `reproduce`, `design` | — (a folder only) | their report folder | — |

Anything else (`--out x.txt`, `reproduce --out r.json`, `design --out -`) is one line, exit 2,
before any work. Files are written whole (a temporary file renamed into place) and fwnav creates at
most the last folder of an output path (`--out a/b/c` needs `a/b`). Two outputs on one path are
refused. The old spellings still work for one release and print one line on stderr once the
command has run: `--json FILE` (`warning: --json is deprecated, use --out FILE.json`), `--plot
FILE` (use `--out FILE.png`) and `diagnose --report DIR` (use `--out DIR`).

## One meaning of `--method`

`--method` is the solution method of a simulation or sweep, and only that: `fwnav sweep --method
time|hb` (time-domain RK4 to the periodic orbit, or harmonic balance). What it also meant before
has its own name now, and the old spelling warns:

| choice | flag | was |
|---|---|---|
| the transient's integrator, `rk4` or `dopri5` | `simulate --integrator` | `simulate --method` |
| the design-space search, `grid` or `nsga2` | `design --search` | `design --method` |
| the k_em model, `per_turn` or `sliding_average` | `table build --kem-model` | `table build --method` |

(`[search] method` in a SPACE file keeps its key.)

## Other conventions

* Output folders (every `--out DIR`): fwnav never deletes or
  replaces a file it did not write. It builds its files in a hidden `.fwnav-building-*` folder
  inside DIR and moves them into place at the end (an interrupted run leaves DIR as it was);
  `DIR/.fwnav-manifest.json` names, per command, the files fwnav wrote, and only those are
  replaced, or removed when a later run of the same command no longer writes them. A file of
  yours on a name fwnav writes (say `index.html`) is refused, and so is an input file inside DIR;
  both before any work. Every other file in DIR stays as it is.
* Progress: every step longer than 1 s gets a line with its duration on stderr (a bar where a
  step has a count); warnings go to stderr once; results to stdout.
* `fwnav design` runs in this process by default on a machine of at most 2 usable cores or for a
  space of at most 100 000 designs (fresh Dask workers take ~18 s to start and each loads the
  kernels: on 2 cores a local cluster was 2.6x slower); else a local cluster of one worker per
  usable core, in a process session of its own, so a Ctrl-C stops fwnav at once (exit 130) and no
  worker prints a traceback. `--workers N` chooses, `--scheduler ADDRESS` uses a running cluster,
  `--dashboard` starts the local cluster's dashboard (none otherwise). `-q` silences Dask's logs
  and prints at most 5 lines. `--device FILE` makes your device the baseline of the comparison and
  of "what changed" (default: the paper prototype).
* Drives are checked against the device: a current density that would fuse the wire is refused
  with the likely unit slip named (`--current-rms 60` → "did you mean 60 mA"); heating and a
  stroke longer than the coil are warnings.
* Device files: [device-file.md](device-file.md). Measured data: [measured-data.md](measured-data.md).
  The k_em cache: `--cache-dir DIR` or `FWNAV_CACHE` (default `cache/` in a source checkout); a
  table of your own range: `fwnav table build --z-range ZMIN ZMAX`, then `--table FILE.h5`, or
  `--z-range` directly on `simulate`, `sweep` and `efficiency`.
* The report: [summary-json.md](summary-json.md) documents `summary.json`.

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
