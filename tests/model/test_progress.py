"""The fit's progress bar off a terminal: plain lines, and a time left that leaves out the
compilation before the first iteration."""

from __future__ import annotations

import io

from teachermodel.model import progress


def test_time_left_ignores_compilation(monkeypatch):
    now = [0.0]
    monkeypatch.setattr(progress.time, "monotonic", lambda: now[0])
    stream = io.StringIO()
    with progress.FitProgress(2, 100, 100, stream=stream) as bar:
        now[0] = 100.0  # 100 s of compilation, then one report every 0.5 s
        for i in range(200):
            for _ in range(2):
                bar.report(i, 0.1, False)
                now[0] += 0.5
    lines = stream.getvalue().splitlines()
    assert len(lines) == 10 and lines[-1].startswith("NUTS 2 chains  sampling  400/400")
    # at 10%: 40 reports, 19.5 s after the first, 360 to go at 0.5 s each
    assert "120 s, about 180 s left" in lines[0], lines[0]


def test_slow_fit_prints_a_line_every_minute(monkeypatch):
    """A fit slower than 10% a minute still shows its time left once a minute."""
    now = [0.0]
    monkeypatch.setattr(progress.time, "monotonic", lambda: now[0])
    stream = io.StringIO()
    with progress.FitProgress(1, 100, 100, stream=stream) as bar:
        now[0] = 300.0  # compilation
        for i in range(10):  # 10 iterations, 25 s apart: 5% in 225 s
            bar.report(i, 0.1, False)
            now[0] += 25.0
    lines = stream.getvalue().splitlines()
    # a minute after the first report (at 300 s): at 375, 450 and 525 s
    assert len(lines) == 3, lines
    assert lines[-1].startswith("NUTS 1 chains  warm-up  10/200"), lines[-1]
    assert "525 s, about 4750 s left" in lines[-1], lines[-1]  # 190 to go at 25 s each
