"""Edge: the local Dask cluster of `fwnav design`, run in a process of its own session.

``python -m fwnav.design._cluster N DASHBOARD QUIET`` starts a ``LocalCluster`` of N single-threaded
worker processes, prints its scheduler address and dashboard link on one line, and runs until its
standard input closes (the parent ended, by any means), then closes the cluster. In a session of
its own, the terminal's Ctrl-C reaches fwnav only: fwnav stops at once (exit 130), and no worker
prints a KeyboardInterrupt traceback.
"""

from __future__ import annotations

import logging
import sys


def main(argv: list[str]) -> int:
    workers, dashboard, quiet = int(argv[0]), argv[1] == "1", argv[2] == "1"
    from distributed import LocalCluster

    level = logging.CRITICAL + 1 if quiet else logging.ERROR
    for name in ("distributed", "dask", "tornado", "bokeh"):
        logging.getLogger(name).setLevel(level)
    board = {"dashboard_address": ":8787"} if dashboard else {"dashboard_address": None,
                                                              "scheduler_kwargs": {"dashboard": False}}
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, silence_logs=level,
                      **board) as cluster:
        print(cluster.scheduler_address, cluster.dashboard_link if dashboard else "", flush=True)
        sys.stdin.read()          # until the parent closes it (or ends)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
