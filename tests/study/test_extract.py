"""The §4.2 extraction against hand-computed values and a slow, obvious reference."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from teachermodel.study import logs
from teachermodel.study.extract import ExtractionWarning, extract, net_feedback

GOOD = Path(__file__).parents[1] / "data" / "good_study"
COLUMNS = ["participant", "frequency", "delay", "strictness", "bias", "accuracy"]


def study(tmp_path, actions, presses):
    """A loaded study from action rows (participant, session, t_start, rank[, duration])
    and press rows (participant, session, t, value); steps follow the row order."""
    rows = [
        dict(
            zip(
                ["participant", "session", "t_start", "rank", "duration"],
                (*row, 1.2)[:5],
                strict=True,
            )
        )
        for row in actions
    ]
    frame = pd.DataFrame(rows)
    frame["step"] = frame.groupby(["participant", "session"]).cumcount()
    frame["state"] = 0
    frame["action"] = 0
    frame["optimal"] = frame["rank"] == 1.0
    press = pd.DataFrame(presses, columns=["participant", "session", "t", "value"])
    press = press.astype({"participant": str, "session": str, "t": float, "value": int})
    return logs.load(logs.write(tmp_path / "study", frame, press))


def row(table, who):
    return table.set_index("participant").loc[who]


def test_good_study_by_hand():
    # 007: windows [0, 2.2] [2.5, 4.7] [5, 7.2] and [0, 2.2] [2.5, 4.7]; f = + - - | + -.
    # 12: f = +, 0 -> no -1, strictness undefined.
    with pytest.warns(ExtractionWarning, match=r"'12'.*net feedback -1; strictness"):
        table = extract(logs.load(GOOD))
    assert list(table.columns) == COLUMNS
    assert list(table["participant"]) == ["007", "12"]
    a = row(table, "007")
    assert a["frequency"] == 1.0
    assert a["delay"] == pytest.approx((0.5 + 0.5 + 0.75 + 0.5 + 0.6) / 5)
    assert a["strictness"] == pytest.approx(0.5 * (1.0 + (0.75 + 1.0 + 0.5) / 3))
    assert a["bias"] == 0.5
    assert a["accuracy"] == 1.0
    b = row(table, "12")
    assert (b["frequency"], b["delay"], b["bias"], b["accuracy"]) == (0.5, 0.5, 0.5, 0.5)
    assert math.isnan(b["strictness"])


def test_overlapping_windows_count_a_press_for_each(tmp_path):
    # windows [0, 2.2] and [1.5, 3.7]; the press at 2.0 lies in both
    s = study(tmp_path, [("p", "s", 0.0, 1.0), ("p", "s", 1.5, 0.5)], [("p", "s", 2.0, 1)])
    net, delay = net_feedback(s)
    assert net.tolist() == [1, 1]
    assert delay.tolist() == [0.5]  # latest action started before: t = 1.5
    with pytest.warns(ExtractionWarning, match="-1; strictness"):
        r = row(extract(s), "p")
    assert r["frequency"] == 1.0
    assert r["accuracy"] == 0.5  # the +1 on the rank-0.5 action is wrong
    assert r["bias"] == 0.5 + 0.5 * (2 / 2 - 1 / 2)


def test_window_is_closed_at_both_ends(tmp_path):
    s = study(
        tmp_path,
        [("p", "s", 0.0, 1.0), ("p", "s", 10.0, 0.0, 2.0)],
        [("p", "s", 0.0, 1), ("p", "s", 13.0, -1)],
    )
    net, _ = net_feedback(s)
    assert net.tolist() == [1, -1]  # at t_0 exactly, and at t_1 + d_1 + 1 exactly


def test_ties_give_zero(tmp_path):
    s = study(
        tmp_path,
        [("p", "s", 0.0, 1.0), ("p", "s", 5.0, 0.0)],
        [("p", "s", 0.3, 1), ("p", "s", 0.6, -1), ("p", "s", 5.5, -1)],
    )
    net, _ = net_feedback(s)
    assert net.tolist() == [0, -1]
    with pytest.warns(ExtractionWarning, match=r"'p'.*\+1; strictness"):
        r = row(extract(s), "p")
    assert r["frequency"] == 0.5
    assert r["delay"] == pytest.approx((0.3 + 0.6 + 0.5) / 3)  # tied presses still have delays
    assert r["accuracy"] == 0.5
    assert r["bias"] == 0.5 + 0.5 * (0 - 0.5)


def test_duplicate_presses_count_twice(tmp_path):
    # +1 twice at the same time beats one -1
    s = study(
        tmp_path,
        [("p", "s", 0.0, 0.25), ("p", "s", 5.0, 0.0)],
        [("p", "s", 0.4, 1), ("p", "s", 0.4, 1), ("p", "s", 0.8, -1), ("p", "s", 5.2, -1)],
    )
    net, delay = net_feedback(s)
    assert net.tolist() == [1, -1]
    assert delay.tolist() == pytest.approx([0.4, 0.4, 0.8, 0.2])
    r = row(extract(s), "p")
    assert r["strictness"] == pytest.approx(0.5 * (0.25 + 1.0))
    assert r["delay"] == pytest.approx(1.8 / 4)
    assert r["accuracy"] == 0.5  # the +1 on the non-optimal action is wrong


def test_presses_before_the_first_action_leave_the_delay_mean(tmp_path):
    # 3.0 is before every action; 5.0 is exactly at t_0 (in its window, but no t_i < 5.0)
    s = study(
        tmp_path,
        [("p", "s", 5.0, 1.0), ("p", "s", 8.0, 0.0)],
        [("p", "s", 3.0, -1), ("p", "s", 5.0, 1), ("p", "s", 8.5, -1)],
    )
    net, delay = net_feedback(s)
    assert net.tolist() == [1, -1]
    assert np.isnan(delay[:2]).all() and delay[2] == 0.5
    with pytest.warns(ExtractionWarning, match=r"'p': 2 press\(es\) at or before the first"):
        r = row(extract(s), "p")
    assert r["delay"] == 0.5
    assert (r["frequency"], r["strictness"], r["bias"], r["accuracy"]) == (1.0, 1.0, 0.5, 1.0)


def test_only_early_presses_make_delay_undefined(tmp_path):
    s = study(tmp_path, [("p", "s", 5.0, 1.0)], [("p", "s", 4.0, 1)])
    with pytest.warns(ExtractionWarning) as caught:
        r = row(extract(s), "p")
    assert math.isnan(r["delay"]) and r["frequency"] == 0.0
    assert any("delay is undefined" in str(w.message) for w in caught)


def test_several_sessions_per_participant(tmp_path):
    # both sessions start at t = 0: presses only count in their own session; N = 4
    actions = [
        ("p", "1", 0.0, 1.0),
        ("p", "1", 3.0, 0.5),
        ("p", "2", 0.0, 0.0),
        ("p", "2", 3.0, 1.0),
    ]
    presses = [("p", "1", 0.2, 1), ("p", "2", 0.7, -1), ("p", "2", 3.1, 1)]
    s = study(tmp_path, actions, presses)
    net, delay = net_feedback(s)
    assert net.tolist() == [1, 0, -1, 1]
    assert delay.tolist() == pytest.approx([0.2, 0.7, 0.1])
    r = row(extract(s), "p")
    assert r["frequency"] == 0.75
    assert r["delay"] == pytest.approx(1.0 / 3)
    assert r["accuracy"] == 0.75
    assert r["strictness"] == pytest.approx(0.5 * (1.0 + 1.0))
    assert r["bias"] == 0.5 + 0.5 * (2 / 4 - 2 / 4)


def test_participants_are_separate_and_silent_ones_warn(tmp_path):
    s = study(
        tmp_path,
        [("a", "s", 0.0, 1.0), ("b", "s", 0.0, 1.0), ("b", "s", 3.0, 0.0)],
        [("a", "s", 0.1, 1)],
    )
    with pytest.warns(ExtractionWarning) as caught:
        table = extract(s)
    messages = [str(w.message) for w in caught]
    assert "participant 'b': no presses; delay is undefined (NaN)" in messages
    assert any("'b': no action got net feedback +1 or -1" in m for m in messages)
    b = row(table, "b")
    assert (b["frequency"], b["accuracy"], b["bias"]) == (0.0, 0.0, 0.5 + 0.5 * (0 - 0.5))
    assert math.isnan(b["delay"]) and math.isnan(b["strictness"])


@pytest.mark.parametrize(("worst", "strictness"), [(0.0, 1.0), (0.5, 0.75)])
def test_perfect_teacher(tmp_path, worst, strictness):
    # one press per action just after its start (a press exactly at t_i would take its delay
    # from the previous action); actions 3 s apart so windows do not overlap the next press
    eps = 1e-6
    ranks = [1.0, worst, 1.0, worst, worst, 1.0]
    actions = [("o", "s", 3.0 * k, r) for k, r in enumerate(ranks)]
    presses = [("o", "s", 3.0 * k + eps, 1 if r == 1.0 else -1) for k, r in enumerate(ranks)]
    r = row(extract(study(tmp_path, actions, presses)), "o")
    assert r["frequency"] == 1.0
    assert r["delay"] == pytest.approx(0.0, abs=1e-5)
    assert r["strictness"] == strictness  # §4.2: 1 only when the wrong actions have rank 0
    assert r["bias"] == 0.5
    assert r["accuracy"] == 1.0


def reference(actions: pd.DataFrame, presses: pd.DataFrame) -> pd.DataFrame:
    """§4.2 written as loops over actions and presses (slow and obvious)."""
    out = []
    for who in sorted(actions["participant"].unique()):
        acts = actions[actions["participant"] == who].to_dict("records")
        prs = presses[presses["participant"] == who].to_dict("records")
        f = []
        for a in acts:
            votes = sum(
                p["value"]
                for p in prs
                if p["session"] == a["session"]
                and a["t_start"] <= p["t"] <= a["t_start"] + a["duration"] + 1.0
            )
            f.append((votes > 0) - (votes < 0))
        delays = []
        for p in prs:
            before = [
                a["t_start"] for a in acts if a["session"] == p["session"] and a["t_start"] < p["t"]
            ]
            if before:
                delays.append(p["t"] - max(before))
        n = len(acts)
        pos = [a["rank"] for a, fi in zip(acts, f, strict=True) if fi == 1]
        neg = [1 - a["rank"] for a, fi in zip(acts, f, strict=True) if fi == -1]
        correct = sum(
            (a["optimal"] and fi == 1) or (not a["optimal"] and fi == -1)
            for a, fi in zip(acts, f, strict=True)
        )
        out.append(
            {
                "participant": who,
                "frequency": sum(fi != 0 for fi in f) / n,
                "delay": sum(delays) / len(delays) if delays else math.nan,
                "strictness": 0.5 * (sum(pos) / len(pos) + sum(neg) / len(neg))
                if pos and neg
                else math.nan,
                "bias": 0.5 + 0.5 * (f.count(1) / n - sum(a["optimal"] for a in acts) / n),
                "accuracy": correct / n,
            }
        )
    return pd.DataFrame(out)


def test_matches_slow_reference_on_a_random_study(tmp_path, rng):
    actions, presses = [], []
    for who in ["1", "02", "x"]:
        for session in ["a", "b"]:
            t = rng.uniform(0, 2)
            for _ in range(int(rng.integers(5, 15))):
                r = float(rng.integers(0, 5)) / 4
                actions.append((who, session, round(t, 3), r, 1.2))
                for _ in range(int(rng.poisson(1.0))):
                    presses.append(
                        (who, session, round(t + rng.uniform(-1, 3), 3), int(rng.choice([-1, 1])))
                    )
                t += rng.uniform(1.3, 3.0)
    s = study(tmp_path, actions, presses)
    with pytest.warns(ExtractionWarning):  # some presses precede their session's first action
        got = extract(s)
    pd.testing.assert_frame_equal(got, reference(s.actions, s.presses), check_dtype=False)
