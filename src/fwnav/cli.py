"""Edge: the `fwnav` command line, thin over the public API.

Every subcommand lives in :mod:`fwnav.commands` as a module with ``register(subparsers)``
that adds its parser and sets ``func=run`` (``run(args) -> int``). This module only parses,
dispatches and maps failures to exit codes:

* 0 success;
* 2 bad input or usage (one clear message on stderr, no traceback);
* 3 `fwnav sweep`: some points did not converge (written as NaN; ``--allow-unconverged`` gives 0);
* 1 internal error (traceback kept, with a line asking to report it);
* 130 interrupted (Ctrl-C); 141 the reader of the output went away (``| head``): no message;
* 2 also when standard output is closed (``>&-``) or cannot be written (``> /dev/full``): one line.
"""

from __future__ import annotations

import argparse
import functools
import importlib
import logging
import os
import shutil
import sys
import traceback
import warnings

from emfield.errors import InputError
from fwnav import _console
from fwnav.commands._common import NEGATIVE_NUMBER, unknown_flag_message
from fwnav.commands._out import DEPRECATED

__all__ = ["main", "build_parser"]

EXIT_OK = 0
EXIT_INTERNAL = 1
EXIT_INPUT = 2
EXIT_INTERRUPTED = _console.EXIT_INTERRUPTED
EXIT_BROKEN_PIPE = 141  # 128 + SIGPIPE, what a shell reports for `yes | head -1`

# Order is the order shown in `fwnav --help`.
COMMAND_MODULES = (
    "reproduce",
    "table",
    "simulate",
    "sweep",
    "efficiency",
    "diagnose",
    "design",
)

THIRD_PARTY_LOGGERS = ("numba", "matplotlib", "PIL", "h5py", "filelock", "magpylib")

REPORT_URL_HINT = "this is a bug in fwnav; please report it with the command line and the traceback above"


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("fwnav")
    except PackageNotFoundError:  # running from a source tree without install
        return "0+unknown"


class _VersionAction(argparse._VersionAction):
    """--version, reading the installed version only when asked (package metadata costs a run ~0.5 ms)."""

    def __call__(self, parser, namespace, values, option_string=None):
        self.version = f"fwnav {_version()}"
        super().__call__(parser, namespace, values, option_string)


GLOBAL_FLAGS = ("-q", "--quiet", "-v", "--verbose")


def _command_in(argv: list[str] | None) -> str | None:
    """The subcommand ``argv`` runs, when it is plainly named after the global flags; else None."""
    for token in sys.argv[1:] if argv is None else argv:
        if token not in GLOBAL_FLAGS:
            return token if token in COMMAND_MODULES else None
    return None


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The parser of every subcommand, or of ``command`` only (what :func:`main` builds when the
    command line names one: a run does not import or build the other commands' parsers)."""
    parser = _parser_class()(
        prog="fwnav",
        description="Actuator and resonator of a flapping-wing nano air vehicle (Bontemps et al.).",
        epilog="example: fwnav reproduce --out results/",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action=_VersionAction)
    parser.add_argument("-q", "--quiet", action="store_true", help="print only results and errors (also after the "
                        "subcommand)")
    parser.add_argument("-v", "--verbose", action="store_true", help="print debugging detail and every step")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")   # its parsers: the same class
    sub.required = True
    for name in COMMAND_MODULES if command is None else (command,):
        module = importlib.import_module(f"fwnav.commands.{name}")
        module.register(sub)
    # Usage errors as one line everywhere (exit 2), like any other bad input.
    from fwnav.commands._common import one_line_errors

    for p in (parser, *_all_subparsers(sub)):
        one_line_errors(p)
    return parser


def _parser_class() -> type[argparse.ArgumentParser]:
    """ArgumentParser whose help formatters take the terminal width found once, when it is made:
    argparse builds a formatter (which asks the terminal) for every argument added. Subparsers,
    nested ones too, are of the class of their parent."""
    width = shutil.get_terminal_size().columns - 2     # what HelpFormatter would find

    class Parser(argparse.ArgumentParser):
        # allow_abbrev=False: `--meth` is a mistyped flag to be named, not a silent `--method`
        def __init__(self, *args, formatter_class=argparse.HelpFormatter, allow_abbrev=False, **kwargs):
            super().__init__(*args, formatter_class=functools.partial(formatter_class, width=width),
                             allow_abbrev=allow_abbrev, **kwargs)

        def parse_known_args(self, args=None, namespace=None):
            # An unknown flag is refused by the parser it was given to (the subcommand's, whose options
            # are the ones to suggest), not later by the top level with every command's options mixed.
            namespace, extras = super().parse_known_args(args, namespace)
            flags = [e for e in extras if e.startswith("-") and not NEGATIVE_NUMBER.match(e)]
            if flags:
                self.error(unknown_flag_message(self, flags))
            return namespace, extras

    return Parser


def _all_subparsers(sub) -> list[argparse.ArgumentParser]:
    found = []
    for p in dict.fromkeys(sub.choices.values()):
        found.append(p)
        for action in p._actions:
            if isinstance(action, argparse._SubParsersAction):
                found.extend(_all_subparsers(action))
    return found


def main(argv: list[str] | None = None) -> int:
    try:        # building the parser imports the command's module: Ctrl-C may land there too
        parser = build_parser(_command_in(argv))
        args = parser.parse_args(argv)
    except KeyboardInterrupt:
        print("fwnav: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    if sys.stdout is None:           # started with stdout closed (`>&-`): nowhere to print results
        print(f"fwnav {args.command}: error: standard output is closed; redirect it to a file or to "
              f"/dev/null", file=sys.stderr)
        return EXIT_INPUT
    quiet, verbose = bool(getattr(args, "quiet", False)), bool(getattr(args, "verbose", False))
    if quiet and verbose:
        parser.error("-q/--quiet and -v/--verbose: give one")
    level = logging.WARNING if quiet else (logging.DEBUG if verbose else logging.INFO)
    logging.basicConfig(level=level, format="%(message)s", stream=sys.stderr, force=True)
    # --verbose is fwnav's detail, not the libraries': numba and matplotlib log thousands of lines at DEBUG.
    for name in THIRD_PARTY_LOGGERS:
        logging.getLogger(name).setLevel(max(level, logging.WARNING))
    real_stdout, sys.stdout = sys.stdout, _GuardedStdout(sys.stdout)
    try:
        with warnings.catch_warnings():
            # the libraries' warnings as one "warning: ..." line on stderr, each once, never with their
            # source file and line (and never turned into errors by a caller's filters)
            warnings.simplefilter("default")
            warnings.showwarning = _show_warning
            guarded = sys.stdout
            try:
                code = int(args.func(args) or EXIT_OK)
            finally:
                sys.stdout = guarded    # `--out -` sends a command's summary lines to stderr
            for line in getattr(args, DEPRECATED, None) or ():     # old spellings that still worked
                logging.getLogger("fwnav").warning("%s", line)
        sys.stdout.flush()  # a closed pipe shows up here for short outputs
        return code
    except BrokenPipeError:
        _silence_stdout()
        return EXIT_BROKEN_PIPE
    except StdoutError as exc:
        _silence_stdout()   # the unwritten buffer must not fail again at exit
        print(f"fwnav {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except InputError as exc:
        print(f"fwnav {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except KeyboardInterrupt:
        print("fwnav: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception:  # noqa: BLE001 - the one place that maps internal errors to exit 1
        traceback.print_exc()
        print(f"fwnav {args.command}: internal error: {REPORT_URL_HINT}", file=sys.stderr)
        return EXIT_INTERNAL
    finally:
        if isinstance(sys.stdout, _GuardedStdout):
            sys.stdout = real_stdout


class StdoutError(InputError):
    """Standard output cannot be written (a full disk, a closed descriptor): not a bug of fwnav."""


class _GuardedStdout:
    """sys.stdout whose write errors (other than a closed pipe, exit 141) become one StdoutError."""

    def __init__(self, stream) -> None:
        self._stream = stream

    def _guard(self, call, *args):
        try:
            return call(*args)
        except BrokenPipeError:
            raise
        except OSError as exc:
            raise StdoutError(f"standard output: cannot write ({exc.strerror or exc})") from None

    def write(self, text):
        return self._guard(self._stream.write, text)

    def flush(self):
        return self._guard(self._stream.flush)

    def __getattr__(self, name):
        return getattr(self._stream, name)


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    logging.getLogger("fwnav").warning("warning: %s", message)


def _silence_stdout() -> None:
    """After a broken pipe: point stdout at /dev/null so the interpreter's final flush stays quiet."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError, AttributeError):  # stdout without a file descriptor (tests)
        pass


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
