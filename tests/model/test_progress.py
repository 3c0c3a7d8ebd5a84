"""The fit's progress bar off a terminal: plain lines, and a time left that leaves out the
compilation before the first iteration."""

from __future__ import annotations

import io

from teachermodel.model import progress


def test_time_left_ignores_compilation(monkeypatch):
    now = [0.0]
    monkeypatch.setattr(progress.time, "monotonic", lambda: now[0])
    stream = io.StringIO()
    every = progress.REPORT_EVERY
    with progress.FitProgress(2, 100, 100, stream=stream) as bar:
        now[0] = 100.0  # 100 s of compilation, then one iteration every 0.5 s per chain
        for i in range(200):
            for _ in range(2):
                if (i + 1) % every == 0:
                    bar.report(i, 0.1, False)
                now[0] += 0.5
    lines = stream.getvalue().splitlines()
    assert len(lines) == 10 and lines[-1].startswith("NUTS 2 chains  sampling  400/400")
    # at 10%: 40 iterations, 10.5 s after the first report (when both chains were near 20),
    # 360 to go at 10.5 / 20 s each
    assert "120 s, about 189 s left" in lines[0], lines[0]


def test_divergences_are_reported_between_periodic_reports():
    stream = io.StringIO()
    with progress.FitProgress(1, 10, 30, stream=stream) as bar:
        for i in range(40):
            if i in (3, 15, 16):  # one in warm-up, two while sampling
                bar.report(i, 0.1, True, False)
            if (i + 1) % progress.REPORT_EVERY == 0:
                bar.report(i, 0.1, False)
    assert bar.divergences == 2 and bar.done == 40


def test_slow_fit_prints_a_line_every_minute(monkeypatch):
    """A fit slower than 10% a minute still shows its time left once a minute."""
    now = [0.0]
    monkeypatch.setattr(progress.time, "monotonic", lambda: now[0])
    stream = io.StringIO()
    every = progress.REPORT_EVERY
    with progress.FitProgress(1, 1000, 1000, stream=stream) as bar:
        now[0] = 300.0  # compilation
        for k in range(10):  # 10 reports, 25 s apart: 5% in 225 s
            bar.report(every * k + every - 1, 0.1, False)
            now[0] += 25.0
        lines = stream.getvalue().splitlines()
    # a minute after the first report (at 300 s): at 375, 450 and 525 s
    assert len(lines) == 3, lines
    assert lines[-1].startswith(f"NUTS 1 chains  warm-up  {10 * every}/2000"), lines[-1]
    # leaving the bar completes it
    assert stream.getvalue().splitlines()[-1].startswith("NUTS 1 chains  warm-up  2000/2000")
