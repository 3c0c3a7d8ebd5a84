"""q_star, optimal returns, action ranks and annotations (teachermodel.envs.values)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pandas as pd
import pytest

from teachermodel.envs import (
    action_ranks,
    annotate,
    optimal_return,
    policy_return,
    q_star,
    taxi_id,
    transition_table,
)
from teachermodel.errors import StudyError


def greedy_returns(env, q, episodes, seed):
    policy = np.argmax(q, axis=1)
    returns = np.zeros(episodes)
    state, _ = env.reset(seed=seed)
    for episode in range(episodes):
        if episode:
            state, _ = env.reset()
        done = False
        while not done:
            state, reward, terminated, truncated, _ = env.step(int(policy[state]))
            returns[episode] += reward
            done = terminated or truncated
    return returns


def test_taxi_id_is_the_highest_registered_version():
    tid = taxi_id()
    spec = gym.spec(tid)
    assert spec.name == "Taxi"
    versions = [s.version for s in gym.registry.values() if s.name == "Taxi" and not s.namespace]
    assert spec.version == max(versions)


def test_taxi_exact_optimum_is_7_93_and_matches_greedy_rollouts():
    env = gym.make(taxi_id())
    q = q_star(env)
    exact = optimal_return(env, q)
    assert exact == pytest.approx(7.93, abs=1e-9)
    returns = greedy_returns(env, q, 2000, seed=7)
    se = returns.std(ddof=1) / np.sqrt(returns.size)
    assert abs(returns.mean() - exact) < 4 * se


def test_q_star_is_the_bellman_fixed_point():
    env = gym.make(taxi_id())
    q = q_star(env)
    table = transition_table(env)
    np.testing.assert_allclose(table.backup(q.max(axis=1), 1.0), q, atol=1e-10)
    # Discounting does not change Taxi's optimal policy (all paths are deterministic).
    assert optimal_return(env, q_star(env, gamma=0.99)) == pytest.approx(7.93, abs=1e-9)


def test_cliff_walking_optimum_is_minus_13():
    env = gym.make("CliffWalking-v1")
    q = q_star(env)
    assert optimal_return(env, q) == pytest.approx(-13.0)
    assert greedy_returns(env, q, 1, seed=0)[0] == -13.0
    assert q[36].max() == pytest.approx(-13.0)


def test_frozen_lake_greedy_policy_reaches_the_goal():
    env = gym.make("FrozenLake-v1", is_slippery=False)
    q = q_star(env, gamma=0.99)
    assert optimal_return(env, q) == 1.0
    assert greedy_returns(env, q, 1, seed=0)[0] == 1.0
    # Documented caveat: undiscounted, stalling ties with progress and the first maximum stalls.
    assert optimal_return(env, q_star(env, gamma=1.0)) == 0.0


def test_slippery_frozen_lake_exact_return_matches_rollouts():
    env = gym.make("FrozenLake-v1")
    q = q_star(env, gamma=0.99)
    exact = optimal_return(env, q)  # with the registered 100-step limit
    assert 0.7 < exact < 0.8
    assert exact < optimal_return(env, q, horizon=None)  # no limit: more time to arrive
    returns = greedy_returns(env, q, 2000, seed=3)
    se = returns.std(ddof=1) / np.sqrt(returns.size)
    assert abs(returns.mean() - exact) < 4 * se


def test_q_star_argument_errors():
    with pytest.raises(ValueError, match="gamma"):
        q_star("CliffWalking-v1", gamma=0.0)
    with pytest.raises(RuntimeError, match="converge"):
        q_star("FrozenLake-v1", gamma=1.0, max_iter=3)
    with pytest.raises(TypeError, match="tabular"):
        q_star(gym.make("CartPole-v1"))


def test_policy_return_raises_for_a_policy_that_never_ends():
    env = gym.make("CliffWalking-v1")
    stay_left = np.full(48, 3)  # walk into the left wall forever at -1 a step
    with pytest.raises(RuntimeError, match="converge"):
        policy_return(env, stay_left, horizon=None, max_iter=1000)
    assert policy_return(env, stay_left, horizon=10) == -10.0


def test_action_ranks_tie_rules():
    q = np.array(
        [
            [1.0, 2.0, 3.0, 4.0],  # distinct: 0, 1/3, 2/3, 1
            [5.0, 5.0 + 1e-12, 1.0, 2.0],  # tied with the best: both rank 1 and optimal
            [3.0, 1.0, 1.0, 0.0],  # tie below the best shares the higher rank; worst 0
            [0.0, 0.0, 0.0, 0.0],  # all tied: all optimal
            [0.0, 1e-6, -7.0, 1e-6],  # 1e-6 is no tie
            [-1.0, -1.0, -1.0, 9.0],  # tied worst share the higher rank (2/3)
        ]
    )
    rank, optimal = action_ranks(q)
    np.testing.assert_allclose(
        rank,
        [
            [0, 1 / 3, 2 / 3, 1],
            [1, 1, 0, 1 / 3],
            [1, 2 / 3, 2 / 3, 0],
            [1, 1, 1, 1],
            [1 / 3, 1, 0, 1],
            [2 / 3, 2 / 3, 2 / 3, 1],
        ],
    )
    np.testing.assert_array_equal(optimal, rank == 1.0)
    assert rank.dtype == float and optimal.dtype == bool


def test_action_ranks_single_action_and_shape_errors():
    rank, optimal = action_ranks(np.array([[3.0], [-1.0]]))
    assert rank.tolist() == [[1.0], [1.0]] and optimal.all()
    with pytest.raises(ValueError, match="shape"):
        action_ranks(np.zeros(3))


def test_taxi_ranks_have_an_optimal_action_in_every_state():
    rank, optimal = action_ranks(q_star(taxi_id()))
    assert optimal.any(axis=1).all()
    assert (rank.min(axis=1) <= 0.2 + 1e-12).all()  # six actions: worst is 0 unless tied
    assert ((rank >= 0) & (rank <= 1)).all()


def test_annotate_fills_rank_and_optimal_on_a_copy():
    q = np.array([[0.0, 1.0, 2.0], [5.0, 5.0, 0.0]])
    actions = pd.DataFrame(
        {"participant": ["p1"] * 3, "state": [0, 0, 1], "action": [2, 0, 1], "step": [0, 1, 2]}
    )
    out = annotate(actions, q)
    assert "rank" not in actions.columns
    assert out["rank"].tolist() == [1.0, 0.0, 1.0]
    assert out["optimal"].tolist() == [True, False, True]
    assert out["rank"].dtype == float and out["optimal"].dtype == bool
    assert out["participant"].tolist() == ["p1"] * 3


def test_annotate_names_rows_outside_the_table():
    q = np.zeros((2, 3))
    actions = pd.DataFrame({"state": [0, 5, 1, 2], "action": [0, 0, 0, 0]})
    with pytest.raises(StudyError, match=r"column 'state', rows 2, 4"):
        annotate(actions, q)
    with pytest.raises(StudyError, match="column 'action'"):
        annotate(pd.DataFrame({"state": [0], "action": [3]}), q)
    with pytest.raises(StudyError, match="missing"):
        annotate(pd.DataFrame({"state": [0]}), q)
