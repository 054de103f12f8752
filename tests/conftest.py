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
