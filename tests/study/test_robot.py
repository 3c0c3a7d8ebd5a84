"""``teachermodel.study.robot``: the simulated study's robot, its recorded trajectories and
the timed actions each participant watches."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from teachermodel.envs.catch_sphero import CATCH
from teachermodel.study import robot
from teachermodel.study.population import load_population


@pytest.fixture(scope="module")
def design():
    return load_population().design


def test_recorded_trajectories_depend_on_the_seed_only(design):
    first = robot.record_trajectories(design, 3)
    again = robot.record_trajectories(design, np.random.SeedSequence(3))
    assert len(first) == design.trajectories
    for a, b in zip(first, again, strict=True):
        pd.testing.assert_frame_equal(a, b)
        assert list(a.columns) == ["state", "action"] and len(a) >= design.min_steps
    other = robot.record_trajectories(design, 4)
    assert any(len(a) != len(b) or not a.equals(b) for a, b in zip(first, other, strict=True))


def test_the_cached_robot_is_read_only(design):
    seq = np.random.SeedSequence(5)
    trajectories, q = robot.robot(design, seq.entropy, tuple(seq.spawn_key))
    assert robot.robot(design, seq.entropy, tuple(seq.spawn_key))[1] is q
    assert not q.flags.writeable and q.ndim == 2
    recorded = robot.record_trajectories(design, seq)
    for a, b in zip(trajectories, recorded, strict=True):
        pd.testing.assert_frame_equal(a, b)


def test_the_actions_table_times_each_participants_trials(design):
    trajectories = [
        pd.DataFrame({"state": [3, 4, 5], "action": [1, 2, CATCH]}),
        pd.DataFrame({"state": [7, 8], "action": [CATCH, 1]}),
    ]
    table = robot.actions_table(["P1", "P2"], [[1, 0], [0]], trajectories, design)
    assert list(table.columns) == [
        "participant",
        "session",
        "step",
        "state",
        "action",
        "t_start",
        "duration",
    ]
    assert list(table["session"]) == ["P1-T01"] * 2 + ["P1-T02"] * 3 + ["P2-T01"] * 3
    assert list(table["step"]) == [0, 1, 0, 1, 2, 0, 1, 2]
    assert list(table["state"]) == [7, 8, 3, 4, 5, 3, 4, 5]
    first = table[table["session"] == "P1-T02"]
    long, catch = design.action_duration, design.catch_duration
    np.testing.assert_allclose(first["duration"], [long, long, catch])
    np.testing.assert_allclose(
        first["t_start"], np.round([0.0, long + design.gap, 2 * (long + design.gap)], 6)
    )


@pytest.mark.parametrize("seed", [-1, 1.5, True, "0"])
def test_a_seed_is_a_non_negative_int_or_a_seed_sequence(seed):
    with pytest.raises(ValueError, match="seed"):
        robot.seed_sequence(seed)
    seq = np.random.SeedSequence(2)
    assert robot.seed_sequence(seq) is seq
    assert robot.seed_sequence(2).entropy == 2
