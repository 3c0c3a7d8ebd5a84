"""Dense transition tables of a tabular gymnasium env, read once from ``env.unwrapped.P``.

Toy-text envs (Taxi, FrozenLake, CliffWalking, our CatchSphero) publish their model as
``P[s][a] = [(prob, next_state, reward, terminated), ...]``. :func:`transition_table` packs it
into padded NumPy arrays ``[S, A, K]`` (K = the most outcomes any (s, a) has; padding has
probability 0), the form value iteration and a vectorised engine both want.
"""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium as gym
import numpy as np

__all__ = ["TransitionTable", "make_env", "transition_table"]


@dataclass(frozen=True, eq=False)
class TransitionTable:
    """The model of a tabular env, one row of outcomes per (state, action).

    Attributes
    ----------
    prob
        ``[S, A, K]`` float, probability of each outcome (0 for padding).
    next_state
        ``[S, A, K]`` int, the state the outcome leads to.
    reward
        ``[S, A, K]`` float, the reward of the outcome.
    terminated
        ``[S, A, K]`` bool, whether the outcome ends the episode (no bootstrap).
    initial
        ``[S]`` float, the initial-state distribution ``reset`` samples from.
    max_episode_steps
        The registered time limit (``None`` when there is none).
    """

    prob: np.ndarray
    next_state: np.ndarray
    reward: np.ndarray
    terminated: np.ndarray
    initial: np.ndarray
    max_episode_steps: int | None

    @property
    def n_states(self) -> int:
        """S, the number of states."""
        return self.prob.shape[0]

    @property
    def n_actions(self) -> int:
        """A, the number of actions."""
        return self.prob.shape[1]

    def expected_reward(self) -> np.ndarray:
        """``[S, A]`` expected immediate reward."""
        return np.sum(self.prob * self.reward, axis=-1)

    def backup(self, v: np.ndarray, gamma: float) -> np.ndarray:
        """One Bellman backup ``[S, A]``: ``E[r + gamma * (1 - terminated) * v(s')]``."""
        cont = np.where(self.terminated, 0.0, v[self.next_state])
        return np.sum(self.prob * (self.reward + gamma * cont), axis=-1)


def make_env(env: gym.Env | str) -> gym.Env:
    """``env`` itself, or ``gymnasium.make(env)`` when given an id."""
    if isinstance(env, str):
        return gym.make(env)  # our ids are registered: this module lives in teachermodel.envs
    return env


def transition_table(env: gym.Env | str) -> TransitionTable:
    """Read ``env.unwrapped.P`` and its initial-state distribution into a table.

    Raises
    ------
    TypeError
        The env has no ``P`` table or its spaces are not ``Discrete``.
    """
    env = make_env(env)
    base = env.unwrapped
    model = getattr(base, "P", None)
    if model is None:
        raise TypeError(f"{type(base).__name__} has no transition table P (not a tabular env)")
    if not isinstance(base.observation_space, gym.spaces.Discrete) or not isinstance(
        base.action_space, gym.spaces.Discrete
    ):
        raise TypeError(f"{type(base).__name__} needs Discrete observation and action spaces")
    n_s, n_a = int(base.observation_space.n), int(base.action_space.n)
    k = max(len(model[s][a]) for s in range(n_s) for a in range(n_a))
    prob = np.zeros((n_s, n_a, k))
    next_state = np.zeros((n_s, n_a, k), dtype=np.int64)
    reward = np.zeros((n_s, n_a, k))
    terminated = np.zeros((n_s, n_a, k), dtype=bool)
    for s in range(n_s):
        for a in range(n_a):
            for j, (p, s2, r, done) in enumerate(model[s][a]):
                prob[s, a, j], next_state[s, a, j] = p, s2
                reward[s, a, j], terminated[s, a, j] = r, done
    if not np.allclose(prob.sum(axis=-1), 1.0):
        raise ValueError(f"{type(base).__name__}.P: outcome probabilities do not sum to 1")
    initial = getattr(base, "initial_state_distrib", None)
    if initial is None:
        raise TypeError(f"{type(base).__name__} has no initial_state_distrib")
    initial = np.asarray(initial, dtype=float)
    spec = getattr(env, "spec", None) or getattr(base, "spec", None)
    limit = None if spec is None else spec.max_episode_steps
    return TransitionTable(prob, next_state, reward, terminated, initial / initial.sum(), limit)
