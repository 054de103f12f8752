"""fwnav.design.run.Engine: chunked in-process evaluation equals a direct evaluation bit for bit, and a
resumed run reuses every stored design instead of computing it again."""

from __future__ import annotations

import numpy as np
import pytest

from fwnav.design.evaluate import COLUMNS, evaluate_ids
from fwnav.design.run import MANIFEST, Engine
from fwnav.design.space import SpaceError, parse_space

SPACE = {"space": {"wire_radius_m": [40e-6, 80e-6], "turns_per_layer": [4, 8], "layers": [1, 2]}}


@pytest.fixture(scope="module")
def space():
    return parse_space(SPACE, "tiny.toml")


def _same(a, b):
    for name in COLUMNS:
        x, y = np.asarray(a.columns[name]), np.asarray(b.columns[name])
        if x.dtype.kind == "f":
            assert np.array_equal(x, y, equal_nan=True), name
        else:
            assert list(x) == list(y), name


def test_engine_equals_direct_evaluation_and_resumes_from_its_chunks(space, tmp_path):
    ids = np.arange(space.size)
    direct = evaluate_ids(space, ids)
    with Engine(space, tmp_path, workers=0) as eng:
        first = eng.evaluate(ids)
        assert (eng.evaluated, eng.reused) == (space.size, 0)
    _same(first, direct)
    assert (tmp_path / MANIFEST).is_file() and list((tmp_path / "chunks").glob("chunk_*.csv"))
    with Engine(space, tmp_path, workers=0) as eng:
        again = eng.evaluate(ids[::-1])                 # any order: rows come back in the order asked
        assert (eng.evaluated, eng.reused) == (0, space.size)
    _same(again, evaluate_ids(space, ids[::-1]))


def test_a_negative_worker_count_is_refused(space, tmp_path):
    with pytest.raises(SpaceError, match=r"--workers: expected an integer >= 0, got -1"):
        Engine(space, tmp_path, workers=-1)
