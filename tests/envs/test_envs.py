"""The registered task environments (teachermodel.envs), CatchSphero in particular."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from teachermodel.envs import CATCH_SPHERO_ID, CatchSpheroEnv, decode, encode, q_star
from teachermodel.envs.catch_sphero import (
    BACKWARD,
    CATCH,
    CATCH_REWARD,
    FORWARD,
    LEFT,
    MISS_REWARD,
    RIGHT,
    STEP_REWARD,
)
from teachermodel.envs.values import optimal_return

OUR_IDS = sorted(k for k in gym.registry if k.startswith("teachermodel/"))


def test_our_envs_are_registered():
    assert CATCH_SPHERO_ID in OUR_IDS


@pytest.mark.parametrize("env_id", OUR_IDS)
@pytest.mark.parametrize("render_mode", [None, "ansi"])
def test_check_env_passes(env_id, render_mode):
    env = gym.make(env_id, render_mode=render_mode)
    check_env(env.unwrapped)
    env.close()


def test_make_adds_the_40_step_time_limit():
    env = gym.make(CATCH_SPHERO_ID)
    assert env.spec.max_episode_steps == 40
    assert isinstance(env.unwrapped, CatchSpheroEnv)
    assert env.observation_space.n == 625 and env.action_space.n == 5


def test_encode_decode_round_trip():
    states = np.arange(5**4)
    decoded = [decode(int(s)) for s in states]
    assert [encode(*d) for d in decoded] == states.tolist()
    assert len(set(decoded)) == 625
    for p_x, p_y, d_x, d_y in decoded:
        assert 0 <= p_x + d_x < 5 and 0 <= p_y + d_y < 5
    assert decode(encode(1, 3, 2, -3, size=4), size=4) == (1, 3, 2, -3)
    with pytest.raises(ValueError):
        encode(4, 0, 1, 0)  # Sphero off the grid
    with pytest.raises(ValueError):
        decode(625)


def fresh(sphero, arm=None, size=5):
    """An unwrapped env with the Sphero at ``sphero`` and the arm at ``arm`` (default home)."""
    env = CatchSpheroEnv(size=size)
    env.reset(seed=0)
    p_x, p_y = env.home if arm is None else arm
    env.s = env.encode(p_x, p_y, sphero[0] - p_x, sphero[1] - p_y)
    return env


def test_reset_puts_the_arm_home_and_the_sphero_uniformly():
    env = gym.make(CATCH_SPHERO_ID)
    state, info = env.reset(seed=0)
    assert info == {"prob": 1.0}
    spheros = []
    for _ in range(2500):
        p_x, p_y, d_x, d_y = decode(state)
        assert (p_x, p_y) == (2, 0)
        spheros.append((p_x + d_x) * 5 + p_y + d_y)
        state, _ = env.reset()
    counts = np.bincount(spheros, minlength=25)
    assert counts.min() > 60 and counts.max() < 140  # 100 expected per cell
    assert np.isclose(env.unwrapped.initial_state_distrib.sum(), 1.0)
    assert np.count_nonzero(env.unwrapped.initial_state_distrib) == 25


def test_catch_over_the_sphero_gives_plus_100_and_ends():
    env = fresh(sphero=(2, 0))
    state, reward, terminated, truncated, info = env.step(CATCH)
    assert (reward, terminated, truncated) == (CATCH_REWARD, True, False)
    assert reward == 100.0 and info == {"prob": 1.0}


def test_missed_catch_gives_minus_100_and_continues_in_place():
    env = fresh(sphero=(3, 3))
    before = env.s
    state, reward, terminated, truncated, _ = env.step(CATCH)
    assert (reward, terminated, truncated) == (MISS_REWARD, False, False)
    assert reward == -100.0 and state == before


@pytest.mark.parametrize(
    ("action", "arm_after"),
    [(FORWARD, (2, 2)), (BACKWARD, (2, 0)), (LEFT, (1, 1)), (RIGHT, (3, 1))],
)
def test_moves_cost_one_and_go_where_named(action, arm_after):
    env = fresh(sphero=(4, 4), arm=(2, 1))
    state, reward, terminated, truncated, _ = env.step(action)
    assert (reward, terminated, truncated) == (STEP_REWARD, False, False)
    p_x, p_y, d_x, d_y = decode(state)
    assert (p_x, p_y) == arm_after
    assert (p_x + d_x, p_y + d_y) == (4, 4)  # the Sphero stays put


@pytest.mark.parametrize(
    ("arm", "action"), [((0, 2), LEFT), ((4, 2), RIGHT), ((2, 0), BACKWARD), ((2, 4), FORWARD)]
)
def test_moves_clip_at_the_walls(arm, action):
    env = fresh(sphero=(1, 1), arm=arm)
    before = env.s
    state, reward, *_ = env.step(action)
    assert state == before and reward == STEP_REWARD


def test_truncation_after_40_steps():
    env = gym.make(CATCH_SPHERO_ID)
    env.reset(seed=1)
    for t in range(1, 41):
        _, reward, terminated, truncated, _ = env.step(BACKWARD)  # home is on the back edge
        assert reward == STEP_REWARD and not terminated
        assert truncated == (t == 40)


def test_step_agrees_with_the_transition_table():
    env = CatchSpheroEnv()
    env.reset(seed=0)
    for s in range(env.observation_space.n):
        for a in range(env.action_space.n):
            env.s = s
            ((prob, s2, r, done),) = env.P[s][a]
            assert env.step(a) == (s2, r, done, False, {"prob": prob})


def test_seeding_is_reproducible():
    def trajectory(seed):
        env = gym.make(CATCH_SPHERO_ID)
        out = [env.reset(seed=seed)[0]]
        out += [env.reset()[0] for _ in range(20)]
        return out

    assert trajectory(3) == trajectory(3)
    assert trajectory(3) != trajectory(4)


def test_optimal_catch_return():
    env = gym.make(CATCH_SPHERO_ID)
    q = q_star(env)
    # Mean Manhattan distance from home (2, 0) to a uniform cell is 1.2 + 2.0 moves.
    assert optimal_return(env, q) == pytest.approx(100 - 3.2)
    # Every state's optimal value: catch in place, or walk there first.
    for s in range(625):
        _, _, d_x, d_y = decode(s)
        assert q[s].max() == pytest.approx(CATCH_REWARD + STEP_REWARD * (abs(d_x) + abs(d_y)))


def test_render_ansi():
    env = gym.make(CATCH_SPHERO_ID, render_mode="ansi")
    env.reset(seed=0)
    env.step(FORWARD)
    text = env.render()
    rows = text.splitlines()
    assert len(rows) == 6 and rows[-1].strip() == "(Forward)"
    assert sum(row.count("A") + row.count("@") for row in rows[:5]) == 1
    assert rows[3].split()[2] in "A@"  # arm at (2, 1): second row from the bottom


def test_bad_arguments():
    with pytest.raises(ValueError):
        CatchSpheroEnv(size=1)
    with pytest.raises(ValueError):
        CatchSpheroEnv(render_mode="human")
    with pytest.raises(RuntimeError):
        CatchSpheroEnv().step(0)
