"""Edge: Ctrl-C deferred to safe points of long in-process work.

A SIGINT that Python turns into KeyboardInterrupt inside a numba dispatcher call surfaces as
``SystemError: CPUDispatcher(...) returned a result with an exception set`` (exit 1), or is lost.
Inside :func:`deferred_interrupt` the signal is only recorded; :func:`check_interrupt`, called
between kernel calls, raises the KeyboardInterrupt there, and the block raises it at its end if
no check did (the CLI's one-line "interrupted", exit 130).
"""

from __future__ import annotations

import signal
import threading
from contextlib import contextmanager
from typing import Iterator

__all__ = ["deferred_interrupt", "check_interrupt"]

_pending = False


def _record(signum, frame) -> None:
    global _pending
    _pending = True


def check_interrupt() -> None:
    """Raise KeyboardInterrupt when a Ctrl-C arrived since the last check (a no-op elsewhere)."""
    global _pending
    if _pending:
        _pending = False
        raise KeyboardInterrupt


@contextmanager
def deferred_interrupt() -> Iterator[None]:
    """Record SIGINT instead of raising it, in the main thread under Python's default handler only
    (a nested block, another thread or a program's own handler are left as they are)."""
    global _pending
    if threading.current_thread() is not threading.main_thread() or \
            signal.getsignal(signal.SIGINT) is not signal.default_int_handler:
        yield
        return
    _pending = False
    signal.signal(signal.SIGINT, _record)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, signal.default_int_handler)
        pending, _pending = _pending, False
    if pending:
        raise KeyboardInterrupt
