"""The fit's progress bar: one bar over all chains with step size and divergences so far.

NumPyro's own bar shows one line per chain and nothing of the sampler's state.  `ReportingNUTS`
is NUTS that hands the iteration, the step size and whether the transition diverged to the
host (`jax.debug.callback`; the draws are unchanged) after every `REPORT_EVERY`-th iteration
of every chain and after every divergent one (a callback per iteration cost more than the
sampling itself: 27 s against 11 s for the bundled study), and `FitProgress` aggregates those
reports into one line::

    NUTS 4 chains  sampling ━━━━━━━━━━━━━━╸━━━━ 6912/8000  step 0.21  div 0  0:00:12 < 0:00:02

(iterations summed over the chains, the mean step size of the latest reports, divergent
transitions after warm-up, elapsed and remaining time).  On a terminal the line is redrawn
in place (rich); elsewhere, e.g. in a log file, one plain line is printed at every 10%, and
at least once a minute after the first iteration (so a long fit, e.g. of 1,000 people,
shows its time left a minute after compiling).
"""

from __future__ import annotations

import sys
import threading
import time

import jax
import numpy as np
from numpyro.infer import NUTS

from teachermodel import terminal

__all__ = ["FitProgress", "ReportingNUTS"]

#: off a terminal, the longest gap between two plain lines once iterations are reported (s)
PLAIN_EVERY_S = 60.0
#: iterations per chain between two reports
REPORT_EVERY = 10


class ReportingNUTS(NUTS):
    """`numpyro.infer.NUTS` that calls ``report(i, step_size, diverging, periodic)`` on the
    host after every `REPORT_EVERY`-th iteration of a chain (``periodic``: it stands for
    `REPORT_EVERY` iterations) and after every divergent transition."""

    def __init__(self, *args, report, **kwargs):
        super().__init__(*args, **kwargs)
        self._report = report

    def sample(self, state, model_args, model_kwargs):
        """One NUTS transition, then, now and then, a report of its iteration, step size and
        divergence."""
        state = super().sample(state, model_args, model_kwargs)
        periodic = (state.i + 1) % REPORT_EVERY == 0
        jax.lax.cond(
            periodic | state.diverging,
            lambda: jax.debug.callback(
                self._report, state.i, state.adapt_state.step_size, state.diverging, periodic
            ),
            lambda: None,
        )
        return state


class FitProgress:
    """Context manager aggregating `ReportingNUTS` reports of ``chains`` chains into one bar.

    Parameters
    ----------
    chains, warmup, draws
        The fit's size; the bar's total is ``chains × (warmup + draws)``.
    stream
        Where to draw (default ``sys.stderr``).
    """

    def __init__(self, chains: int, warmup: int, draws: int, *, stream=None):
        self.chains, self.warmup = chains, warmup
        self.total = chains * (warmup + draws)
        self.done = self.divergences = 0
        self._step = np.full(chains, np.nan)
        self._stream = sys.stderr if stream is None else stream
        self._lock = threading.Lock()
        self._progress = self._task = None
        self._start = self._last_draw = self._last_line = 0.0
        self._first = None  # time of the first report: compilation is over
        self._done_first = self._reports = 0
        self._next_line = 0.1
        self._phase = "warm-up"

    def __enter__(self):
        self._start = time.monotonic()
        self._progress = terminal.bar(
            self._stream,
            f"NUTS {self.chains} chains  {{task.fields[phase]}}",
            "step {task.fields[step]}",
            "div {task.fields[div]}",
        )
        if self._progress is not None:
            self._task = self._progress.add_task(
                "fit", total=self.total, phase="warm-up", step="-", div=0
            )
        return self

    def __exit__(self, exc_type, *exc):
        finished = exc_type is None and self._first is not None and self.done < self.total
        if finished:
            self.done = self.total  # the iterations after the last periodic report
        if self._progress is not None or finished:
            self._draw(force=True)
        if self._progress is not None:
            self._progress.stop()
        return False

    @property
    def first_report(self) -> float | None:
        """`time.monotonic` of the first report (compilation is over), or ``None``."""
        return self._first

    def report(self, i, step_size, diverging, periodic=True) -> None:
        """One chain finished iteration ``i`` (0-based, warm-up included); ``periodic``: the
        report stands for `REPORT_EVERY` iterations (else only for a divergence)."""
        i = int(i)
        with self._lock:
            self.done = min(self.total, self.done + REPORT_EVERY * bool(periodic))
            if self._first is None:
                self._first = self._last_line = time.monotonic()
                # the chains run side by side: each is about this far at the first report
                self._done_first = min(self.total, self.chains * REPORT_EVERY)
            # a ring of the latest `chains` reports: about one per chain
            self._reports += 1
            self._step[(self._reports - 1) % self.chains] = float(step_size)
            if bool(diverging) and i >= self.warmup:
                self.divergences += 1
            self._phase = "warm-up" if i < self.warmup else "sampling"
            self._draw()

    def _draw(self, force: bool = False) -> None:
        now = time.monotonic()
        if not force and now - self._last_draw < 0.2 and self.done < self.total:
            return
        self._last_draw = now
        step = f"{np.nanmean(self._step):.3g}" if np.isfinite(self._step).any() else "-"
        if self._progress is not None:
            self._progress.update(
                self._task, completed=self.done, phase=self._phase, step=step, div=self.divergences
            )
            return
        share = self.done / self.total
        if (
            share >= self._next_line
            or self.done == self.total
            or now - self._last_line >= PLAIN_EVERY_S
        ):
            self._last_line = now
            elapsed = now - self._start
            left = self._time_left(now)
            print(
                f"NUTS {self.chains} chains  {self._phase}  {self.done}/{self.total}  "
                f"step {step}  div {self.divergences}  {elapsed:.0f} s, about {left:.0f} s "
                "left",
                file=self._stream,
                flush=True,
            )
            while self._next_line <= share:
                self._next_line += 0.1

    def _time_left(self, now: float) -> float:
        """Seconds left at the rate since the first report (compilation excluded)."""
        if self._first is None or self.done <= self._done_first or now <= self._first:
            return float("nan")
        return (self.total - self.done) * (now - self._first) / (self.done - self._done_first)
