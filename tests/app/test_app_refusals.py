"""The study app refuses what a study day would otherwise let in, and changes nothing when it
does: press and action times outside their trial's span, loosely typed JSON, slider and
self-report values outside the sliders' ranges, a second trial while one runs, writes to a
reset trial; and what it accepts instead: a self-report's history, a reset trial done again,
ids whatever their case, one server per study."""

from __future__ import annotations

import os
import time

import pandas as pd
import pytest
from app_server import TOKEN, call, participant, serve

IDLE = 0.5  # seconds of silence after which these tests' unfinished trials are interrupted
PERFECT = dict(frequency=1.0, delay=0.0, strictness=1.0, bias=0.5, accuracy=1.0)


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    with serve(tmp_path_factory.mktemp("refusals"), trials=2, time_scale=1.0, idle=IDLE) as s:
        yield s


def _start(served, key, trial, session="T01"):
    """Start ``session`` as ``trial``; its steps as the plan gives them."""
    status, answer = call(served.url, "/api/trials", {"id": trial, "session": session}, key=key)
    assert status == 200, answer
    plan = {s["session"]: s for s in call(served.url, "/api/plan", key=key)[1]["sessions"]}
    return plan[session]["steps"]


def _action(trial, k, recorded, **change):
    return {
        "trial": trial,
        "step": k,
        "state": recorded["state"],
        "action": recorded["action"],
        "t_start": recorded["t_start"],
        "duration": recorded["duration"],
        **change,
    }


def _refused(served, requests):
    """Each ``(status, path, body, who)`` is answered with that status and one line, and the
    database is the same afterwards."""
    before = served.store.dump()
    for status, path, body, who in requests:
        got, answer = call(served.url, path, body, **who)
        assert got == status, (path, body, answer)
        assert set(answer) == {"error"} and answer["error"] and "\n" not in answer["error"]
    assert served.store.dump() == before


def _statuses(served, key):
    return {
        s["session"]: s["status"] for s in call(served.url, "/api/plan", key=key)[1]["sessions"]
    }


def test_presses_and_actions_must_lie_within_the_trials_span_in_strict_types(served):
    from teachermodel.model import spec

    key = participant(served, "S01")
    steps = _start(served, key, "trial-span-1")
    assert call(served.url, "/api/actions", _action("trial-span-1", 0, steps[0]), key=key)[0] == 200
    span = steps[-1]["t_start"] + steps[-1]["duration"] + spec.load().attribution.max_delay
    press = {"id": "press-span-1", "trial": "trial-span-1", "t": 0.5, "value": 1}
    last = len(steps) - 1
    me = {"key": key}
    _refused(
        served,
        [
            (422, "/api/presses", {**press, "t": 86_400.0}, me),  # an abandoned trial's press
            (422, "/api/presses", {**press, "t": span + 0.01}, me),
            (422, "/api/presses", {**press, "t": 1_500.0}, me),  # a controller sending ms
            (422, "/api/presses", {**press, "t": "1.5"}, me),
            (422, "/api/presses", {**press, "t": True}, me),
            (422, "/api/presses", {**press, "value": True}, me),
            (422, "/api/presses", {**press, "value": 1.0}, me),
            (422, "/api/presses", {**press, "value": "1"}, me),
            (422, "/api/presses", {**press, "id": 12345678}, me),
            (422, "/api/actions", _action("trial-span-1", 1, steps[1], step=1.0), me),
            (422, "/api/actions", _action("trial-span-1", 1, steps[1], t_start="1.3"), me),
            (422, "/api/actions", _action("trial-span-1", 1, steps[1], state=True), me),
            (
                422,
                "/api/actions",
                _action(
                    "trial-span-1", last, steps[last], t_start=span - steps[last]["duration"] + 0.01
                ),
                me,
            ),
            (
                422,
                "/api/actions",
                _action(
                    "trial-span-1", last + 1, steps[last], t_start=steps[last]["t_start"] + 2.0
                ),
                me,
            ),
            (422, "/api/trials", {"id": "trial-span-2", "session": 1}, me),
        ],
    )
    # the bounds themselves are inside, and a JSON integer is a number
    assert call(served.url, "/api/presses", {**press, "t": span}, key=key)[0] == 200
    assert (
        call(served.url, "/api/presses", {**press, "id": "press-span-2", "t": 1}, key=key)[0] == 200
    )
    late = _action("trial-span-1", last, steps[last], t_start=span - steps[last]["duration"])
    assert call(served.url, "/api/actions", late, key=key)[0] == 200


def test_slider_and_self_report_values_must_lie_within_the_sliders_ranges(served):
    from teachermodel.app.server import SLIDERS, slider_ranges

    key = participant(served, "S02")
    ranges = call(served.url, "/api/oracle", key=key)[1]["ranges"]
    assert ranges == slider_ranges(1.0) and ranges["delay"]["max"] == SLIDERS["delay"][1]
    assert slider_ranges(0.15)["delay"] == {"min": 0.0, "max": 0.45, "step": 0.0075}
    event = {"id": "event-range-1", "t": 1.0, "attribute": "frequency", "value": 0.5}
    report = {"id": "report-range-1", **PERFECT}
    me = {"key": key}
    _refused(
        served,
        [
            (422, "/api/slider-events", {**event, "value": 7.0}, me),
            (422, "/api/slider-events", {**event, "attribute": "delay", "value": 3.01}, me),
            (422, "/api/slider-events", {**event, "value": -0.01}, me),
            (422, "/api/slider-events", {**event, "value": True}, me),
            (422, "/api/self-report", {**report, "delay": 9.5}, me),
            (422, "/api/self-report", {**report, "frequency": 1.5}, me),
            (422, "/api/self-report", {**report, "bias": "0.5"}, me),
            (422, "/api/oracle/replay", {"attributes": {**PERFECT, "delay": 9.5}, "replay": 0}, me),
        ],
    )
    assert (
        call(
            served.url, "/api/slider-events", {**event, "attribute": "delay", "value": 3.0}, key=key
        )[0]
        == 200
    )
    assert call(served.url, "/api/self-report", {**report, "delay": 3.0}, key=key)[0] == 200


def test_a_replaced_self_report_keeps_its_history(served, tmp_path):
    from teachermodel.app import export

    key = participant(served, "S03")
    steps = _start(served, key, "trial-history-1")
    assert (
        call(served.url, "/api/actions", _action("trial-history-1", 0, steps[0]), key=key)[0] == 200
    )
    first = {"id": "report-history-1", **PERFECT, "frequency": 0.4}
    second = {"id": "report-history-2", **PERFECT, "frequency": 0.6, "delay": 1.25}
    assert call(served.url, "/api/self-report", first, key=key) == (200, {"stored": True})
    assert call(served.url, "/api/self-report", second, key=key) == (200, {"stored": True})
    assert call(served.url, "/api/self-report", first, key=key) == (200, {"stored": False})
    assert call(served.url, "/api/oracle", key=key)[1]["saved"] == {a: second[a] for a in PERFECT}
    tables = export.write(tmp_path, served.store, served.robot.task)
    saves = pd.read_csv(tmp_path / "self_report_saves.csv")
    mine = saves[saves["participant"] == "S03"]
    assert list(mine["frequency"]) == [0.4, 0.6] and mine["saved"].is_monotonic_increasing
    reports = tables.self_reports.set_index("participant")
    assert reports.loc["S03", "frequency"] == 0.6 and reports.loc["S03", "delay"] == 1.25


def test_one_participant_runs_one_trial_at_a_time(served):
    key = participant(served, "S04")
    steps = _start(served, key, "trial-once-1")
    assert _statuses(served, key) == {"practice": "new", "T01": "running", "T02": "new"}
    _refused(
        served,
        [  # a second tab of the same participant
            (409, "/api/trials", {"id": "trial-once-2", "session": "T02"}, {"key": key}),
            (409, "/api/trials", {"id": "trial-once-3", "session": "T01"}, {"key": key}),
        ],
    )
    other = participant(served, "S05")  # another participant is not held up
    _start(served, other, "trial-once-4")
    time.sleep(IDLE + 0.1)  # S04's page fell silent: the trial was interrupted
    assert _statuses(served, key)["T01"] == "interrupted"
    _refused(
        served, [(409, "/api/trials", {"id": "trial-once-6", "session": "T01"}, {"key": key})]
    )  # until the researcher resets it
    assert (
        "already started (the researcher can reset it)"
        in call(served.url, "/api/trials", {"id": "trial-once-6", "session": "T01"}, key=key)[1][
            "error"
        ]
    )
    _start(served, key, "trial-once-5", "T02")
    assert call(served.url, "/api/actions", _action("trial-once-5", 0, steps[0]), key=key)[0] == 200
    assert call(served.url, "/api/trials/trial-once-5/finish", {}, key=key)[0] == 200
    assert _statuses(served, key) == {"practice": "new", "T01": "interrupted", "T02": "finished"}


def test_a_reset_trial_keeps_its_presses_apart_and_can_be_done_again(served, tmp_path):
    from teachermodel.app import export

    key = participant(served, "S06")
    steps = _start(served, key, "trial-reset-1")
    for k in range(3):
        assert (
            call(served.url, "/api/actions", _action("trial-reset-1", k, steps[k]), key=key)[0]
            == 200
        )
    press = {"id": "press-reset-1", "trial": "trial-reset-1", "t": 0.7, "value": -1}
    assert call(served.url, "/api/presses", press, key=key)[0] == 200
    reset = {"participant": "S06", "session": "T01"}
    path = "/api/researcher/trials/reset"
    _refused(
        served,
        [
            (409, path, reset, {"token": TOKEN}),  # still running
            (401, path, reset, {}),
            (404, path, {**reset, "participant": "S99"}, {"token": TOKEN}),
            (404, path, {**reset, "session": "T02"}, {"token": TOKEN}),
            (422, path, {**reset, "participant": "S 06"}, {"token": TOKEN}),
        ],
    )
    time.sleep(IDLE + 0.1)
    assert call(served.url, path, {**reset, "participant": "s06"}, token=TOKEN) == (
        200,
        {"participant": "S06", "session": "T01", "renamed": "T01-reset1", "presses": 1},
    )
    assert _statuses(served, key)["T01"] == "new"
    _refused(
        served,
        [  # the old trial's page cannot add to it any more
            (409, "/api/presses", {**press, "id": "press-reset-2"}, {"key": key}),
            (409, "/api/actions", _action("trial-reset-1", 3, steps[3]), {"key": key}),
        ],
    )
    assert call(served.url, "/api/presses", press, key=key) == (200, {"stored": False})
    _start(served, key, "trial-reset-2")  # done again
    assert (
        call(served.url, "/api/actions", _action("trial-reset-2", 0, steps[0]), key=key)[0] == 200
    )
    assert call(served.url, "/api/trials/trial-reset-2/finish", {}, key=key)[0] == 200

    shown = {
        p["participant"]: p
        for p in call(served.url, "/api/researcher/overview", token=TOKEN)[1]["participants"]
    }["S06"]
    assert (shown["resets"], shown["trials_started"], shown["trials_finished"]) == (1, 1, 1)
    assert shown["trials"] == [{"session": "T01", "status": "finished"}]
    plain = export.write(tmp_path, served.store, served.robot.task)
    trials = pd.read_csv(tmp_path / "trials.csv").set_index("session")
    assert trials.loc["S06-T01-reset1", "reset"] and not trials.loc["S06-T01-reset1", "exported"]
    assert trials.loc["S06-T01", "complete"] and not trials.loc["S06-T01", "reset"]
    assert "S06-T01-reset1" not in set(plain.actions["session"])
    assert "S06-T01-reset1" not in set(plain.presses["session"])
    kept = export.write(tmp_path, served.store, served.robot.task, with_reset=True)
    assert len(kept.presses[kept.presses["session"] == "S06-T01-reset1"]) == 1
    assert (kept.actions["session"] == "S06-T01-reset1").sum() == 3


def test_participant_ids_are_compared_whatever_the_case(served):
    key = participant(served, "CaseP01")
    before = served.store.dump()
    status, answer = call(
        served.url, "/api/researcher/participants", {"participant": "casep01"}, token=TOKEN
    )
    assert (status, answer) == (200, {"participant": "CaseP01", "key": key})
    assert served.store.dump() == before


def test_a_token_the_lab_gives_must_be_long_enough(tmp_path, cli):
    code, _, err = cli("app", tmp_path, "--token", "short")
    assert code == 2 and err.startswith("error: ") and err.count("\n") == 1 and "--token" in err


def test_a_second_server_on_a_study_is_refused(tmp_path, cli):
    from teachermodel.app.cli import SERVER_NAME, claim, settings

    held = claim(str(tmp_path))
    try:
        (tmp_path / SERVER_NAME).write_text('{"url": "http://127.0.0.1:8123", "pid": 4321}\n')
        code, out, err = cli("app", tmp_path, "--port", "0")
        assert code == 2 and out == "" and err.count("\n") == 1, err
        assert "another server already serves this study at http://127.0.0.1:8123 " in err
        assert "(process 4321)" in err
    finally:
        os.close(held)
    os.close(claim(str(tmp_path)))  # the lock goes with the process (or descriptor) holding it
    settings(str(tmp_path), trials=1, seed=None, time_scale=None)
    code, _, err = cli("app", tmp_path, "--trials", "2")  # refused after taking the lock:
    assert code == 2 and "--trials 1, not 2" in err
    os.close(claim(str(tmp_path)))  # which it gave back


def test_app_help_names_the_short_form_and_the_defaults(cli):
    code, out, _ = cli("app", "--help")
    assert code == 0 and "app STUDY_DIR [OPTIONS]" in " ".join(out.split())
    code, out, _ = cli("app", "serve", "--help")
    text = " ".join(out.replace("│", " ").split())
    assert code == 0 and "10, or the study's" in text and "STUDY_DIR/posterior.nc" in text
