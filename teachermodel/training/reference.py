"""The reference training loop of Q-TAMER: a plain loop over ``env.step``.

In training/ *reference* means this loop (and the NumPy rule it runs,
:mod:`teachermodel.training.aware`), the implementation of record that the JAX engine is held
against; the comparison runs of a sweep or a robustness run are *baselines*.

Works for any gymnasium env with ``Discrete`` observations and actions. The teacher's
feedback comes from :class:`teachermodel.training.wrappers.FeedbackWrapper` (delays in steps,
pending presses delivered at the episode's end), the agent is
:class:`teachermodel.training.qtamer.QTamer`. It is slow (one Python call per step) and obviously
right; :mod:`teachermodel.training.engine` runs the same semantics vectorised in JAX, and the tests
hold the two against each other.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import gymnasium as gym
import numpy as np

from teachermodel.envs.qlearning import discrete_sizes, episode_seeds
from teachermodel.envs.tables import make_env
from teachermodel.training import aware
from teachermodel.training.qtamer import QTamer, QTamerConfig, credit_weights
from teachermodel.training.teacher import SimulatedTeacher
from teachermodel.training.wrappers import STEP_SECONDS, FeedbackWrapper

__all__ = ["Run", "train"]


class Run(NamedTuple):
    """One training run: per episode its return, length and number of presses received;
    the final tables."""

    returns: np.ndarray  # [episodes] float, undiscounted env reward (exploration included)
    steps: np.ndarray  # [episodes] int
    presses: np.ndarray  # [episodes] int, presses delivered to the agent in the episode
    q: np.ndarray  # [n_states, n_actions]
    h: np.ndarray  # [n_states, n_actions]


def train(
    env: gym.Env | str,
    teacher: SimulatedTeacher | None,
    episodes: int,
    seed: int,
    config: QTamerConfig | None = None,
    *,
    q: np.ndarray | None = None,
    step_seconds: float = STEP_SECONDS,
) -> Run:
    """Train :class:`QTamer` on ``env`` with feedback from ``teacher`` for ``episodes``.

    ``teacher=None`` is the no-teacher baseline: Q-learning (H stays 0 and the rule's
    ``beta`` and ``share`` are set to 0). ``q`` gives the
    teacher's action ranks (default: ``teachermodel.envs.q_star`` of the env). Seeding:
    ``seed`` splits into an env seed (passed to the first ``reset``; it also seeds the
    wrapper's teacher generator) and the agent's generator, as
    :func:`teachermodel.envs.qlearning.train_q_learning` does. Episodes end on termination or
    truncation (make the env with its time limit).
    """
    config = QTamerConfig() if config is None else config
    env = make_env(env)
    n_states, n_actions = discrete_sizes(env)
    if teacher is not None:
        env = FeedbackWrapper(env, teacher, q=q, step_seconds=step_seconds)
    env_seed, rng = episode_seeds(seed)
    if teacher is None:  # no teacher: plain Q-learning, whatever the rule
        config = dataclasses.replace(config, rule="shaping", beta=0.0, share=0.0)
    table = aware.outcome_table(config.believed(teacher), n_actions)
    agent = QTamer(
        n_states, n_actions, rng, config, credit_weights(config, teacher, step_seconds), table
    )
    returns, steps = np.zeros(episodes), np.zeros(episodes, dtype=np.int64)
    presses = np.zeros(episodes, dtype=np.int64)
    for episode in range(episodes):
        state, _ = env.reset(seed=env_seed if episode == 0 else None)
        agent.begin_episode()
        done = False
        while not done:
            action = agent.act(state, config.epsilon)
            next_state, reward, terminated, truncated, info = env.step(action)
            values = [event.value for event in info.get("feedback", ())]
            agent.observe(state, action, float(reward), next_state, terminated, values)
            returns[episode] += float(reward)
            steps[episode] += 1
            presses[episode] += len(values)
            state, done = next_state, terminated or truncated
        agent.end_episode()
    return Run(returns, steps, presses, agent.q, agent.h)
