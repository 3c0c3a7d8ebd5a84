"""The engine's task: a tabular env and its teacher ranks, flattened (index ``s * A + a``).

:func:`task` builds a :class:`Task` from an env (its transition table and the teacher's
ranks of the optimal action values); :func:`device_tables` turns it into the JAX arrays the
per-run loop (:mod:`teachermodel.training.engine.loop`) reads.
"""

from __future__ import annotations

from dataclasses import dataclass

import jax.numpy as jnp
import numpy as np

__all__ = ["Task", "device_tables", "task"]


@dataclass(frozen=True, eq=False)
class Task:
    """A tabular env and its teacher ranks, flattened for the engine (index ``s * A + a``).

    cum_prob [S*A, K] cumulative outcome probabilities; next_state, reward, terminated
    [S*A, K]; init_cum [S] cumulative initial-state distribution; rank [S*A] the teacher's
    rank of each action; limit: the episode step limit (required).
    """

    cum_prob: np.ndarray
    next_state: np.ndarray
    reward: np.ndarray
    terminated: np.ndarray
    init_cum: np.ndarray
    rank: np.ndarray
    n_states: int
    n_actions: int
    limit: int
    env_id: str | None = None


def task(env, q: np.ndarray | None = None, limit: int | None = None) -> Task:
    """The engine's :class:`Task` of ``env`` (an env or a registered id).

    ``q``: the values the teacher ranks actions by (default ``envs.q_star(env)``); ``limit``:
    the step limit (default the registered ``max_episode_steps``; the engine needs one).
    """
    from teachermodel import envs

    env = envs.tables.make_env(env)
    table = envs.transition_table(env)
    q = envs.q_star(env) if q is None else np.asarray(q, dtype=float)
    rank, _ = envs.action_ranks(q)
    limit = table.max_episode_steps if limit is None else int(limit)
    if limit is None or limit < 1:
        raise ValueError("the JAX engine needs an episode step limit (max_episode_steps)")
    s, a, k = table.prob.shape
    spec = getattr(env, "spec", None)
    return Task(
        cum_prob=np.cumsum(table.prob, axis=-1).reshape(s * a, k),
        next_state=table.next_state.reshape(s * a, k),
        reward=table.reward.reshape(s * a, k).astype(float),
        terminated=table.terminated.reshape(s * a, k),
        init_cum=np.cumsum(table.initial),
        rank=rank.reshape(s * a).astype(float),
        n_states=s,
        n_actions=a,
        limit=int(limit),
        env_id=None if spec is None else spec.id,
    )


def device_tables(t: Task):
    """``t``'s tables as JAX arrays, in the order the loop reads them: ``(cum_prob,
    next_state, reward, terminated, init_cum, rank_index)``, the ranks as their index on the
    grid ``k / (n_actions - 1)`` (other ranks are a `ValueError`)."""
    rank_index = np.rint(t.rank * (t.n_actions - 1)).astype(np.int64)
    if not np.array_equal(t.rank, np.arange(t.n_actions)[rank_index] / (t.n_actions - 1)):
        raise ValueError("task ranks must lie on the grid k / (n_actions - 1)")
    return (
        jnp.asarray(t.cum_prob),
        jnp.asarray(t.next_state),
        jnp.asarray(t.reward),
        jnp.asarray(t.terminated),
        jnp.asarray(t.init_cum),
        jnp.asarray(rank_index),
    )
