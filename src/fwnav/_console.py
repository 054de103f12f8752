"""Edge: the ``fwnav`` console script, :func:`fwnav.cli.main` behind a guard for its imports.

Importing the CLI loads numpy, h5py and numba: most of a short run's start-up. A Ctrl-C in that
time is reported like one during the run (one line, exit 130), not as a traceback.
"""

from __future__ import annotations

import sys

__all__ = ["main", "EXIT_INTERRUPTED"]

EXIT_INTERRUPTED = 130   # 128 + SIGINT, what a shell reports for an interrupted command


def main() -> int:
    try:
        from fwnav.cli import main as run
    except KeyboardInterrupt:
        print("fwnav: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    return run()
