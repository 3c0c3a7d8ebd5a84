"""A killed server loses nothing it acknowledged: the study app (a subprocess on 127.0.0.1)
is killed with SIGKILL in the middle of a trial while a participant keeps pressing in
Chromium, then restarted; the page's outbox sends what was not acknowledged again."""

from __future__ import annotations

import os
import signal
import time

import numpy as np
import pytest
from app_server import call, free_port, start

CHROMIUM = "/usr/bin/chromium"
SCALE = 0.2  # a 1.2 s action lasts 0.24 s

pytestmark = pytest.mark.skipif(
    not os.path.exists(CHROMIUM), reason="needs Debian's chromium (make test installs it)"
)


def _press(page, values):
    for value in values:
        page.keyboard.press("ArrowUp" if value > 0 else "ArrowDown")
        time.sleep(0.05)


def test_every_acknowledged_press_survives_a_kill_exactly_once(tmp_path):
    from playwright.sync_api import sync_playwright

    from teachermodel.app.trials import load_robot
    from teachermodel.cli import main
    from teachermodel.study import logs

    robot = load_robot(0, SCALE)  # a participant whose trial is long enough to kill it in
    who = next(
        p for p in (f"K{i:02d}" for i in range(1, 50)) if len(robot.plan(p, 1)[1][1].steps) >= 30
    )
    port = free_port()
    url = f"http://127.0.0.1:{port}"
    options = ("--trials", "1", "--time-scale", str(SCALE))
    server, token = start(tmp_path, port, *options)
    try:
        key = call(url, "/api/researcher/participants", {"participant": who}, token=token)[1]["key"]
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=CHROMIUM)
            page = browser.new_page()
            page.goto(f"{url}/feedback?key={key}")
            for session in ("practice", "T01"):
                page.wait_for_function(f"window.study && window.study.ready === '{session}'")
                page.click("#start")
            page.wait_for_function("window.study.trial !== null && window.study.session === 'T01'")
            _press(page, [1, -1, 1, 1])
            page.wait_for_function("window.study.outbox.pending() === 0")
            acked = page.evaluate("window.study.outbox.acked.slice()")
            server.send_signal(signal.SIGKILL)  # mid-trial: the robot is still moving
            server.wait()
            _press(page, [-1, -1, 1])  # the page queues these while the server is down
            page.wait_for_function("window.study.outbox.offline")
            assert page.evaluate("window.study.trial") is not None
            server, _ = start(tmp_path, port, *options)
            page.wait_for_function(
                "window.study.done && window.study.outbox.pending() === 0", timeout=60_000
            )
            sent = page.evaluate("window.study.presses")
            errors = page.evaluate("window.study.outbox.errors")
            browser.close()
    finally:
        server.terminate()
        server.wait(30)
    assert errors == []
    assert main(["app", "export", str(tmp_path)]) == 0
    presses = logs.load(tmp_path).presses
    t1 = [p for p in sent if p["session"] == "T01"]
    assert len(t1) == 7 and {p["id"] for p in t1[:4]} <= set(acked)
    assert len(presses) == len(t1)  # each once: none lost, none twice
    assert np.allclose(np.sort(presses["t"]), np.sort([p["t"] for p in t1]))
    assert sorted(presses["value"]) == sorted(p["value"] for p in t1)
