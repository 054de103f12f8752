"""Shared fixtures. Real third-party data sets are read from ``<repo>/../shared/data`` (or wherever
``$FWNAV_SHARED_DATA`` points); tests that need them skip with the reason when they are absent."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from hypothesis import settings

from resonator.diagnosis.datasets import SHARED_ENV_VAR

REPO = Path(__file__).resolve().parents[1]

# Every random choice is seeded: hypothesis draws the same examples on every run and machine.
settings.register_profile("fwnav", derandomize=True, deadline=None, print_blob=True)
settings.load_profile("fwnav")


def pytest_configure(config):
    default = REPO.parent / "shared" / "data"
    if not os.environ.get(SHARED_ENV_VAR) and default.is_dir():
        os.environ[SHARED_ENV_VAR] = str(default)
    _fill_numba_cache(config)


# The kernel groups of fwnav._jit compiled before the xdist workers start, as two processes side
# by side (about equal compile time; "diagnose" after "hb", whose kernels its fits call).
WARM_PROCESSES = (("hb", "diagnose"), ("time", "rk4", "dopri5", "design", "csv"))


def _fill_numba_cache(config) -> None:
    """In the xdist controller, when numba's cache lacks the hot kernels: compile them once, so that
    each worker loads them instead of compiling the same kernels again (a run without workers
    compiles what it uses as it goes)."""
    if hasattr(config, "workerinput") or not config.getoption("numprocesses", None):
        return
    import subprocess
    import sys
    import time

    from fwnav._jit import MESSAGE, compile_seconds, missing

    cold = [[g for g in groups if g in missing(groups)] for groups in WARM_PROCESSES]
    cold = [groups for groups in cold if groups]
    if not cold:
        return
    seconds = max(compile_seconds(groups) for groups in cold)
    print(f"fwnav tests: {MESSAGE.format(seconds=seconds)}", file=sys.stderr, flush=True)
    t0 = time.perf_counter()
    procs = [subprocess.Popen([sys.executable, "-m", "fwnav._jit", *groups]) for groups in cold]
    codes = [p.wait() for p in procs]
    failed = [" ".join(groups) for groups, code in zip(cold, codes) if code]
    if failed:
        raise pytest.UsageError(f"fwnav tests: compiling the kernels failed; run `python -m fwnav._jit "
                                f"{failed[0]}` to see why")
    print(f"fwnav tests: compiled in {time.perf_counter() - t0:.0f} s", file=sys.stderr, flush=True)


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """The folder of real measured data sets, or a skip naming where it was looked for."""
    d = os.environ.get(SHARED_ENV_VAR)
    if not d or not Path(d).is_dir():
        pytest.skip(f"real data not available: set ${SHARED_ENV_VAR} or place it at {REPO.parent / 'shared' / 'data'}")
    return Path(d)


@pytest.fixture(scope="session")
def paper_device():
    """The built-in paper prototype device."""
    from emfield import paper_prototype

    return paper_prototype()
