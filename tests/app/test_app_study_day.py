"""A study day in real headless Chromium (Debian's, driven by Playwright): a trial interrupted
by a closed tab is reported and reset by the researcher, one participant's two tabs cannot
run two trials at once, the slider page shows the saved values again, and a restarted server
keeps its researcher token (a second server on the study is refused)."""

from __future__ import annotations

import os

import pandas as pd
import pytest
from app_server import TOKEN, call, free_port, participant, serve, start

CHROMIUM = "/usr/bin/chromium"
SCALE = 0.15  # a 1.2 s action lasts 0.18 s: a 40-action trial 8 s
IDLE = 1.5  # a trial whose page is silent this long is interrupted (its page writes every 0.3 s)

pytestmark = pytest.mark.skipif(
    not os.path.exists(CHROMIUM), reason="needs Debian's chromium (make test installs it)"
)


@pytest.fixture(scope="module")
def browser():
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM)
        yield browser
        browser.close()


def _errors(page) -> list[str]:
    """The console errors and uncaught exceptions of ``page`` (a list that grows)."""
    found = []
    page.on(
        "console",
        lambda msg: (
            found.append(f"{msg.text} ({msg.location.get('url')})") if msg.type == "error" else None
        ),
    )
    page.on("pageerror", lambda exc: found.append(str(exc)))
    return found


def _run_trial(page, session):
    """Start ``session`` on a feedback page and wait until the page has sent all of it."""
    page.wait_for_function(f"window.study && window.study.ready === '{session}'")
    page.click("#start")
    page.wait_for_function(
        f"window.study.session === '{session}' && window.study.trial === null"
        " && window.study.outbox.pending() === 0",
        timeout=60_000,
    )


def test_an_interrupted_trial_is_reported_and_a_reset_lets_it_be_done_again(
    browser, tmp_path, capsys
):
    from teachermodel.cli import main

    with serve(tmp_path, trials=2, time_scale=SCALE, idle=IDLE) as served:
        key = participant(served, "I01")
        researcher = browser.new_page()
        researcher.goto(f"{served.url}/researcher?token={TOKEN}")
        context = browser.new_context()
        first = context.new_page()
        first.goto(f"{served.url}/feedback?key={key}")
        _run_trial(first, "practice")
        first.wait_for_function("window.study.ready === 'T01'")
        first.click("#start")
        first.wait_for_function("window.study.trial !== null")
        for arrow in ("ArrowUp", "ArrowDown"):
            first.keyboard.press(arrow)
        first.wait_for_function("window.study.outbox.pending() === 0")
        assert first.evaluate("window.study.trial") is not None  # still mid-trial
        first.close()  # the participant closes the tab

        again = context.new_page()
        again.goto(f"{served.url}/feedback?key={key}")
        again.wait_for_function("window.study && window.study.ready === 'T02'", timeout=20_000)
        notice = again.text_content("#notice")
        assert notice.startswith("Trial T01 was interrupted (the page was closed")
        assert "the researcher can reset it" in notice
        assert again.is_enabled("#start")

        researcher.reload()
        button = "button.reset[data-participant='I01'][data-session='T01']"
        researcher.wait_for_selector(button)
        researcher.click(button)
        researcher.wait_for_function(
            "document.getElementById('status').textContent.includes('was reset')"
        )
        assert "2 presses stay in the database as T01-reset1" in researcher.text_content("#status")
        # the participant's waiting page now offers T01 again, without the notice
        again.wait_for_function("window.study.ready === 'T01'", timeout=10_000)
        assert again.is_hidden("#notice")
        _run_trial(again, "T01")
        _run_trial(again, "T02")
        again.wait_for_function("window.study.done")
        errors = again.evaluate("window.study.outbox.errors")
        context.close()
        researcher.close()
    assert errors == []
    assert main(["app", "export", str(tmp_path)]) == 0
    assert "(1 incomplete, 1 reset: not exported)" in capsys.readouterr().out
    trials = pd.read_csv(tmp_path / "trials.csv").set_index("session")
    assert list(trials.index) == ["I01-T01", "I01-T01-reset1", "I01-T02"]
    assert list(trials["reset"]) == [False, True, False]
    assert list(trials["complete"]) == [True, False, True]
    assert trials.loc["I01-T01-reset1", "presses"] == 2
    presses = pd.read_csv(tmp_path / "presses.csv")
    assert "I01-T01-reset1" not in set(presses["session"])
    assert main(["app", "export", "--with-reset", str(tmp_path)]) == 0
    presses = pd.read_csv(tmp_path / "presses.csv")
    assert (presses["session"] == "I01-T01-reset1").sum() == 2


def test_two_tabs_of_one_participant_run_one_trial_at_a_time(browser, tmp_path):
    with serve(tmp_path, trials=1, time_scale=SCALE, idle=IDLE) as served:
        key = participant(served, "W01")
        context = browser.new_context()
        tabs = [context.new_page(), context.new_page()]
        for tab in tabs:
            tab.goto(f"{served.url}/feedback?key={key}")
            tab.wait_for_function("window.study && window.study.ready === 'practice'")
        tabs[0].click("#start")
        tabs[0].wait_for_function("window.study.trial !== null")
        tabs[1].click("#start")  # the same trial, in the second tab: refused
        tabs[1].wait_for_function("window.study.blocked === 'practice'")
        assert "running in another page" in tabs[1].text_content("#notice")
        assert "running in another tab or window" in tabs[1].text_content("#notice")
        assert tabs[1].is_disabled("#start")
        assert tabs[1].evaluate("window.study.trial") is None
        tabs[0].wait_for_function("window.study.ready === 'T01'", timeout=30_000)
        tabs[1].wait_for_function("window.study.ready === 'T01'")  # the other tab goes on
        tabs[1].click("#start")
        tabs[1].wait_for_function("window.study.trial !== null")
        tabs[0].wait_for_function("window.study.blocked === 'T01'")  # the waiting tab sees it
        assert tabs[0].is_disabled("#start") and tabs[0].evaluate("window.study.trial") is None
        assert "Trial T01 is running in another tab" in tabs[0].text_content("#notice")
        tabs[1].wait_for_function("window.study.done", timeout=30_000)
        tabs[0].wait_for_function("window.study.done")
        context.close()
        trials = served.store.dump()["trials"]
    assert sorted(t["session"] for t in trials) == ["T01", "practice"]
    assert all(t["finished"] is not None for t in trials)


def test_the_slider_page_shows_the_saved_values_again(browser, tmp_path):
    with serve(tmp_path, trials=1, time_scale=SCALE) as served:
        key = participant(served, "O01")
        page = browser.new_page()
        errors = _errors(page)
        page.goto(f"{served.url}/oracle?key={key}")
        page.wait_for_function("window.oracle && window.oracle.replays > 0")
        html = page.request.get(f"{served.url}/oracle").text()
        assert 'type="range"' in html and "max=" not in html  # the ranges are the server's:
        assert page.eval_on_selector("#s-delay", "e => [e.min, e.max, e.step]") == [
            "0",
            "0.45",
            "0.0075",
        ]  # 3 s and 0.05 s at this time scale
        assert page.eval_on_selector("#s-frequency", "e => e.value") == "1"  # the oracle
        for name, value in (("frequency", "0.7"), ("delay", "0.3"), ("accuracy", "0.9")):
            page.fill(f"#s-{name}", value)
        page.click("#save")
        page.wait_for_function("window.oracle.saved && window.oracle.outbox.pending() === 0")
        assert page.text_content("#status") == "Saved. Thank you!"
        page.fill("#s-bias", "0.6")
        page.wait_for_function("!window.oracle.saved")
        assert "Changed since your last save" in page.text_content("#status")
        page.reload()  # without saving the bias: the saved values come back
        page.wait_for_function("window.oracle && window.oracle.replays > 0")
        shown = page.evaluate("NAMES.map((n) => document.getElementById('s-' + n).value)")
        assert [float(v) for v in shown] == [0.7, 0.3, 1.0, 0.5, 0.9]
        assert "Your saved values are shown" in page.text_content("#status")
        assert page.text_content("#v-delay") == "0.30 s"

        wrong = browser.new_page()
        wrong.goto(f"{served.url}/oracle?key=not-a-key")
        wrong.wait_for_function("document.getElementById('status').textContent !== ''")
        assert "unknown participant key" in wrong.text_content("#status")
        assert wrong.is_disabled("#save")
        wrong.close()
        page.close()
    assert [e for e in errors if "favicon" not in e] == []


def test_a_restarted_server_keeps_its_token_and_a_second_one_is_refused(browser, tmp_path, cli):
    port = free_port()
    options = ("--trials", "1", "--time-scale", str(SCALE))
    server, token = start(tmp_path, port, *options)
    try:
        url = f"http://127.0.0.1:{port}"
        page = browser.new_page()
        errors = _errors(page)
        page.goto(f"{url}/researcher?token={token}")
        page.wait_for_function("window.overview")
        assert page.get_attribute("#new-participant", "pattern") == r"[A-Za-z0-9._\-]{1,40}"
        for typed, valid in (("a b", False), ("P<1>", False), ("P01.b_c-d", True)):
            page.fill("#new-participant", typed)
            assert page.eval_on_selector("#new-participant", "e => e.checkValidity()") is valid
        page.fill("#new-participant", "R01")
        page.click("#add")
        page.wait_for_function(
            "document.getElementById('status').textContent.includes('participant R01:')"
        )
        page.fill("#new-participant", "r01")
        page.click("#add")
        page.wait_for_function(
            "document.getElementById('status').textContent.includes('differs only in case')"
        )
        assert len(call(url, "/api/researcher/overview", token=token)[1]["participants"]) == 1

        code, out, err = cli("app", tmp_path, "--port", "0")
        assert code == 2 and out == "" and err.count("\n") == 1
        assert f"at {url} (process {server.pid})" in err

        server.terminate()
        server.wait(30)
        page.wait_for_function(
            "document.getElementById('status').textContent.startsWith('error:')", timeout=15_000
        )  # the tab noticed
        server, again = start(tmp_path, port, *options)
        assert again == token
        page.evaluate("window.overview = null")  # the open tab's next refresh works
        page.wait_for_function("window.overview !== null", timeout=15_000)
        assert page.text_content("#status") == ""
        assert [p["participant"] for p in page.evaluate("window.overview.participants")] == ["R01"]
        page.close()
    finally:
        server.terminate()
        server.wait(30)
    assert [
        e
        for e in errors
        if "favicon" not in e and "Failed to fetch" not in e and "ERR_CONNECTION_REFUSED" not in e
    ] == []
