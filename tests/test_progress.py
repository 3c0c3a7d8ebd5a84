"""The fit's progress bar off a terminal: plain lines, and a time left that leaves out the
compilation before the first iteration."""

from __future__ import annotations

import io

from teachermodel import progress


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
