"""The study app in real headless Chromium (Debian's, driven by Playwright): two participants
at once do the practice and two trials with key presses, move the five sliders and save;
the export is a study that `logs.load` accepts, holds the presses sent, and `fit` fits."""

from __future__ import annotations

import os
import shutil

import numpy as np
import pytest
from app_server import TOKEN, call, serve

CHROMIUM = "/usr/bin/chromium"
SCALE = 0.15  # a 1.2 s action lasts 0.18 s: the practice 1.2 s, a 40-action trial 8 s
SLIDERS = {  # per participant: where each slider is moved, in this order (the first twice;
    # the delay in seconds of this time scale, on its slider's 0 to 0.45 s in steps of 7.5 ms)
    "P01": [
        ("frequency", 0.9),
        ("frequency", 0.8),
        ("delay", 0.3),
        ("strictness", 0.6),
        ("bias", 0.6),
        ("accuracy", 0.85),
    ],
    "P02": [
        ("frequency", 0.5),
        ("frequency", 0.65),
        ("delay", 0.375),
        ("strictness", 0.75),
        ("bias", 0.45),
        ("accuracy", 0.95),
    ],
}
SCREENSHOTS = os.environ.get("TEACHERMODEL_APP_SCREENSHOTS")  # a folder: copy the PNGs there

pytestmark = pytest.mark.skipif(
    not os.path.exists(CHROMIUM), reason="needs Debian's chromium (make test installs it)"
)


def _press_during_trials(pages, sent, screenshot=None):
    """Start the next trial on every page, press +1/−1 twice on each, let it end."""
    for page in pages.values():
        page.wait_for_function("window.study && window.study.ready")
    sessions = {who: page.evaluate("window.study.ready") for who, page in pages.items()}
    for page in pages.values():
        page.click("#start")
    for page in pages.values():
        page.wait_for_function("window.study.trial !== null")
    for i in range(2):
        for who, page in pages.items():
            value = 1 if (i + len(who)) % 2 else -1
            before, count = page.evaluate("[window.study.clock(), window.study.presses.length]")
            page.keyboard.press("ArrowUp" if value > 0 else "ArrowDown")
            after, now = page.evaluate("[window.study.clock(), window.study.presses.length]")
            if now > count:  # (on a slow machine the trial may be over: the page ignores the key)
                sent.append((who, sessions[who], before, after, value))
    if screenshot:
        pages["P01"].screenshot(path=screenshot)
    for page in pages.values():
        page.wait_for_function(
            "window.study.trial === null && window.study.outbox.pending() === 0", timeout=30_000
        )
    return sessions


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """Run the whole study in the browser once; return what the tests look at."""
    from playwright.sync_api import sync_playwright

    from teachermodel.cli import main

    study_dir = tmp_path_factory.mktemp("app_study")
    shots = tmp_path_factory.mktemp("screenshots")
    sent = []
    with serve(study_dir, trials=2, time_scale=SCALE) as served, sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM)
        researcher = browser.new_context(viewport={"width": 1100, "height": 900}).new_page()
        researcher.goto(f"{served.url}/researcher?token={TOKEN}")
        for who in ("P01", "P02"):
            researcher.fill("#new-participant", who)
            researcher.click("#add")
            researcher.wait_for_function(
                f"document.getElementById('status').textContent.includes('participant {who}')"
            )
        keys = {
            p["participant"]: p["key"]
            for p in call(served.url, "/api/researcher/overview", token=TOKEN)[1]["participants"]
        }
        pages = {}
        for who, key in keys.items():  # one browser context each: two separate browsers
            pages[who] = browser.new_context(viewport={"width": 900, "height": 700}).new_page()
            pages[who].goto(f"{served.url}/feedback?key={key}")
        played = [
            _press_during_trials(pages, sent, shots / "app-feedback.png" if k == 2 else None)
            for k in range(3)
        ]
        plans = {who: page.evaluate("window.study.sessions") for who, page in pages.items()}
        bodies = {who: page.evaluate("window.study.presses") for who, page in pages.items()}
        errors = [page.evaluate("window.study.outbox.errors") for page in pages.values()]
        for who, page in pages.items():
            page.click("#oracle-link")
            page.wait_for_function("window.oracle && window.oracle.replays > 0")
            for attribute, value in SLIDERS[who]:
                page.fill(f"#s-{attribute}", str(value))  # fires input and change
            page.click("#save")
            page.wait_for_function("window.oracle.saved && window.oracle.outbox.pending() === 0")
        pages["P01"].wait_for_function("window.oracle.labelsShown > 0")
        pages["P01"].screenshot(path=shots / "app-oracle.png")

        errors += [page.evaluate("window.oracle.outbox.errors") for page in pages.values()]
        assert main(["app", "export", str(study_dir)]) == 0
        tree = _fit(study_dir)
        researcher.reload()
        researcher.wait_for_function("window.overview && window.overview.posterior_file")
        researcher.screenshot(path=shots / "app-researcher.png", full_page=True)
        browser.close()
    if SCREENSHOTS:
        for png in shots.iterdir():
            shutil.copy(png, SCREENSHOTS)
    return {
        "dir": study_dir,
        "sent": sent,
        "played": played,
        "plans": plans,
        "tree": tree,
        "bodies": bodies,
        "errors": errors,
        "shots": shots,
    }


def _fit(study_dir):
    from teachermodel.model import fit_study, make_config, posterior
    from teachermodel.study import logs

    config = make_config(chains=1, warmup=30, draws=30, predictive_draws=10, prior_draws=20)
    tree = fit_study(logs.load(study_dir), config, seed=0, progress_bar=False)
    posterior.save(tree, study_dir / "posterior.nc")
    return tree


def test_the_pages_got_no_errors(run):
    assert run["errors"] == [[], [], [], []]


def test_export_is_a_study_with_the_presses_sent(run):
    from teachermodel.study import logs

    study = logs.load(run["dir"])
    assert study.participants == ("P01", "P02")
    assert set(study.actions["session"]) == {f"{p}-T0{k}" for p in ("P01", "P02") for k in (1, 2)}
    assert study.config.env_id == "teachermodel/CatchSphero-v0"
    trials = study.actions.groupby("session").size()
    sent = [s for s in run["sent"] if s[1] != "practice"]  # the practice is not data
    assert len(study.presses) == len(sent) > 0
    for who, session, before, after, value in sent:  # the key went down between the two
        mine = study.presses[
            (study.presses["session"] == f"{who}-{session}") & (study.presses["value"] == value)
        ]["t"].to_numpy()
        assert np.any((mine >= before - 0.001) & (mine <= after + 0.001)), (who, session)
    for who, bodies in run["bodies"].items():  # what each page sent, as stored
        bodies = [b for b in bodies if b["session"] != "practice"]
        stored = study.presses[study.presses["participant"] == who]
        assert len(bodies) == len(stored)
        assert np.abs(np.sort([b["t"] for b in bodies]) - np.sort(stored["t"])).max() < 0.05
    assert (trials > 0).all()


def test_actions_follow_the_trial_clock(run):
    from teachermodel.study import logs

    actions = logs.load(run["dir"]).actions
    for _, session in actions.groupby("session"):
        nominal = np.arange(len(session)) * 1.3 * SCALE  # (1.2 s + 0.1 s gap), a catch longer
        assert session["t_start"].iloc[0] < 0.1
        assert np.all(session["t_start"].to_numpy() >= nominal - 1e-9)


def test_two_participants_do_not_mix(run):
    import pandas as pd

    trials = pd.read_csv(run["dir"] / "trials.csv")
    assert trials["complete"].all() and len(trials) == 4
    for who, sessions in run["plans"].items():
        assert sessions == ["practice", "T01", "T02"]
        assert set(trials.loc[trials["participant"] == who, "session"]) == {
            f"{who}-T01",
            f"{who}-T02",
        }


def test_sliders_are_the_self_reports_and_their_path_is_logged(run):
    import pandas as pd

    from teachermodel.study import logs

    reports = logs.load(run["dir"]).self_reports.set_index("participant")
    moves = pd.read_csv(run["dir"] / "slider_events.csv")
    for who, sliders in SLIDERS.items():
        for attribute, value in dict(sliders).items():  # the last value of each
            assert reports.loc[who, attribute] == pytest.approx(value)
        mine = moves[moves["participant"] == who]
        assert list(zip(mine["attribute"], mine["value"], strict=True)) == sliders
        assert mine["t"].is_monotonic_increasing


def test_fit_fits_the_export(run):
    attributes = run["tree"]["posterior"]["attributes"]
    assert [str(p) for p in attributes["participant"].values] == ["P01", "P02"]
    assert np.isfinite(attributes.values).all()


def test_screenshots_of_the_pages(run):
    for name in ("app-feedback.png", "app-oracle.png", "app-researcher.png"):
        data = (run["shots"] / name).read_bytes()
        assert data.startswith(b"\x89PNG") and len(data) > 5_000
