"""The progress bar of many training runs: runs done, agent-steps/s, elapsed and time left.

On a terminal the line is redrawn in place (rich)::

    Taxi: 10000 teachers ━━━╸━━ 5120/10000 runs  1,097,799 agent-steps/s 0:02:01 < 0:01:55

elsewhere (a log file) one plain line is printed at every 10%.
"""

from __future__ import annotations

import sys
import time

from teachermodel import terminal

__all__ = ["TrainingProgress"]


class TrainingProgress:
    """Context manager; :meth:`advance` after each finished group of runs.

    Parameters
    ----------
    show
        Draw anything at all (nothing when ``total`` is 0).
    total
        Runs to train.
    label
        What is trained (the line's start).
    stream
        Where to draw (default ``sys.stderr``).
    """

    def __init__(self, show: bool, total: int, label: str, *, stream=None):
        self.show, self.total, self.label = show and total > 0, total, label
        self.stream = sys.stderr if stream is None else stream
        self.done = self.steps = 0
        self.start = time.perf_counter()
        self._bar = None
        self._next_line = 0.1

    def __enter__(self):
        if not self.show:
            return self
        self._bar = terminal.bar(
            self.stream, "{task.description}", "runs  {task.fields[rate]} agent-steps/s"
        )
        if self._bar is not None:
            self._task = self._bar.add_task(self.label, total=self.total, rate="-")
        return self

    def advance(self, runs: int, steps: int) -> None:
        """``runs`` more runs finished, with ``steps`` agent-steps between them."""
        self.done += runs
        self.steps += steps
        if not self.show:
            return
        elapsed = max(time.perf_counter() - self.start, 1e-9)
        rate = self.steps / elapsed
        if self._bar is not None:
            self._bar.update(self._task, advance=runs, rate=f"{rate:,.0f}")
            return
        share = self.done / self.total
        if share >= self._next_line or self.done == self.total:
            left = elapsed * (1.0 - share) / share
            print(
                f"{self.label}: {self.done}/{self.total} runs  {rate:,.0f} agent-steps/s  "
                f"{elapsed:.0f} s, about {left:.0f} s left",
                file=self.stream,
                flush=True,
            )
            while self._next_line <= share:
                self._next_line += 0.1

    def __exit__(self, *exc):
        if self._bar is not None:
            self._bar.__exit__(*exc)
        return False
