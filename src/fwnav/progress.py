"""Edge: progress reporting for long pipelines (`fwnav reproduce`), on stderr.

One line per step that took longer than :data:`REPORT_THRESHOLD_S` (name and duration); a tqdm
bar while a step that has a count runs; on a terminal, a step without a count that runs longer
than the threshold shows its running time (a library call that reports no progress, such as a
k_em table build). Everything is silent when ``quiet`` is set; ``verbose`` also prints the steps
that were quick and the moment each step starts.

The durations are kept (:attr:`Progress.records`) so the caller can put them in its report.
"""

from __future__ import annotations

import sys
import threading
import time
from contextlib import contextmanager
from dataclasses import dataclass
from typing import IO, Iterator

__all__ = ["Progress", "StepRecord", "StepHandle", "REPORT_THRESHOLD_S"]

# Steps faster than this are not worth a line (the issue: "every step that takes more than a second").
REPORT_THRESHOLD_S = 1.0


@dataclass(frozen=True)
class StepRecord:
    """One finished step.

    Parameters
    ----------
    name : str
        What the step did.
    duration_s : float
        Wall-clock duration, s.
    count : int or None
        Number of items the step processed, when it has a count.
    """

    name: str
    duration_s: float
    count: int | None = None


class StepHandle:
    """Given to the body of a step: ``advance()`` moves its bar; calling it sets (done, total)."""

    def __init__(self, bar, total: int | None) -> None:
        self._bar = bar
        self.total = total
        self.done = 0

    def advance(self, n: int = 1) -> None:
        """Mark ``n`` more items of the step as done."""
        self.done += n
        if self._bar is not None:
            self._bar.update(n)

    def __call__(self, done: int, total: int | None = None) -> None:
        """Callback form ``(done, total)`` for APIs that report their own progress."""
        if total is not None and total != self.total:
            self.total = total
            if self._bar is not None:
                self._bar.total = total
                self._bar.refresh()
        if done > self.done:
            self.advance(done - self.done)


class Progress:
    """Times named steps and reports them on ``stream`` (stderr by default).

    Parameters
    ----------
    quiet : bool
        Print nothing.
    verbose : bool
        Also print quick steps and a line when each step starts.
    stream : file-like or None
        Where to write; None = ``sys.stderr`` at the time of writing.
    threshold_s : float
        Steps at least this long get a line, s.
    """

    def __init__(
        self,
        quiet: bool = False,
        verbose: bool = False,
        stream: IO[str] | None = None,
        threshold_s: float = REPORT_THRESHOLD_S,
    ) -> None:
        self.quiet = bool(quiet)
        self.verbose = bool(verbose) and not self.quiet
        self._stream = stream
        self.threshold_s = float(threshold_s)
        self.records: list[StepRecord] = []
        self._bars: list = []  # active tqdm bars, innermost last

    @property
    def stream(self) -> IO[str]:
        return self._stream if self._stream is not None else sys.stderr

    def _print(self, text: str) -> None:
        if self.quiet:
            return
        if self._bars:
            from tqdm import tqdm

            tqdm.write(text, file=self.stream)  # above the active bar, not through it
        else:
            print(text, file=self.stream, flush=True)

    @contextmanager
    def step(self, name: str, total: int | None = None) -> Iterator[StepHandle]:
        """Time the body as one step; with ``total`` a tqdm bar shows its count.

        Parameters
        ----------
        name : str
            What the step does (shown on the line and the bar).
        total : int or None
            Number of items, when the step has a count.
        """
        if self.verbose:
            self._print(f"  ... {name}")
        bar = None
        if total is not None and not self.quiet:
            from tqdm import tqdm  # edge dependency, only when a bar is shown

            bar = tqdm(total=total, desc=f"  {name}", file=self.stream, leave=False,
                       dynamic_ncols=True, mininterval=0.2, position=len(self._bars))
            self._bars.append(bar)
        handle = StepHandle(bar, total)
        start = time.perf_counter()
        ticker = self._ticker(name) if bar is None else None
        try:
            yield handle
        finally:
            if ticker is not None:
                ticker[0].set()
                ticker[1].join()  # its line is cleared before the duration line is printed
            duration = time.perf_counter() - start
            if bar is not None:
                bar.close()
                self._bars.remove(bar)
            count = handle.done if total is not None else None
            self.records.append(StepRecord(name, duration, count))
        # Only a step that finished gets its line (a failing one is reported by the caller).
        if duration >= self.threshold_s or self.verbose:
            extra = f" ({count} items)" if count is not None else ""
            self._print(f"  {name}: {duration:.1f} s{extra}")

    def _ticker(self, name: str) -> tuple[threading.Event, threading.Thread] | None:
        """On a terminal: after the threshold, a running "name: 12 s" line until the returned event is set."""
        stream = self.stream
        if self.quiet or self._bars or not getattr(stream, "isatty", lambda: False)():
            return None
        done = threading.Event()
        start = time.perf_counter()

        def tick() -> None:
            if done.wait(self.threshold_s):
                return
            while True:
                stream.write(f"\r  {name}: {time.perf_counter() - start:.0f} s …")
                stream.flush()
                if done.wait(0.5):
                    break
            stream.write("\r\x1b[2K")  # clear the running line; the final duration line follows
            stream.flush()

        thread = threading.Thread(target=tick, daemon=True, name=f"fwnav-progress-{name}")
        thread.start()
        return done, thread

    def info(self, text: str) -> None:
        """A line of information (suppressed by ``quiet``)."""
        self._print(text)

    def debug(self, text: str) -> None:
        """A line shown only with ``verbose``."""
        if self.verbose:
            self._print(text)

    @property
    def total_s(self) -> float:
        """Sum of the recorded step durations, s."""
        return sum(r.duration_s for r in self.records)
