"""The study app's HTTP API: bad requests, retries, who may read what, incomplete trials,
the CLI's settings, and the oracle page's simulated teacher against `SimulatedTeacher`."""

from __future__ import annotations

import math
import sqlite3

import numpy as np
import pandas as pd
import pytest
from app_server import TOKEN, call, participant, serve

ATTRS = dict(frequency=0.7, delay=1.5, strictness=0.5, bias=0.6, accuracy=0.8)


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    with serve(tmp_path_factory.mktemp("api_study"), trials=2, time_scale=1.0) as s:
        yield s


@pytest.fixture(scope="module")
def key(served):
    return participant(served, "A01")


def _start(served, key, trial, session="T01"):
    status, answer = call(served.url, "/api/trials", {"id": trial, "session": session}, key=key)
    assert status == 200, answer
    steps = {s["session"]: s for s in call(served.url, "/api/plan", key=key)[1]["sessions"]}
    return steps[session]["steps"]


def _action(served, key, trial, k, step, t=None):
    body = {
        "trial": trial,
        "step": k,
        "state": step["state"],
        "action": step["action"],
        "t_start": step["t_start"] if t is None else t,
        "duration": step["duration"],
    }
    return call(served.url, "/api/actions", body, key=key)


def test_bad_requests_get_a_4xx_and_one_line_and_change_nothing(served, key):
    steps = _start(served, key, "trial-bad-1")
    assert _action(served, key, "trial-bad-1", 0, steps[0])[0] == 200
    before = served.store.dump()
    press = {"id": "press-bad-1", "trial": "trial-bad-1", "t": 0.5, "value": 1}
    bad = [
        (404, call(served.url, "/api/presses", press, key="not-a-key")),
        (422, call(served.url, "/api/presses", raw=b'{"id": "press-bad-1",', key=key)),
        (404, call(served.url, "/api/presses", {**press, "trial": "trial-never"}, key=key)),
        (422, call(served.url, "/api/presses", {**press, "t": -0.2}, key=key)),
        (422, call(served.url, "/api/presses", {**press, "value": 0}, key=key)),
        (422, call(served.url, "/api/presses", {**press, "extra": 1}, key=key)),
        (413, call(served.url, "/api/presses", raw=b" " * 100_000, key=key)),
        (404, call(served.url, "/api/trials", {"id": "trial-bad-2", "session": "T99"}, key=key)),
        (409, call(served.url, "/api/trials", {"id": "trial-bad-3", "session": "T01"}, key=key)),
        (409, _action(served, key, "trial-bad-1", 1, steps[1], t=0.0)),  # not after step 0
        (422, _action(served, key, "trial-bad-1", 1, {**steps[1], "state": 10**6})),
        (401, call(served.url, "/api/researcher/overview")),
        (404, call(served.url, "/api/nothing-here")),
        (405, call(served.url, "/api/presses", key=key)),
        (401, call(served.url, "/api/researcher/overview", token="wrong")),
        (401, call(served.url, "/api/researcher/participants", {"participant": "X"})),
        (
            422,
            call(served.url, "/api/researcher/participants", {"participant": "a b"}, token=TOKEN),
        ),
    ]
    for status, (got, answer) in bad:
        assert got == status, answer
        assert set(answer) == {"error"} and "\n" not in answer["error"] and answer["error"]
    assert served.store.dump() == before


def test_a_retried_request_is_stored_once(served):
    key = participant(served, "A02")  # (A01's trial runs: one trial at a time per person)
    steps = _start(served, key, "trial-retry-1", "T02")
    assert _action(served, key, "trial-retry-1", 0, steps[0]) == (200, {"stored": True})
    assert _action(served, key, "trial-retry-1", 0, steps[0]) == (200, {"stored": False})
    press = {"id": "press-retry-1", "trial": "trial-retry-1", "t": 0.4, "value": -1}
    assert call(served.url, "/api/presses", press, key=key) == (200, {"stored": True})
    assert call(served.url, "/api/presses", press, key=key) == (200, {"stored": False})
    status, answer = call(served.url, "/api/presses", {**press, "value": 1}, key=key)
    assert status == 409 and "different value" in answer["error"]
    rows = [p for p in served.store.dump()["presses"] if p["id"] == "press-retry-1"]
    assert len(rows) == 1 and rows[0]["value"] == -1


def test_a_participant_reaches_only_their_own_data(served, key):
    other = participant(served, "B01")
    steps = _start(served, other, "trial-other-1")
    assert _action(served, other, "trial-other-1", 0, steps[0])[0] == 200
    press = {"id": "press-cross-1", "trial": "trial-other-1", "t": 0.3, "value": 1}
    assert call(served.url, "/api/presses", press, key=key)[0] == 404  # not A01's trial
    assert call(served.url, "/api/plan", key=key)[1]["participant"] == "A01"
    assert call(served.url, "/api/researcher/overview", token=key)[0] == 401
    paths = call(served.url, "/openapi.json")[1]["paths"]
    readable = {p for p, ops in paths.items() if "get" in ops}
    assert readable == {"/api/plan", "/api/oracle", "/api/researcher/overview"}
    assert call(served.url, "/api/oracle", key=key)[1]["participant"] == "A01"


def test_the_database_is_sqlite_in_wal_mode(served):
    with sqlite3.connect(served.store.path) as conn:
        assert conn.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    conn.close()


def test_export_marks_incomplete_trials(served, key, tmp_path, cli):
    from teachermodel.study import logs

    exported = call(served.url, "/api/researcher/export", {}, token=TOKEN)
    assert exported[0] == 200 and exported[1]["incomplete"] >= 1 and exported[1]["reset"] == 0
    study = logs.load(served.store.path.parent)
    trials = pd.read_csv(served.store.path.parent / "trials.csv")
    assert not trials["complete"].any()  # no trial of this module was finished
    assert set(study.actions["session"]) == set(trials.loc[trials["exported"], "session"])
    assert {"A01-T01", "A02-T02", "B01-T01"} <= set(study.actions["session"])
    code, _, err = cli("app", "export", tmp_path)
    assert code == 2 and err.startswith("error: ") and err.count("\n") == 1


@pytest.mark.parametrize("content", [b"garbage", b"SQLite format 3\x00" + b"\xff" * 200])
def test_export_of_a_corrupt_database_is_one_line_and_writes_nothing(tmp_path, cli, content):
    (tmp_path / "study.sqlite").write_bytes(content)
    code, _, err = cli("app", "export", tmp_path)
    assert code == 2 and err.startswith("error: ") and err.count("\n") == 1, err
    assert "study.sqlite" in err
    assert [p.name for p in tmp_path.iterdir()] == ["study.sqlite"]
    assert (tmp_path / "study.sqlite").read_bytes() == content


def test_a_study_keeps_the_settings_of_its_first_run(tmp_path, cli):
    from teachermodel.app.cli import settings

    assert settings(str(tmp_path), trials=3, seed=None, time_scale=None)["trials"] == 3
    assert settings(str(tmp_path), trials=None, seed=None, time_scale=None) == {
        "trials": 3,
        "seed": 0,
        "time_scale": 1.0,
    }
    code, _, err = cli("app", tmp_path, "--trials", "4")
    assert code == 2 and "--trials 3, not 4" in err


def test_the_perfect_oracle_labels_exactly_the_optimal_actions(served, key):
    perfect = dict(frequency=1.0, delay=0.0, strictness=1.0, bias=0.5, accuracy=1.0)
    for replay in range(len(served.robot.trajectories)):
        status, answer = call(
            served.url, "/api/oracle/replay", {"attributes": perfect, "replay": replay}, key=key
        )
        assert status == 200
        ranks = [s.rank for s in served.robot.trajectories[replay].steps]
        assert [lab["value"] for lab in answer["labels"]] == [1 if r == 1 else -1 for r in ranks]
        assert [lab["t"] for lab in answer["labels"]] == [s["t_start"] for s in answer["steps"]]


def _study(rows):
    """A `logs.Study` of replays: rows of (group, session, steps, [(t, value), ...])."""
    from teachermodel.study import logs

    actions, presses = [], []
    for group, session, steps, labels in rows:
        actions += [
            (group, session, k, s.state, s.action, s.t_start, s.duration, s.rank, s.rank == 1.0)
            for k, s in enumerate(steps)
        ]
        presses += [(group, session, t, v) for t, v in labels]
    actions = pd.DataFrame(
        actions,
        columns=[
            "participant",
            "session",
            "step",
            "state",
            "action",
            "t_start",
            "duration",
            "rank",
            "optimal",
        ],
    )
    presses = pd.DataFrame(presses, columns=["participant", "session", "t", "value"])
    return logs.Study(
        actions.sort_values(["participant", "session", "step"], ignore_index=True),
        presses.sort_values(["participant", "session", "t"], ignore_index=True),
        None,
        logs.StudyConfig(),
        None,
        "",
    )


def test_the_oracle_page_reproduces_the_simulated_teachers_statistics(served, key):
    """Fixed slider values, 600 replays in 30 groups: the §4a statistics of the page's labels
    and of `SimulatedTeacher.feedback` on the same trajectories agree (Welch, |z| < 4)."""
    from teachermodel import feedback
    from teachermodel.study.extract import extract
    from teachermodel.training.teacher import SimulatedTeacher

    robot, groups, per_group = served.robot, 30, 20
    teacher = SimulatedTeacher(feedback.Attributes(**ATTRS), n_actions=5, kappa=math.inf)
    rng = np.random.default_rng(2024)
    page, direct = [], []
    for r in range(groups * per_group):
        status, answer = call(
            served.url, "/api/oracle/replay", {"attributes": ATTRS, "replay": r}, key=key
        )
        assert status == 200
        steps = robot.trajectories[r % len(robot.trajectories)].steps
        page.append(
            (
                f"G{r // per_group:02d}",
                f"R{r}",
                steps,
                [(lab["t"], lab["value"]) for lab in answer["labels"]],
            )
        )
        sign, delay = teacher.feedback(np.array([s.rank for s in steps]), rng)
        direct.append(
            (
                f"G{r // per_group:02d}",
                f"R{r}",
                steps,
                [(s.t_start + d, v) for s, v, d in zip(steps, sign, delay, strict=True) if v != 0],
            )
        )
    ours, theirs = extract(_study(page)), extract(_study(direct))
    for attribute in ATTRS:
        a, b = ours[attribute].to_numpy(), theirs[attribute].to_numpy()
        se = math.sqrt(a.var(ddof=1) / len(a) + b.var(ddof=1) / len(b))
        assert abs(a.mean() - b.mean()) <= 4 * se + 1e-12, attribute
    # and the page did run these attributes, not the perfect teacher it starts from
    assert ours["frequency"].mean() < 0.9 and ours["accuracy"].mean() < 0.9


def test_the_overview_and_export_of_a_study_without_trials(tmp_path):
    with serve(tmp_path, trials=1) as fresh:
        status, answer = call(fresh.url, "/api/researcher/overview", token=TOKEN)
        assert (status, answer["participants"]) == (200, [])
        status, answer = call(fresh.url, "/api/researcher/export", {}, token=TOKEN)
        assert status == 409 and "nothing to export yet" in answer["error"]
        participant(fresh, "N01")
        status, answer = call(fresh.url, "/api/researcher/overview", token=TOKEN)
        assert status == 200 and answer["participants"][0]["trials"] == []
