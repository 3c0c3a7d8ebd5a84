"""Tabular Q-learning, the reference training loop and the §4.3 oracle (teachermodel.agents)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from teachermodel.agents import (
    QLearner,
    best_window_mean,
    evaluate,
    linear_epsilon,
    train_oracle,
    train_q_learning,
)
from teachermodel.envs import CATCH_SPHERO_ID, optimal_return, q_star


def test_update_is_the_q_learning_rule(rng):
    agent = QLearner(3, 2, rng, alpha=0.5, gamma=0.9)
    agent.q[1] = [2.0, 4.0]
    error = agent.update(0, 1, -1.0, 1, terminated=False)
    assert error == pytest.approx(-1.0 + 0.9 * 4.0)
    assert agent.q[0, 1] == pytest.approx(0.5 * (-1.0 + 3.6))
    error = agent.update(2, 0, 10.0, 1, terminated=True)  # terminal: no bootstrap
    assert error == 10.0 and agent.q[2, 0] == 5.0


def test_act_is_greedy_with_random_tie_breaking(rng):
    agent = QLearner(2, 4, rng)
    agent.q[0] = [0.0, 1.0, 1.0, -1.0]
    picks = {agent.act(0) for _ in range(200)}
    assert picks == {1, 2}
    agent.q[1] = [0.0, 0.0, 3.0, 0.0]
    assert all(agent.act(1) == 2 for _ in range(50))
    explored = np.bincount([agent.act(1, epsilon=1.0) for _ in range(4000)], minlength=4)
    assert explored.min() > 850  # uniform: 1000 expected each


def test_linear_epsilon():
    schedule = linear_epsilon(1.0, 0.0, 10)
    assert [schedule(e) for e in (0, 5, 10, 50)] == [1.0, 0.5, 0.0, 0.0]


def test_best_window_mean():
    returns = np.r_[np.zeros(100), np.ones(100), np.zeros(100)]
    assert best_window_mean(returns) == 1.0
    assert best_window_mean(np.arange(5.0), window=2) == 3.5
    with pytest.raises(ValueError, match="at least"):
        best_window_mean(np.zeros(99))


def test_training_is_reproducible():
    def run(seed):
        return train_q_learning(gym.make(CATCH_SPHERO_ID), 200, seed=seed, epsilon=0.2)

    a, b, c = run(1), run(1), run(2)
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.returns, b.returns)
    assert not np.array_equal(a.returns, c.returns)
    assert a.returns.shape == (200,)


def test_training_needs_discrete_spaces():
    with pytest.raises(TypeError, match="Discrete"):
        train_q_learning(gym.make("CartPole-v1"), 1, seed=0)


def test_cliff_walking_q_learning_finds_the_optimal_path():
    env = gym.make("CliffWalking-v1")
    trained = train_q_learning(env, 500, seed=0, alpha=0.5, gamma=1.0, epsilon=0.1)
    assert optimal_return(env, trained.q, horizon=100) == -13.0


def test_catch_sphero_oracle_catches_in_at_least_90_percent():
    trained = train_oracle(CATCH_SPHERO_ID, 2000, seed=0)
    env = gym.make(CATCH_SPHERO_ID)
    result = evaluate(env, trained.q, 1000, seed=1)
    assert result.terminated.mean() >= 0.9
    assert (result.lengths <= 40).all()
    caught = result.terminated
    assert (result.returns[caught] > 0).all() and (result.returns[~caught] <= -40).all()
    # The learned greedy policy is near the exact optimum (96.8).
    assert optimal_return(env, trained.q) > 0.98 * optimal_return(env, q_star(env))


def test_oracle_benchmark_runs_with_tiny_settings(capsys):
    import runpy
    from pathlib import Path

    script = Path(__file__).parents[1] / "benchmarks" / "oracle.py"
    bench = runpy.run_path(str(script), run_name="oracle_benchmark")
    bench["main"](["--taxi-episodes", "300", "--catch-episodes", "300", "--no-write"])
    out = capsys.readouterr().out
    assert "### Taxi" in out and "catch rate within 40 steps" in out and "appended" not in out
