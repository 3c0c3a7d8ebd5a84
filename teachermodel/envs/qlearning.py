"""Tabular learning agents and their reference training loop over ``env.step``.

- :class:`QLearner`: vanilla tabular Q-learning with epsilon-greedy exploration.
- :func:`train_q_learning`: the reference loop (any env with ``Discrete`` spaces).
- :func:`train_oracle`: the paper's §4.3 oracle, a fully trained vanilla Q-learner.
- :func:`evaluate`: greedy rollouts of a Q table; :func:`best_window_mean`: the paper's
  "best average reward of 100 consecutive episodes".

NumPy only. Q-TAMER, the :class:`QLearner` with a model of the teacher's feedback, is
:mod:`teachermodel.training.qtamer`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import gymnasium as gym
import numpy as np

__all__ = [
    "Evaluation",
    "QLearner",
    "Training",
    "best_window_mean",
    "evaluate",
    "linear_epsilon",
    "train_oracle",
    "train_q_learning",
]

Epsilon = float | Callable[[int], float]
"""Exploration rate: a constant, or a function of the episode index (0-based)."""


class Training(NamedTuple):
    """Result of a training run: the learned table and the return of every episode."""

    q: np.ndarray  # [n_states, n_actions]
    returns: np.ndarray  # [episodes], undiscounted, exploration included


class Evaluation(NamedTuple):
    """Greedy rollouts: per episode its return, length, and whether it terminated."""

    returns: np.ndarray
    lengths: np.ndarray
    terminated: np.ndarray  # bool: ended by the task (e.g. a catch), not by the time limit


def linear_epsilon(start: float, end: float, episodes: int) -> Callable[[int], float]:
    """Exploration decaying linearly from ``start`` to ``end`` over ``episodes``, then ``end``."""

    def schedule(episode: int) -> float:
        frac = min(episode / max(episodes, 1), 1.0)
        return start + (end - start) * frac

    return schedule


class QLearner:
    """Tabular Q-learning (Watkins) with epsilon-greedy exploration.

    Randomness: all of it comes from ``rng``; greedy ties are broken uniformly at random.

    Parameters
    ----------
    n_states, n_actions
        Table size.
    alpha
        Learning rate.
    gamma
        Discount of the TD target.
    rng
        The generator for exploration and tie breaking (pass a seeded one).
    q0
        Initial value of every entry (0 is optimistic for tasks with a cost per step).
    """

    def __init__(
        self,
        n_states: int,
        n_actions: int,
        rng: np.random.Generator,
        alpha: float = 0.1,
        gamma: float = 0.99,
        q0: float = 0.0,
    ):
        self.q = np.full((n_states, n_actions), float(q0))
        self.alpha, self.gamma, self.rng = alpha, gamma, rng

    def action_values(self, state: int) -> np.ndarray:
        """The values the policy maximises in ``state`` (Q-TAMER adds its H here)."""
        return self.q[state]

    def act(self, state: int, epsilon: float = 0.0) -> int:
        """Epsilon-greedy action; ties among the best are broken at random."""
        n_actions = self.q.shape[1]
        if epsilon > 0.0 and self.rng.random() < epsilon:
            return int(self.rng.integers(n_actions))
        values = self.action_values(state)
        best = np.flatnonzero(values == values.max())
        return int(best[0] if best.size == 1 else best[self.rng.integers(best.size)])

    def update(
        self, state: int, action: int, reward: float, next_state: int, terminated: bool
    ) -> float:
        """One Q-learning step; returns the TD error. Terminal steps do not bootstrap.

        A truncated (time-limit) step is not terminal: pass ``terminated=False`` for it.
        """
        target = reward if terminated else reward + self.gamma * self.q[next_state].max()
        error = target - self.q[state, action]
        self.q[state, action] += self.alpha * error
        return float(error)


def discrete_sizes(env: gym.Env) -> tuple[int, int]:
    """The numbers of states and actions of a tabular env (``TypeError`` if not Discrete)."""
    obs, act = env.observation_space, env.action_space
    if not isinstance(obs, gym.spaces.Discrete) or not isinstance(act, gym.spaces.Discrete):
        raise TypeError("tabular agents need Discrete observation and action spaces")
    return int(obs.n), int(act.n)


def episode_seeds(seed: int) -> tuple[int, np.random.Generator]:
    """An env seed and an agent generator, independent streams of one seed."""
    env_seq, agent_seq = np.random.SeedSequence(seed).spawn(2)
    return int(env_seq.generate_state(1)[0]), np.random.default_rng(agent_seq)


def train_q_learning(
    env: gym.Env,
    episodes: int,
    seed: int,
    alpha: float = 0.1,
    gamma: float = 0.99,
    epsilon: Epsilon = 0.1,
    q0: float = 0.0,
) -> Training:
    """Train a :class:`QLearner` on ``env`` for ``episodes`` episodes (the reference loop).

    ``env`` is reset with a seed derived from ``seed`` once, then continues its own stream;
    the agent draws from an independent generator of the same seed. Episodes end on
    termination or truncation (make the env with its time limit, e.g. ``gymnasium.make``).
    """
    n_states, n_actions = discrete_sizes(env)
    env_seed, rng = episode_seeds(seed)
    agent = QLearner(n_states, n_actions, rng, alpha=alpha, gamma=gamma, q0=q0)
    returns = np.zeros(episodes)
    for episode in range(episodes):
        eps = epsilon(episode) if callable(epsilon) else epsilon
        state, _ = env.reset(seed=env_seed if episode == 0 else None)
        total, done = 0.0, False
        while not done:
            action = agent.act(state, eps)
            next_state, reward, terminated, truncated, _ = env.step(action)
            agent.update(state, action, float(reward), next_state, terminated)
            state, total, done = next_state, total + float(reward), terminated or truncated
        returns[episode] = total
    return Training(agent.q, returns)


def train_oracle(
    env_id: str,
    episodes: int,
    seed: int,
    alpha: float = 0.5,
    gamma: float = 0.99,
    explore_fraction: float = 0.5,
) -> Training:
    """The paper's §4.3 oracle: a vanilla Q-learner trained to convergence on ``env_id``.

    Exploration decays linearly from 1 to 0 over the first ``explore_fraction`` of the
    episodes; the rest are greedy (zero-initialised values keep them exploring optimistically
    on tasks with a step cost), so the late returns are those of the learned policy.
    """
    import teachermodel.envs  # noqa: F401  (registers teachermodel/CatchSphero-v0)

    env = gym.make(env_id)
    try:
        schedule = linear_epsilon(1.0, 0.0, int(explore_fraction * episodes))
        return train_q_learning(env, episodes, seed, alpha=alpha, gamma=gamma, epsilon=schedule)
    finally:
        env.close()


def best_window_mean(returns: np.ndarray, window: int = 100) -> float:
    """The best mean of ``window`` consecutive returns (the paper's oracle score, §4.3)."""
    returns = np.asarray(returns, dtype=float)
    if returns.size < window:
        raise ValueError(f"need at least {window} returns, got {returns.size}")
    sums = np.convolve(returns, np.ones(window), mode="valid")
    return float(sums.max() / window)


def evaluate(env: gym.Env, q: np.ndarray, episodes: int, seed: int) -> Evaluation:
    """Roll out the greedy policy of ``q`` (first maximum wins) for ``episodes`` episodes."""
    env_seed, _ = episode_seeds(seed)
    policy = np.argmax(q, axis=1)
    returns, lengths = np.zeros(episodes), np.zeros(episodes, dtype=np.int64)
    ended = np.zeros(episodes, dtype=bool)
    for episode in range(episodes):
        state, _ = env.reset(seed=env_seed if episode == 0 else None)
        done = False
        while not done:
            state, reward, terminated, truncated, _ = env.step(int(policy[state]))
            returns[episode] += float(reward)
            lengths[episode] += 1
            ended[episode] = terminated
            done = terminated or truncated
    return Evaluation(returns, lengths, ended)
