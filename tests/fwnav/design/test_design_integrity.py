"""`fwnav design` in-process: Ctrl-C taken between kernel calls (never inside a numba dispatcher),
kernel batches that change no bit, and chunks checksummed with the space they were computed for."""

from __future__ import annotations

import os
import signal

import numpy as np
import pytest

import fwnav.design.evaluate as evaluate
from fwnav._interrupt import check_interrupt, deferred_interrupt
from fwnav.design.run import Engine
from fwnav.design.space import SpaceError, parse_space

SPACE = {"space": {"wire_radius_m": [40e-6, 60e-6, 80e-6], "turns_per_layer": [4, 8], "layers": [1, 2],
                   "material": ["copper", "aluminium"]}}


@pytest.fixture(scope="module")
def space():
    return parse_space(SPACE, "small.toml")


@pytest.fixture
def python_sigint():
    """Python's own SIGINT handler, which deferred_interrupt works under (a test run started in the
    background of a shell inherits SIGINT ignored, and then there is nothing to defer)."""
    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, old)


def test_ctrl_c_in_a_kernel_call_is_raised_at_the_next_check(space, monkeypatch, python_sigint):
    real, calls = evaluate.designs_kem, []

    def kernel_hit_by_ctrl_c(*args):
        calls.append(len(args[0]))
        if len(calls) == 1:
            os.kill(os.getpid(), signal.SIGINT)   # arrives "inside" the kernel call: only recorded
        return real(*args)

    monkeypatch.setattr(evaluate, "designs_kem", kernel_hit_by_ctrl_c)
    monkeypatch.setattr(evaluate, "KERNEL_BATCH", 4)
    with pytest.raises(KeyboardInterrupt):
        with deferred_interrupt():
            evaluate.evaluate_ids(space, np.arange(space.size))
    assert calls == [4]                                # the call ended normally; the next one never ran
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    check_interrupt()                                  # nothing left pending


def test_a_ctrl_c_no_check_saw_is_raised_when_the_block_ends(python_sigint):
    with pytest.raises(KeyboardInterrupt):
        with deferred_interrupt():
            os.kill(os.getpid(), signal.SIGINT)
            x = sum(range(1000))                       # Python code runs on: the signal is only recorded
    assert x == 499500 and signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_kernel_batches_change_no_bit(space, monkeypatch):
    whole = evaluate.evaluate_ids(space, np.arange(space.size)).columns
    monkeypatch.setattr(evaluate, "KERNEL_BATCH", 5)
    batched = evaluate.evaluate_ids(space, np.arange(space.size)).columns
    for name, col in whole.items():
        np.testing.assert_array_equal(batched[name], col, err_msg=name)


def test_a_hand_edited_chunk_is_detected_on_resume(space, tmp_path):
    with Engine(space, tmp_path, workers=0) as eng:
        eng.evaluate(np.arange(space.size))
    chunk = next((tmp_path / "chunks").glob("chunk_*.csv"))
    lines = chunk.read_text().split("\n")
    col = lines[1].split(",").index("eta_e")
    row = lines[2].split(",")
    row[col] = "0.95"                                  # best.toml would then claim 95 %
    lines[2] = ",".join(row)
    chunk.write_text("\n".join(lines))
    with pytest.raises(SpaceError, match=r"chunk_000000\.csv: the rows do not match the chunk's sha256"):
        with Engine(space, tmp_path, workers=0):
            pass
    other = parse_space({**SPACE, "target": {"amplitude_m": 90e-6}}, "other.toml")
    with pytest.raises(SpaceError, match="another design space"):
        with Engine(other, tmp_path, workers=0):
            pass
