"""Edge: the ``fwnav`` console script, :func:`fwnav.cli.main` behind a guard for its imports.

Importing the CLI loads numpy, h5py and numba: most of a short run's start-up. A Ctrl-C in that
time is reported like one during the run (one line, exit 130), not as a traceback; one after the
command has finished is ignored.
"""

from __future__ import annotations

import signal
import sys

__all__ = ["main", "EXIT_INTERRUPTED"]

EXIT_INTERRUPTED = 130   # 128 + SIGINT, what a shell reports for an interrupted command


def main() -> int:
    try:
        from fwnav.cli import main as run

        rc = run()
    except KeyboardInterrupt:   # in the start-up, or after the command's own handler
        print("fwnav: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    # The command is over and its files are written: a Ctrl-C in the interpreter's exit would only
    # turn a finished run into one killed by SIGINT, so it is ignored from here on.
    if _main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    return rc


def _main_thread() -> bool:
    import threading

    return threading.current_thread() is threading.main_thread()
